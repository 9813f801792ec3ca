"""Health (the app and its database answer) and readiness (also: migrated to head)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from sqlalchemy import text

from backend.api.deps import SessionDep

router = APIRouter(tags=["health"])


@router.get("/healthz")
async def healthz(session: SessionDep) -> JSONResponse:
    try:
        session.execute(text("SELECT 1"))
    except Exception as exc:  # report, never leak a trace
        return JSONResponse({"status": "unavailable", "database": type(exc).__name__}, 503)
    return JSONResponse({"status": "ok", "database": "ok"})


@router.get("/readyz")
async def readyz(session: SessionDep) -> JSONResponse:
    """Ready to take traffic: the database answers and its schema is at the newest revision."""
    from backend.migrate import head_revision

    try:
        current = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    except Exception as exc:
        return JSONResponse({"status": "not ready", "database": type(exc).__name__}, 503)
    head = head_revision()
    if current != head:
        return JSONResponse({"status": "not ready", "revision": current, "head": head}, 503)
    return JSONResponse({"status": "ready", "revision": current})
