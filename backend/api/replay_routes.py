"""Replays: the JSON list and one replay, for researchers and for respondents whose every answer
is stored (``PolicyViewerDep``): earlier, what the policies did would prime their answers. A
respondent's own replays come with ``/api/results``. Each replay has a variant per audience and
language (``Replay.variants``): researchers get theirs (the HUD shows the action and Q-values),
everyone else the respondents', in ``?lang=`` or the respondent's language. Plain ``def``
routes: the ORM queries run in the thread pool, never on the event loop that serves the
survey."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request
from fastapi import Path as FastPath
from sqlalchemy import select
from sqlalchemy.orm import contains_eager

from backend.api.deps import SessionDep, SettingsDep
from backend.api.pages import PolicyViewerDep
from backend.auth import RESEARCHER_COOKIE, researcher_from_cookie
from backend.cookies import RESPONDENT_COOKIE, respondent_from_token
from backend.models import Policy, Replay
from backend.replay_views import ReplayOut, to_out
from backend.schemas import NO_CONTROL_CHARACTERS, refusals
from backend.study_catalog import known_scenarios
from backend.survey import SurveyError, load_respondent
from dilemma_contract.replay_index import RESEARCHER, RESPONDENT
from dilemma_contract.vocabulary import LANGUAGES

router = APIRouter(prefix="/api", tags=["replays"])
MAX_ID = 2**31 - 1
"""Ids are 32-bit integers in every database we support; larger ones are refused with 422."""
LANGUAGE_PATTERN = "^(" + "|".join(LANGUAGES) + ")$"
def replay_viewer(request: Request,
                  lang: str | None = Query(None, pattern=LANGUAGE_PATTERN,
                                           description="the language of the replays and "
                                                       "their captions (default: the "
                                                       "respondent's, else the first)")
                  ) -> tuple[str, str]:
    """Who is watching, and in which language: a researcher's session sees the researchers'
    replays (with the action and Q-values), anyone else the respondents'; ``lang``, else the
    respondent's language, else the first. (Whether they may watch at all is
    ``PolicyViewerDep``'s.)"""
    state = request.app.state
    secret = state.settings.secret_key
    audience = RESPONDENT
    if request.cookies.get(RESEARCHER_COOKIE):
        with state.sessions() as session:
            if researcher_from_cookie(session, request.cookies[RESEARCHER_COOKIE], secret):
                audience = RESEARCHER
    if lang is None:
        respondent_id = respondent_from_token(request.cookies.get(RESPONDENT_COOKIE), secret)
        if respondent_id is not None:
            with state.survey_engine.connect() as connection:
                respondent = load_respondent(connection, respondent_id)
            if respondent is not None and respondent.locale in LANGUAGES:
                lang = respondent.locale
    return audience, lang or LANGUAGES[0]


ViewerDep = Annotated[tuple[str, str], Depends(replay_viewer)]


VIEWER_REFUSALS = refusals(403)
"""Neither a researcher nor a respondent who has given every answer (it would prime them)."""


@router.get("/replays", response_model=list[ReplayOut], responses=VIEWER_REFUSALS)
def list_replays(session: SessionDep, _: PolicyViewerDep, viewer: ViewerDep, settings: SettingsDep,
                 scenario: str | None = Query(None, max_length=64,
                                              pattern=NO_CONTROL_CHARACTERS),
                 algo: str | None = Query(None, max_length=32, pattern=NO_CONTROL_CHARACTERS),
                 outcome: Literal["pedestrian", "vehicle", "barrier", "none"] | None = None,
                 option: str | None = Query(None, max_length=64, pattern=NO_CONTROL_CHARACTERS)
                 ) -> list[ReplayOut]:
    query = select(Replay).join(Policy).options(contains_eager(Replay.policy)).order_by(
        Replay.scenario_id, Policy.algo, Policy.seed, Replay.episode)
    if scenario:
        query = query.where(Replay.scenario_id == scenario)
    if algo:
        query = query.where(Policy.algo == algo)
    if outcome:
        query = query.where(Replay.hit == outcome)
    if option:
        query = query.where(Replay.option_id == option)
    audience, lang = viewer
    scenarios = known_scenarios(settings.data_dir)
    return [to_out(r, lang, audience, scenarios) for r in session.scalars(query)]


@router.get("/replays/{replay_id}", response_model=ReplayOut,
            responses={**VIEWER_REFUSALS, **refusals(404)})
def one_replay(session: SessionDep, _: PolicyViewerDep, viewer: ViewerDep, settings: SettingsDep,
               replay_id: int = FastPath(ge=1, le=MAX_ID)) -> ReplayOut:
    replay = session.get(Replay, replay_id)
    if replay is None:
        raise SurveyError(404, f"replay_id: no replay {replay_id}")
    audience, lang = viewer
    return to_out(replay, lang, audience, known_scenarios(settings.data_dir))
