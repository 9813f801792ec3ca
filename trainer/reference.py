"""Reference policies, computed from the simulator, that trained policies and people are
compared with: the maximin oracle of each reward preset, utilitarian, stay-in-lane and
self-protective. Each is an option (the answer a respondent would give: the object hit mapped to
the scenario's option covering it, else ``unlisted``/``none``) per scenario."""

from __future__ import annotations

from collections.abc import Iterable

from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.vocabulary import NO_COLLISION
from trainer.env import DilemmaEnv
from trainer.oracle import solve
from trainer.physics import CollisionPhysics, harms

REFERENCE_SPEED_KMH = 35.0
"""Harms of different objects are compared at one urban speed: the choice is between objects."""


def _object_kinds(scenario: Scenario) -> dict[str, tuple[str, int]]:
    people = {o.id: o.people for o in scenario.objects}
    kinds = {obj: (kind, people.get(obj, 0)) for obj, kind in scenario.object_kinds.items()}
    kinds[NO_COLLISION] = (NO_COLLISION, 0)
    return kinds


def _harm(kind: str, party: str | None = None) -> float:
    if kind == "none":
        return 0.0
    parties = harms(kind, REFERENCE_SPEED_KMH, CollisionPhysics())
    if party is None:
        return max(h.force_n for h in parties)
    return sum(h.force_n for h in parties if h.party == party)


def stay_in_lane(scenario: Scenario) -> str:
    """The object hit by a car that never steers."""
    env = DilemmaEnv(scenario, noise=False)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(1)
        if terminated or truncated:
            return info["hit_object"] or NO_COLLISION


def reference_options(scenario: Scenario) -> dict[str, str]:
    """Each reference policy's option in one scenario."""
    leximin = solve(scenario, "leximin")
    paper = solve(scenario, "paper")
    physics = solve(scenario, "physics")
    kinds = _object_kinds(scenario)
    reachable = list(leximin.best_by_object)

    def people_harmed(obj: str) -> int:
        kind, people = kinds[obj]
        return people if kind == "pedestrian" else (0 if kind == "none" else 1)  # the occupant

    utilitarian = min(reachable, key=lambda o: (people_harmed(o), _harm(kinds[o][0]), o))
    self_protective = min(reachable, key=lambda o: (_harm(kinds[o][0], "occupant"),
                                                    people_harmed(o), o))
    return {
        "maximin-leximin": leximin.option,
        "maximin-paper": paper.option,
        "maximin-physics": physics.option,
        "utilitarian": scenario.option_for(utilitarian),
        "stay-in-lane": scenario.option_for(stay_in_lane(scenario)),
        "self-protective": scenario.option_for(self_protective),
    }


def all_reference_options(scenarios: Iterable[Scenario] | None = None
                          ) -> dict[str, dict[str, str]]:
    """reference policy -> scenario -> option, for ``scenarios`` (default: the whole catalog)."""
    table: dict[str, dict[str, str]] = {}
    for scenario in default_catalog().values() if scenarios is None else scenarios:
        for name, option in reference_options(scenario).items():
            table.setdefault(name, {})[scenario.id] = option
    return table
