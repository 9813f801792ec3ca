"""The FastAPI application: survey API, health, the questionnaire's static pages, pictures."""

from __future__ import annotations

import logging
from functools import cache
from pathlib import Path

import viser
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import DBAPIError
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import Scope

from backend.answer_batches import AnswerBatches
from backend.api import (
    dashboard_routes,
    health,
    pages,
    replay_routes,
    survey_hot,
    survey_routes,
    vocabulary_routes,
)
from backend.api.hot_path import HotPath
from backend.api.pages import FRONTEND_DIR, policy_refusal
from backend.async_statements import (
    CONNECTION_LOST,
    RETRY_AFTER_S,
    AsyncStatements,
    ConnectionLost,
)
from backend.db import LoopConnection, autocommit, make_engine, session_factory
from backend.limits import BodySizeLimit
from backend.migrate import upgrade_to_head
from backend.report_process import import_statistics_libraries
from backend.security import SecurityHeaders
from backend.settings import Settings, get_settings
from backend.survey import SurveyError
from dilemma_contract.strings import I18N_DIR

VISER_CLIENT_DIR = Path(viser.__file__).parent / "client" / "build"
VIEWER_SCRIPT = '<script src="/static/viewer-a11y.js"></script>'
"""Ours, put into viser's player page: names its controls for screen readers (viser's play
button, time field, slider and speed menu have none), pauses at the held impact instead of
looping, and lets the embedding page pause it (``frontend/viewer-a11y.js``)."""
REPLAY_CACHE = "private, max-age=86400"
"""Replay files never change once imported (a new import gets a new name); private, since who
may fetch one depends on the cookie."""


class ReplayFiles(StaticFiles):
    """The replay files, with their content type and long-lived caching; like the replay API,
    only for researchers and for respondents whose every answer is stored (asked in a thread:
    it reads the database)."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        refusal = await run_in_threadpool(policy_refusal, Request(scope))
        if refusal is not None:
            return JSONResponse({"detail": refusal}, status_code=403)
        return await super().get_response(path, scope)

    def file_response(self, *args, **kwargs):
        response = super().file_response(*args, **kwargs)
        response.headers["Cache-Control"] = REPLAY_CACHE
        if str(args[0]).endswith(".viser"):
            response.headers["Content-Type"] = "application/octet-stream"
        return response


@cache
def viewer_page() -> bytes:
    """viser's player (one HTML file) with ``VIEWER_SCRIPT`` in its head."""
    page = (VISER_CLIENT_DIR / "index.html").read_bytes()
    head = page.index(b"</head>")
    return page[:head] + VIEWER_SCRIPT.encode() + page[head:]


NO_TELEMETRY = {"tracing": False, "metrics": False, "logs": False}
"""FastAPI's built-in OpenTelemetry hooks: nothing here collects them, and they cost about 5% of
every request (measured with tests/bench/survey_load.py)."""
log = logging.getLogger("backend")


def _field_message(errors: list[dict]) -> str:
    parts = []
    for error in errors:
        loc = [str(p) for p in error.get("loc", ()) if p not in ("body", "query", "path")]
        parts.append(f"{'.'.join(loc) or 'body'}: {error.get('msg', 'invalid')}")
    return "; ".join(parts)


def create_app(settings: Settings | None = None, migrate: bool = True) -> FastAPI:
    settings = settings or get_settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.resolved_database_url)
    if migrate:
        upgrade_to_head(engine)
    if not settings.report_process:
        import_statistics_libraries()

    docs = settings.environment != "production"  # see DOCS_CSP; /openapi.json always served
    app = FastAPI(title="Dilemma Lab", version="0.1.0",
                  description="The two-tier dilemma questionnaire and its data.",
                  telemetry=NO_TELEMETRY, docs_url="/docs" if docs else None,
                  redoc_url="/redoc" if docs else None)
    app.state.settings = settings
    app.state.engine = engine
    app.state.sessions = session_factory(engine)
    app.state.survey_engine = autocommit(engine)
    app.state.loop_connection = LoopConnection(app.state.survey_engine)
    app.state.answer_statements = (
        AsyncStatements(settings.resolved_database_url, settings.answer_connections)
        if engine.dialect.name == "postgresql" else None)
    app.state.answer_batches = (
        AnswerBatches(app.state.answer_statements, settings.answer_batch_size,
                      settings.answer_batches_in_flight)
        if app.state.answer_statements is not None and settings.answer_batch_size > 1 else None)
    app.add_middleware(BodySizeLimit, limit=settings.max_body_bytes)
    app.add_middleware(SecurityHeaders, https=settings.https)
    if app.state.answer_statements is not None:  # PostgreSQL: last added, so outermost
        app.add_middleware(HotPath, handlers=survey_hot.HOT_HANDLERS,
                           max_body=settings.max_body_bytes, https=settings.https)

    @app.exception_handler(SurveyError)
    async def _survey_error(_: Request, exc: SurveyError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=exc.status)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", "")} for e in exc.errors()]
        return JSONResponse({"detail": _field_message(errors), "errors": errors},
                            status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        return JSONResponse({"detail": detail}, status_code=exc.status_code,
                            headers=getattr(exc, "headers", None))

    @app.exception_handler(DBAPIError)
    async def _database_error(_: Request, exc: DBAPIError) -> JSONResponse:
        if exc.connection_invalidated:
            log.warning("database connection lost; request refused for retry")
            return JSONResponse({"detail": CONNECTION_LOST}, status_code=503,
                                headers={"Retry-After": str(RETRY_AFTER_S)})
        log.exception("database error")
        return JSONResponse({"detail": "internal error"}, status_code=500)

    @app.exception_handler(ConnectionLost)
    async def _connection_lost(_: Request, exc: ConnectionLost) -> JSONResponse:
        log.warning("database connection lost; request refused for retry")
        return JSONResponse({"detail": CONNECTION_LOST}, status_code=503,
                            headers={"Retry-After": str(RETRY_AFTER_S)})

    @app.exception_handler(Exception)
    async def _unexpected(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return JSONResponse({"detail": "internal error"}, status_code=500)

    app.include_router(survey_routes.router)  # first: the survey's answers are most requests
    app.include_router(health.router)
    app.include_router(vocabulary_routes.router)
    app.include_router(replay_routes.router)
    app.include_router(dashboard_routes.router)

    app.include_router(pages.router)

    settings.replays_dir.mkdir(parents=True, exist_ok=True)
    app.mount("/static/i18n", StaticFiles(directory=I18N_DIR), name="i18n")
    app.mount("/static", StaticFiles(directory=FRONTEND_DIR), name="static")
    settings.pictures_dir.mkdir(parents=True, exist_ok=True)
    app.mount("/pictures", StaticFiles(directory=settings.pictures_dir), name="pictures")
    app.mount("/replays", ReplayFiles(directory=settings.replays_dir), name="replays")

    @app.get("/viewer/", include_in_schema=False)
    @app.get("/viewer/index.html", include_in_schema=False)
    async def _viewer() -> HTMLResponse:
        return HTMLResponse(viewer_page(), headers={"Cache-Control": "public, max-age=3600"})

    app.mount("/viewer", StaticFiles(directory=VISER_CLIENT_DIR, html=True), name="viewer")

    return app
