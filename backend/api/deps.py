"""Dependencies shared by the routes: database access, settings, the current respondent.

Three kinds of database access, by how long a request may wait on it:

- the survey's busiest routes (session, tier 1, next, answers) take no dependencies (resolving
  them cost more than their statements): they read the settings and items directly
  (``hot_path_context``), await their one statement on psycopg's asyncio connections
  (backend.async_statements), read on the worker's kept-open connection (``loop_connection``)
  and send whatever commits outside that statement to the thread pool (``off_loop``), so the
  event loop never waits for the disk;
- the survey's other routes (``SurveyConnectionDep``, the respondent) are ``async def`` with a
  pooled autocommit connection: each statement takes well under a millisecond;
- everything else (``SessionDep``: the dashboard, exports, logins, replays, results) may take
  hundreds of milliseconds on a large study, so the ORM session is a plain generator and its
  routes plain ``def``: FastAPI runs them in its thread pool, and the event loop keeps serving
  the survey meanwhile (tests/backend/test_event_loop.py).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable, Iterator
from contextlib import AbstractContextManager
from typing import Annotated, TypeVar

from fastapi import Depends, HTTPException, Request
from sqlalchemy import Connection
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.cookies import RESPONDENT_COOKIE, respondent_from_token
from backend.settings import Settings
from backend.study_catalog import study
from backend.survey import Item, RespondentState, load_respondent

T = TypeVar("T")


def get_session(request: Request) -> Iterator[Session]:
    """An ORM session, opened and closed in the thread pool (see above)."""
    with request.app.state.sessions() as session:
        yield session


async def get_survey_connection(request: Request) -> AsyncIterator[Connection]:
    """An autocommit connection for the survey's Core statements (see backend.survey), from
    the pool: the routes that take it may run in the thread pool."""
    with request.app.state.survey_engine.connect() as connection:
        yield connection


def loop_connection(request: Request) -> AbstractContextManager[Connection]:
    """The worker's own autocommit connection (``backend.db.LoopConnection``), for a ``with``
    block in an ``async def`` route that does not await inside it."""
    return request.app.state.loop_connection.use()


async def off_loop(request: Request, work: Callable[[Connection], T]) -> T:
    """Run ``work`` with a pooled autocommit connection in the thread pool: the survey's
    writes that commit outside the one awaited statement (a session started, tier 1, the last
    answer) wait for the disk's flush there, and the event loop keeps serving answers
    meanwhile."""
    engine = request.app.state.survey_engine

    def run() -> T:
        with engine.connect() as connection:
            return work(connection)

    return await run_in_threadpool(run)


def hot_path_context(request: Request) -> tuple[Settings, dict[str, Item]]:
    """The settings and the study's items, read directly: the survey's busiest routes skip
    FastAPI's dependency machinery, which cost more per request than their statement."""
    settings = request.app.state.settings
    return settings, study(settings).items


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_items(request: Request) -> dict[str, Item]:
    """The study's items as the imported publication makes them now (``STUDY_ITEMS``)."""
    return study(request.app.state.settings).items


NO_SESSION = "session: no survey session; start one with POST /api/session"
SessionDep = Annotated[Session, Depends(get_session)]
SurveyConnectionDep = Annotated[Connection, Depends(get_survey_connection)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
ItemsDep = Annotated[dict[str, Item], Depends(get_items)]


def signed_respondent_id(request: Request, settings: Settings) -> str | None:
    """The respondent the cookie names, if its signature holds (the database not asked)."""
    return respondent_from_token(request.cookies.get(RESPONDENT_COOKIE), settings.secret_key)


def respondent_id_from_cookie(request: Request, settings: Settings) -> str:
    """The respondent the cookie names (its signature checked, the database not asked)."""
    respondent_id = signed_respondent_id(request, settings)
    if respondent_id is None:
        raise HTTPException(401, NO_SESSION)
    return respondent_id


def require_respondent(respondent: RespondentState | None) -> RespondentState:
    if respondent is None:
        raise HTTPException(401, NO_SESSION)
    return respondent


def cookie_respondent(request: Request, connection: Connection, settings: Settings,
                      items: dict[str, Item]) -> RespondentState | None:
    """The respondent this browser's cookie names, loaded; None without a valid cookie or a
    stored respondent (``optional_respondent`` for the routes that skip dependencies)."""
    respondent_id = signed_respondent_id(request, settings)
    if respondent_id is None:
        return None
    return load_respondent(connection, respondent_id, items)


async def optional_respondent(request: Request, connection: SurveyConnectionDep,
                              settings: SettingsDep) -> RespondentState | None:
    return cookie_respondent(request, connection, settings, study(settings).items)


async def current_respondent(
        respondent: Annotated[RespondentState | None, Depends(optional_respondent)]
) -> RespondentState:
    return require_respondent(respondent)


RespondentDep = Annotated[RespondentState, Depends(current_respondent)]
OptionalRespondentDep = Annotated[RespondentState | None, Depends(optional_respondent)]
