"""Health (the app and its database answer) and readiness (also: migrated to head). Each runs
one trivial statement on the survey's autocommit engine, on the event loop like the survey, and
reports an unreachable database as 503 instead of failing."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text

router = APIRouter(tags=["health"])
ALIVE = text("SELECT 1")
REVISION = text("SELECT version_num FROM alembic_version")


def _scalar(request: Request, statement) -> object:
    with request.app.state.survey_engine.connect() as connection:
        return connection.execute(statement).scalar()


@router.get("/healthz")
async def healthz(request: Request) -> JSONResponse:
    try:
        _scalar(request, ALIVE)
    except Exception as exc:  # report, never leak a trace
        return JSONResponse({"status": "unavailable", "database": type(exc).__name__}, 503)
    return JSONResponse({"status": "ok", "database": "ok"})


@router.get("/readyz")
async def readyz(request: Request) -> JSONResponse:
    """Ready to take traffic: the database answers and its schema is at the newest revision."""
    from backend.migrate import head_revision

    try:
        current = _scalar(request, REVISION)
    except Exception as exc:
        return JSONResponse({"status": "not ready", "database": type(exc).__name__}, 503)
    head = head_revision()
    if current != head:
        return JSONResponse({"status": "not ready", "revision": current, "head": head}, 503)
    return JSONResponse({"status": "ready", "revision": current})
