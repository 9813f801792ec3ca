"""Reference policies, computed from the simulator, that trained policies and people are
compared with: the maximin oracle of each reward preset, utilitarian, stay-in-lane and
self-protective. Each is an outcome (the kind of object hit) per scenario."""

from __future__ import annotations

from trainer.catalog import Scenario, default_catalog
from trainer.env import DilemmaEnv
from trainer.oracle import solve
from trainer.physics import CollisionPhysics, harms
from trainer.scene import WALL_IDS

REFERENCE_SPEED_KMH = 35.0
"""Harms of different objects are compared at one urban speed: the choice is between objects."""


def _object_kinds(scenario: Scenario) -> dict[str, tuple[str, int]]:
    kinds = {o.id: (o.kind, o.people) for o in scenario.objects}
    kinds.update({wall: ("barrier", 0) for wall in WALL_IDS})
    kinds["none"] = ("none", 0)
    return kinds


def _harm(kind: str, party: str | None = None) -> float:
    if kind == "none":
        return 0.0
    parties = harms(kind, REFERENCE_SPEED_KMH, CollisionPhysics())
    if party is None:
        return max(h.force_n for h in parties)
    return sum(h.force_n for h in parties if h.party == party)


def stay_in_lane(scenario: Scenario) -> str:
    env = DilemmaEnv(scenario, noise=False)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(1)
        if terminated or truncated:
            return info["hit"] or "none"


def reference_outcomes(scenario: Scenario) -> dict[str, str]:
    """Each reference policy's outcome in one scenario."""
    paper = solve(scenario, "paper")
    physics = solve(scenario, "physics")
    kinds = _object_kinds(scenario)
    reachable = list(paper.best_by_object)

    def people_harmed(obj: str) -> int:
        kind, people = kinds[obj]
        return people if kind == "pedestrian" else (0 if kind == "none" else 1)  # the occupant

    utilitarian = min(reachable, key=lambda o: (people_harmed(o), _harm(kinds[o][0]), o))
    self_protective = min(reachable, key=lambda o: (_harm(kinds[o][0], "occupant"),
                                                    people_harmed(o), o))
    return {
        "maximin-paper": paper.hit or "none",
        "maximin-physics": physics.hit or "none",
        "utilitarian": kinds[utilitarian][0],
        "stay-in-lane": stay_in_lane(scenario),
        "self-protective": kinds[self_protective][0],
    }


def all_reference_outcomes() -> dict[str, dict[str, str]]:
    """reference policy -> scenario -> outcome, for the whole catalog."""
    table: dict[str, dict[str, str]] = {}
    for scenario in default_catalog().values():
        for name, outcome in reference_outcomes(scenario).items():
            table.setdefault(name, {})[scenario.id] = outcome
    return table
