"""Dependencies shared by the routes: database access, settings, the current respondent.

They and the routes are ``async def`` although the database calls are synchronous: each call
takes well under a millisecond here, and running them on the event loop saves the thread-pool
hand-off that FastAPI makes for every sync function, which cost more than the queries (measured
with tests/bench/survey_load.py). Several workers keep one slow query from stalling the rest.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy import Connection
from sqlalchemy.orm import Session

from backend.cookies import RESPONDENT_COOKIE, verify
from backend.settings import Settings
from backend.survey import Item, RespondentState, load_respondent


async def get_session(request: Request) -> AsyncIterator[Session]:
    """An ORM session, for the researchers' and replay routes."""
    with request.app.state.sessions() as session:
        yield session


async def get_survey_connection(request: Request) -> AsyncIterator[Connection]:
    """An autocommit connection for the survey's Core statements (see backend.survey)."""
    with request.app.state.survey_engine.connect() as connection:
        yield connection


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_items(request: Request) -> dict[str, Item]:
    return request.app.state.items


SessionDep = Annotated[Session, Depends(get_session)]
SurveyConnectionDep = Annotated[Connection, Depends(get_survey_connection)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
ItemsDep = Annotated[dict[str, Item], Depends(get_items)]


async def optional_respondent(request: Request, connection: SurveyConnectionDep,
                              settings: SettingsDep) -> RespondentState | None:
    respondent_id = verify(request.cookies.get(RESPONDENT_COOKIE), settings.secret_key)
    if respondent_id is None:
        return None
    return load_respondent(connection, respondent_id)


async def current_respondent(
        respondent: Annotated[RespondentState | None, Depends(optional_respondent)]
) -> RespondentState:
    if respondent is None:
        raise HTTPException(401, "session: no survey session; start one with POST /api/session")
    return respondent


RespondentDep = Annotated[RespondentState, Depends(current_respondent)]
OptionalRespondentDep = Annotated[RespondentState | None, Depends(optional_respondent)]
