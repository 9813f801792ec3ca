"""Uvicorn's entry point: ``backend.main:app_factory`` builds the app from the environment."""

from fastapi import FastAPI

from backend.app import create_app


def app_factory() -> FastAPI:
    return create_app(migrate=True)
