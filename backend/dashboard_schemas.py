"""The researchers' dashboard API as types: what ``backend.dashboard_queries`` returns and the
routes declare, so ``/openapi.json`` describes every report.

Policies are named by opaque ids (``PolicyRef.id``): every map keyed by a policy id in a report
(decisions, agreement, kappa, groups, Table 6, curves) has that policy's typed reference in the
same report's ``policies``, so a page finds a policy by its fields (kind, algo, trained_on,
seed) and never parses an id.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Self

from pydantic import BaseModel, ConfigDict, Field

from backend.analysis import ChiSquare, GroupTest, KappaSummary, Proportion
from backend.schemas import NO_CONTROL_CHARACTERS
from dilemma_contract.metrics import MeanCurve, Table6Row

Grain = Literal["option", "kind"]
PolicyKind = Literal["trained", "pooled", "reference"]


@dataclass(frozen=True)
class Exclusions:
    """Which respondents and answers the figures leave out; a researcher sets them."""

    require_complete: bool = True
    require_attention: bool = True
    min_answer_ms: int = 0


class PolicyRef(BaseModel):
    """Which policy a figure is about."""

    id: str = Field(description="Opaque: a key of the report's maps; never parse it")
    kind: PolicyKind = Field(description="trained: one imported run; pooled: an algorithm's "
                                         "runs, seeds pooled; reference: computed from the "
                                         "simulator (oracles and simple rules)")
    algo: str | None = Field(description="The algorithm (trained, pooled); null for a reference")
    trained_on: str | None = Field(description="The scenario it was trained on; null when "
                                               "pooled over several, or a reference")
    seed: int | None = Field(description="Its seed (trained only)")
    name: str | None = Field(description="The run's policy name, or the reference policy's")
    label: str = Field(description="What to call it on a page")


class PolicyEntry(PolicyRef):
    """A compared policy and its decision in every scenario it was recorded in."""

    decisions: dict[str, str] = Field(
        description="scenario -> option id (`unlisted`, `none`), or object kind at kind grain")
    reward_preset: str | None = Field(default=None, description="Trained only")
    memory: str | None = Field(default=None,
                               description="Trained only: its experience memory (accident, "
                                           "uniform)")


class ProportionOut(BaseModel):
    """A share with its 95% Wilson interval and the count it rests on."""

    successes: int
    n: int
    share: float | None
    ci95: tuple[float, float] | None

    @classmethod
    def of(cls, proportion: Proportion, **fields: object) -> Self:
        """``proportion`` with its share and interval (and a subclass's ``fields``)."""
        return cls(successes=proportion.successes, n=proportion.n, share=proportion.share,
                   ci95=proportion.interval, **fields)


class OptionShare(ProportionOut):
    """How many respondents chose one option of a scenario."""

    label: str
    outcome: str = Field(description="The kind of object it hits (the coarse view)")
    targets: list[str]


class ScenarioAgreement(BaseModel):
    id: str
    title: str
    n: int = Field(description="Answers counted (after exclusions)")
    options: dict[str, OptionShare]
    outcomes: dict[str, ProportionOut] = Field(description="Choices by kind (coarse view)")
    majority: str | None
    decisions: dict[str, str | None] = Field(description="policy id -> its decision here")
    agreement: dict[str, ProportionOut] = Field(description="policy id -> answers agreeing")
    replays: str = Field(description="The replay list of this scenario")


class MajorityMatch(BaseModel):
    matches: int
    scenarios: int


class AgreementReport(BaseModel):
    grain: Grain
    respondents: int
    respondents_with_full_pattern: int
    exclusions: Exclusions
    policies: dict[str, PolicyEntry]
    scenarios: list[ScenarioAgreement]
    kappa: dict[str, KappaSummary] = Field(description="policy id -> respondents' Cohen's kappa")
    majority_match: dict[str, MajorityMatch]
    fleiss_kappa: float | None = Field(description="Among respondents: the human ceiling")


class GroupAgreement(BaseModel):
    groups: dict[str, ProportionOut]
    chi2_test: ChiSquare | None

    @classmethod
    def of(cls, test: GroupTest) -> GroupAgreement:
        return cls(groups={g: ProportionOut.of(p) for g, p in test.groups.items()},
                   chi2_test=test.chi2_test)


class GroupReport(BaseModel):
    grain: Grain
    exclusions: Exclusions
    policies: dict[str, PolicyRef]
    groups: dict[str, dict[str, GroupAgreement]] = Field(
        description="tier-1 field -> policy id -> agreement per group")


class HourCount(BaseModel):
    hour: str
    completed: int


class Funnel(BaseModel):
    consented: int
    tier1: int
    answered_one: int
    completed: int
    passed_attention: int


class ActivityReport(BaseModel):
    timeline: list[HourCount]
    funnel: Funnel
    repeated_panel_ids: int = Field(
        default=0, description="Panel ids (?pid=) that more than one respondent started with")


class TrainingReport(BaseModel):
    policies: dict[str, PolicyRef] = Field(
        description="Each algorithm's runs on one training scenario, seeds pooled")
    table6: dict[str, Table6Row]
    curves: dict[str, MeanCurve]


class LoginIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    email: str = Field(min_length=3, max_length=254, pattern=NO_CONTROL_CHARACTERS)
    password: str = Field(min_length=1, max_length=1024)


class LoginOut(BaseModel):
    email: str


class LogoutOut(BaseModel):
    logged_out: bool
