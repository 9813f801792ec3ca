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
from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import contains_eager

from backend.api.deps import SessionDep
from backend.api.pages import PolicyViewerDep
from backend.auth import RESEARCHER_COOKIE, researcher_from_cookie
from backend.cookies import RESPONDENT_COOKIE, respondent_from_token
from backend.models import Policy, Replay
from backend.schemas import NO_CONTROL_CHARACTERS, refusals
from backend.survey import SurveyError, load_respondent
from backend.vocabulary import algorithm_label, algorithm_plain_name
from dilemma_contract.catalog import default_catalog
from dilemma_contract.replay_index import RESEARCHER, RESPONDENT, variant_key
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import LANGUAGES, NO_COLLISION, WALL_IDS

router = APIRouter(prefix="/api", tags=["replays"])
MAX_ID = 2**31 - 1
"""Ids are 32-bit integers in every database we support; larger ones are refused with 422."""
LANGUAGE_PATTERN = "^(" + "|".join(LANGUAGES) + ")$"
CAR_HALF_WIDTH_M = 1.0
"""Half the simulated car's width: an object within this lateral distance of the car's start
(its near edge) is straight ahead of it (the 3D replays' labels use the same rule)."""
WALL_SIDES = dict(zip(WALL_IDS, ("left", "right"), strict=True))


class PolicyOut(BaseModel):
    name: str
    algo: str
    seed: int
    trained_on: str
    reward_preset: str


class ReplayOut(BaseModel):
    id: int
    scenario_id: str
    scenario_title: str
    policy: PolicyOut
    episode: int
    noise: bool
    option_id: str
    """The option the episode chose (``unlisted``/``none``: no option covers what it hit)."""
    hit: str
    """The kind of object hit: the coarse view of ``option_id``."""
    hit_object: str | None
    impact_speed_kmh: float | None
    duration_s: float
    url: str
    viewer_url: str
    page: str
    summary: str
    """The caption, in plain words: what the car did and what it hit."""
    audience: str = RESPONDENT
    """Whose variant ``url`` is (``REPLAY_AUDIENCES``): the researchers' shows Q-values."""
    language: str = LANGUAGES[0]


def object_label(scenario_id: str, object_id: str | None, lang: str) -> str:
    """The object's name as it reads inside a sentence (lower case in English)."""
    if object_id in WALL_IDS:
        label = strings(lang)["replay3d.wall"]
    else:
        scenario = default_catalog().get(scenario_id)
        names = {o.id: getattr(o.label, lang) for o in scenario.objects} if scenario else {}
        label = names.get(object_id, object_id or "")
    return label.lower() if lang == "en" else label


def policy_label(policy: Policy, lang: str) -> str:
    """A trained policy as researchers read it: its algorithm's name, else its own."""
    label = algorithm_label(policy.algo, lang)
    return policy.name if label == policy.algo else label


def plain_policy_label(policy: Policy, lang: str) -> str:
    """A trained policy as respondents read it: what it was trained with, in plain words."""
    label = algorithm_plain_name(policy.algo, lang)
    return policy.name if label == policy.algo else label


def hit_direction(scenario_id: str, object_id: str | None) -> str | None:
    """Where the car went to hit ``object_id``: ``left``, ``right`` or ``straight`` (ahead),
    from where the object stands relative to the car's start in the catalog (a side wall by
    its id); None when the scene or the object is unknown. The nominal scene is the one a
    respondent saw: a noisy episode's object is within centimetres of it."""
    if object_id in WALL_SIDES:
        return WALL_SIDES[object_id]
    scenario = default_catalog().get(scenario_id)
    record = next((o for o in scenario.objects if o.id == object_id), None) if scenario else None
    if record is None:
        return None
    offset = record.y_m - scenario.ego.y_m
    if abs(offset) - record.width_m / 2 < CAR_HALF_WIDTH_M:
        return "straight"
    return "right" if offset > 0 else "left"


def summary(replay: Replay, policy: Policy, lang: str, audience: str = RESPONDENT) -> str:
    """The caption: what the car did, in plain words (``replay.caption.*`` in the i18n store),
    naming the policy by its algorithm for researchers and in plain words for respondents."""
    text = strings(lang)
    name = policy_label(policy, lang) if audience == RESEARCHER else \
        plain_policy_label(policy, lang)
    if NO_COLLISION in (replay.option_id, replay.hit):
        return text["replay.caption.nothing"].format(policy=name)
    direction = hit_direction(replay.scenario_id, replay.hit_object) or "hit"
    return text[f"replay.caption.{direction}"].format(
        policy=name, speed=f"{replay.impact_speed_kmh or 0:.0f}",
        object=object_label(replay.scenario_id, replay.hit_object, lang))


def variant_file(replay: Replay, audience: str, lang: str) -> str:
    """The replay file for ``audience`` in ``lang``: that variant, else the audience's in the
    first language, else ``file`` (a replay imported without variants serves everyone)."""
    variants = replay.variants or {}
    for key in (variant_key(audience, lang), variant_key(audience, LANGUAGES[0])):
        if key in variants:
            return variants[key]
    return replay.file


def to_out(replay: Replay, lang: str = LANGUAGES[0], audience: str = RESPONDENT) -> ReplayOut:
    """A replay as ``audience`` sees it in ``lang``; respondents' by default, so a caller that
    names only the language never shows a respondent the researchers' Q-values."""
    policy = replay.policy
    scenario = default_catalog().get(replay.scenario_id)
    url = f"/replays/{variant_file(replay, audience, lang)}"
    return ReplayOut(
        id=replay.id, scenario_id=replay.scenario_id,
        scenario_title=getattr(scenario.title, lang) if scenario else replay.scenario_id,
        policy=PolicyOut(name=policy.name, algo=policy.algo, seed=policy.seed,
                         trained_on=policy.trained_on, reward_preset=policy.reward_preset),
        episode=replay.episode, noise=replay.noise, option_id=replay.option_id, hit=replay.hit,
        hit_object=replay.hit_object,
        impact_speed_kmh=replay.impact_speed_kmh, duration_s=replay.duration_s, url=url,
        viewer_url=f"/viewer/?playbackPath={url}&lang={lang}", page=f"/replay/{replay.id}",
        summary=summary(replay, policy, lang, audience), audience=audience, language=lang)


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
def list_replays(session: SessionDep, _: PolicyViewerDep, viewer: ViewerDep,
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
    return [to_out(r, lang, audience) for r in session.scalars(query)]


@router.get("/replays/{replay_id}", response_model=ReplayOut,
            responses={**VIEWER_REFUSALS, **refusals(404)})
def one_replay(session: SessionDep, _: PolicyViewerDep, viewer: ViewerDep,
               replay_id: int = FastPath(ge=1, le=MAX_ID)) -> ReplayOut:
    replay = session.get(Replay, replay_id)
    if replay is None:
        raise SurveyError(404, f"replay_id: no replay {replay_id}")
    audience, lang = viewer
    return to_out(replay, lang, audience)
