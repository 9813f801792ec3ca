"""The catalog check: every object the car can reach must belong to an answer option.

A respondent can only choose among a scenario's options, so an episode that ends on an object no
option covers (say a side wall the text never mentions) cannot be compared with anyone's answer.
The oracle's search visits every reachable outcome of the nominal scene; any reachable object
outside every option's targets is a defect of the scenario file, named with file, object and
the options it could join.
"""

from __future__ import annotations

from dataclasses import dataclass

from dilemma_contract.catalog import CATALOG_DIR, Scenario
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED
from trainer.oracle import solve

REACHABILITY_PRESET = "baseline"
"""Which objects are reachable does not depend on the reward; any preset's search finds them."""


@dataclass(frozen=True)
class CatalogProblem:
    """A reachable object that no option of its scenario covers."""

    scenario: str
    object_id: str
    kind: str

    def message(self, scenario: Scenario) -> str:
        same_kind = [o.id for o in scenario.options if o.outcome == self.kind]
        hint = (f"add it to the targets of option {' or '.join(same_kind)}" if same_kind
                else f"add an option with outcome {self.kind!r} that targets it")
        return (f"{CATALOG_DIR / (self.scenario + '.toml')}: object {self.object_id!r} "
                f"({self.kind}) is reachable but belongs to no option; {hint}, or change the "
                f"geometry so the car cannot reach it")


def reachable_objects(scenario: Scenario) -> list[str]:
    """Every object an action sequence can hit in the nominal scene (``none``: no collision)."""
    return sorted(solve(scenario, REACHABILITY_PRESET).best_by_object)


def check_scenario(scenario: Scenario) -> list[CatalogProblem]:
    kinds = scenario.object_kinds
    return [
        CatalogProblem(scenario.id, obj, kinds[obj])
        for obj in reachable_objects(scenario)
        if obj != NO_COLLISION and scenario.option_for(obj) == UNLISTED
    ]
