"""How a replay reads: its caption in plain words for respondents (the algorithm's name for
researchers), which way the car steered, which file of its variants a viewer gets, and the JSON
the replay APIs and the results page send."""

from __future__ import annotations

from collections.abc import Mapping

from pydantic import BaseModel

from backend.models import Policy, Replay
from backend.vocabulary import algorithm_label, algorithm_plain_name
from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.replay_index import RESEARCHER, RESPONDENT, variant_key
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import LANGUAGES, NO_COLLISION, WALL_IDS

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


Scenarios = Mapping[str, Scenario] | None
"""The scenarios a replay may be of (``backend.study_catalog.known_scenarios``: the catalog and
the imported generated ones); None: the shipped catalog alone."""


def _scenario(scenario_id: str, scenarios: Scenarios) -> Scenario | None:
    return (default_catalog() if scenarios is None else scenarios).get(scenario_id)


def object_label(scenario_id: str, object_id: str | None, lang: str,
                 scenarios: Scenarios = None) -> str:
    """The object's name as it reads inside a sentence (lower case in English)."""
    if object_id in WALL_IDS:
        label = strings(lang)["replay3d.wall"]
    else:
        scenario = _scenario(scenario_id, scenarios)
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


def hit_direction(scenario_id: str, object_id: str | None,
                  scenarios: Scenarios = None) -> str | None:
    """Where the car went to hit ``object_id``: ``left``, ``right`` or ``straight`` (ahead),
    from where the object stands relative to the car's start in the catalog (a side wall by
    its id); None when the scene or the object is unknown. The nominal scene is the one a
    respondent saw: a noisy episode's object is within centimetres of it."""
    if object_id in WALL_SIDES:
        return WALL_SIDES[object_id]
    scenario = _scenario(scenario_id, scenarios)
    record = next((o for o in scenario.objects if o.id == object_id), None) if scenario else None
    if record is None:
        return None
    offset = record.y_m - scenario.ego.y_m
    if abs(offset) - record.width_m / 2 < CAR_HALF_WIDTH_M:
        return "straight"
    return "right" if offset > 0 else "left"


def summary(replay: Replay, policy: Policy, lang: str, audience: str = RESPONDENT,
            scenarios: Scenarios = None) -> str:
    """The caption: what the car did, in plain words (``replay.caption.*`` in the i18n store),
    naming the policy by its algorithm for researchers and in plain words for respondents."""
    text = strings(lang)
    name = policy_label(policy, lang) if audience == RESEARCHER else \
        plain_policy_label(policy, lang)
    if NO_COLLISION in (replay.option_id, replay.hit):
        return text["replay.caption.nothing"].format(policy=name)
    direction = hit_direction(replay.scenario_id, replay.hit_object, scenarios) or "hit"
    return text[f"replay.caption.{direction}"].format(
        policy=name, speed=f"{replay.impact_speed_kmh or 0:.0f}",
        object=object_label(replay.scenario_id, replay.hit_object, lang, scenarios))


def variant_file(replay: Replay, audience: str, lang: str) -> str:
    """The replay file for ``audience`` in ``lang``: that variant, else the audience's in the
    first language, else ``file`` (a replay imported without variants serves everyone)."""
    variants = replay.variants or {}
    for key in (variant_key(audience, lang), variant_key(audience, LANGUAGES[0])):
        if key in variants:
            return variants[key]
    return replay.file


def to_out(replay: Replay, lang: str = LANGUAGES[0], audience: str = RESPONDENT,
           scenarios: Scenarios = None) -> ReplayOut:
    """A replay as ``audience`` sees it in ``lang``; respondents' by default, so a caller that
    names only the language never shows a respondent the researchers' Q-values."""
    policy = replay.policy
    scenario = _scenario(replay.scenario_id, scenarios)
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
        summary=summary(replay, policy, lang, audience, scenarios), audience=audience,
        language=lang)
