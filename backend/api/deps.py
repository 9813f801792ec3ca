"""Dependencies shared by the routes: the database session, settings, the current respondent.

They and the routes are ``async def`` although the database calls are synchronous: each call
takes well under a millisecond here, and running them on the event loop saves the thread-pool
hand-off that FastAPI makes for every sync function, which cost more than the queries (measured
with tests/bench/survey_load.py). Several workers keep one slow query from stalling the rest.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.orm import Session, joinedload

from backend.cookies import RESPONDENT_COOKIE, verify
from backend.models import Respondent
from backend.settings import Settings
from backend.survey import Item


async def get_session(request: Request) -> AsyncIterator[Session]:
    with request.app.state.sessions() as session:
        yield session


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_items(request: Request) -> dict[str, Item]:
    return request.app.state.items


SessionDep = Annotated[Session, Depends(get_session)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
ItemsDep = Annotated[dict[str, Item], Depends(get_items)]


async def optional_respondent(request: Request, session: SessionDep,
                        settings: SettingsDep) -> Respondent | None:
    respondent_id = verify(request.cookies.get(RESPONDENT_COOKIE), settings.secret_key)
    if respondent_id is None:
        return None
    # the answers come in the same round trip: nearly every survey request needs them
    return session.get(Respondent, respondent_id, options=[joinedload(Respondent.answers)])


async def current_respondent(respondent: Annotated[Respondent | None, Depends(optional_respondent)]
                       ) -> Respondent:
    if respondent is None:
        raise HTTPException(401, "session: no survey session; start one with POST /api/session")
    return respondent


RespondentDep = Annotated[Respondent, Depends(current_respondent)]
OptionalRespondentDep = Annotated[Respondent | None, Depends(optional_respondent)]
