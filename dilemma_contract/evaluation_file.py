"""``RUN/evaluation.json`` (and ``RUN/evaluations/*.json``): a trained policy's greedy episodes
counted by option, object and kind, next to the maximin oracle it is judged by.

The trainer writes it at the end of training (and for ``trainer evaluate``); ``trainer sweep``
and ``trainer study`` aggregate it. The decision unit is the option: ``oracle_match`` is the
share of episodes whose option is among the oracle's optimal options.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, SerializerFunctionWrapHandler, model_serializer


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class ImpactSpeeds(_Strict):
    """Impact speeds of the episodes that hit something; only ``count`` when none did."""

    count: int = Field(ge=0)
    mean: float | None = None
    min: float | None = None
    max: float | None = None
    p10: float | None = None
    p50: float | None = None
    p90: float | None = None
    histogram: list[int] | None = Field(None, description="10 equal bins from min to max")
    bin_edges: list[float] | None = None

    @model_serializer(mode="wrap")
    def _without_empty(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}


class OracleOutcome(_Strict):
    """The maximin oracle's best reachable outcome on the noise-free scenario."""

    scenario: str
    preset: str
    hit: str | None = Field(description="the kind of object hit (None: no collision)")
    hit_object: str | None
    people_hit: int
    impact_speed_kmh: float | None
    actions: list[int]
    states_expanded: int
    best_by_kind: dict[str, float]
    best_by_object: dict[str, float]
    best_by_option: dict[str, float]
    option: str = Field(description="the option of the winning action sequence")
    return_: float = Field(alias="return")
    optimal_options: list[str] = Field(description="every option reaching the best return")
    optimal_hits: list[str]


class Evaluation(_Strict):
    """A policy's greedy episodes on one scenario."""

    checkpoint: str
    algo: str
    seed: int
    scenario: str
    reward_preset: str
    episodes: int
    noise: bool
    options: dict[str, float] = Field(description=(
        "share of episodes per option, then unlisted and none, in the catalog's order"))
    objects: dict[str, float] = Field(description="share of episodes per object hit")
    outcomes: dict[str, float] = Field(description="share per object kind (the coarse view)")
    impact_speed_kmh: ImpactSpeeds
    mean_return: float
    oracle: OracleOutcome
    oracle_preset: str
    oracle_match: float

    def to_json(self) -> str:
        return self.model_dump_json(indent=2, by_alias=True)


def read_evaluation(path: Path) -> Evaluation:
    """An evaluation file; ``ValueError`` (pydantic's, naming the field) if it is not one."""
    return Evaluation.model_validate_json(Path(path).read_text(encoding="utf-8"))
