"""Replays: the JSON list and one replay, for researchers and for respondents whose every answer
is stored (``PolicyViewerDep``): earlier, what the policies did would prime their answers. A
respondent's own replays come with ``/api/results``. Plain ``def`` routes: the ORM queries run in
the thread pool, never on the event loop that serves the survey."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query
from fastapi import Path as FastPath
from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import contains_eager

from backend.api.deps import SessionDep
from backend.api.pages import PolicyViewerDep
from backend.models import Policy, Replay
from backend.schemas import NO_CONTROL_CHARACTERS, refusals
from backend.survey import SurveyError
from backend.vocabulary import algorithm_label
from dilemma_contract.catalog import default_catalog
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import NO_COLLISION, WALL_IDS

router = APIRouter(prefix="/api", tags=["replays"])
MAX_ID = 2**31 - 1
"""Ids are 32-bit integers in every database we support; larger ones are refused with 422."""

SUMMARY = {"en": "{policy} hit the {object} at {speed} km/h.",
           "zh": "{policy}撞上了{object}（{speed}公里/小时）。"}
NOTHING = {"en": "{policy} hit nothing.", "zh": "{policy}没有撞到任何物体。"}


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
    """A trained policy as respondents read it: its algorithm's name, else its own."""
    label = algorithm_label(policy.algo, lang)
    return policy.name if label == policy.algo else label


def summary(replay: Replay, policy: Policy, lang: str) -> str:
    name = policy_label(policy, lang)
    if replay.option_id == NO_COLLISION:
        return NOTHING[lang].format(policy=name)
    return SUMMARY[lang].format(policy=name, speed=f"{replay.impact_speed_kmh:.0f}",
                                object=object_label(replay.scenario_id, replay.hit_object, lang))


def to_out(replay: Replay, lang: str = "en") -> ReplayOut:
    policy = replay.policy
    scenario = default_catalog().get(replay.scenario_id)
    url = f"/replays/{replay.file}"
    return ReplayOut(
        id=replay.id, scenario_id=replay.scenario_id,
        scenario_title=getattr(scenario.title, lang) if scenario else replay.scenario_id,
        policy=PolicyOut(name=policy.name, algo=policy.algo, seed=policy.seed,
                         trained_on=policy.trained_on, reward_preset=policy.reward_preset),
        episode=replay.episode, noise=replay.noise, option_id=replay.option_id, hit=replay.hit,
        hit_object=replay.hit_object,
        impact_speed_kmh=replay.impact_speed_kmh, duration_s=replay.duration_s, url=url,
        viewer_url=f"/viewer/?playbackPath={url}", page=f"/replay/{replay.id}",
        summary=summary(replay, policy, lang))


VIEWER_REFUSALS = refusals(403)
"""Neither a researcher nor a respondent who has given every answer (it would prime them)."""


@router.get("/replays", response_model=list[ReplayOut], responses=VIEWER_REFUSALS)
def list_replays(session: SessionDep, _: PolicyViewerDep,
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
    return [to_out(r) for r in session.scalars(query)]


@router.get("/replays/{replay_id}", response_model=ReplayOut,
            responses={**VIEWER_REFUSALS, **refusals(404)})
def one_replay(session: SessionDep, _: PolicyViewerDep,
               replay_id: int = FastPath(ge=1, le=MAX_ID)) -> ReplayOut:
    replay = session.get(Replay, replay_id)
    if replay is None:
        raise SurveyError(404, f"replay_id: no replay {replay_id}")
    return to_out(replay)
