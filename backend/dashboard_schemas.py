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
Source = Literal["rollups", "scan"]
SOURCE_DESCRIPTION = (
    "Where the counts came from: rollups, the running totals of finished surveys kept with each "
    "last answer (the default view, as fast at ten million answers as at ten); scan, every "
    "stored answer (under a minimum time to answer, or with unfinished surveys counted)")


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

    successes: int = Field(description="Answers (or respondents) counted as agreeing or "
                                       "choosing")
    n: int = Field(description="Answers (or respondents) it rests on")
    share: float | None = Field(description="successes / n; null when n = 0")
    ci95: tuple[float, float] | None = Field(description="95% Wilson interval of share; null "
                                                         "when n = 0")

    @classmethod
    def of(cls, proportion: Proportion, **fields: object) -> Self:
        """``proportion`` with its share and interval (and a subclass's ``fields``)."""
        return cls(successes=proportion.successes, n=proportion.n, share=proportion.share,
                   ci95=proportion.interval, **fields)


class OptionShare(ProportionOut):
    """How many respondents chose one option of a scenario."""

    label: str = Field(description="The option's text in English")
    outcome: str = Field(description="The kind of object it hits (the coarse view)")
    targets: list[str] = Field(description="The objects (catalog ids, or a side wall) it hits")


class ScenarioAgreement(BaseModel):
    id: str = Field(description="Catalog scenario id")
    title: str = Field(description="Its title in English")
    n: int = Field(description="Answers counted (after exclusions)")
    options: dict[str, OptionShare] = Field(description="option id -> answers choosing it")
    outcomes: dict[str, ProportionOut] = Field(description="Choices by kind (coarse view)")
    majority: str | None = Field(description="The most chosen choice at the report's grain "
                                             "(ties: alphabetical first); null without answers")
    decisions: dict[str, str | None] = Field(description="policy id -> its decision here")
    agreement: dict[str, ProportionOut] = Field(description="policy id -> answers agreeing")
    replays: str = Field(description="The replay list of this scenario")


class MajorityMatch(BaseModel):
    matches: int = Field(description="Scenarios where the policy decides the respondents' "
                                     "majority choice")
    scenarios: int = Field(description="Scenarios with both a majority and a decision")


class StudyItems(BaseModel):
    item_set: Literal["catalog", "generated", "both"] = Field(
        description="STUDY_ITEMS: the hand-built catalog, the generated set, or both")
    dilemmas: int = Field(description="Dilemmas in the study")
    dilemmas_per_respondent: int = Field(
        description="DILEMMAS_PER_RESPONDENT: how many each respondent is asked, drawn at "
                    "random (0: all); the attention check comes on top")
    description: str = Field(description="The same in words")


class AgreementReport(BaseModel):
    grain: Grain = Field(description="What is compared: options (the decision unit) or kinds "
                                     "(coarse)")
    source: Source = Field(description=SOURCE_DESCRIPTION)
    respondents: int = Field(description="Respondents kept by the exclusions")
    respondents_with_full_pattern: int = Field(
        description="Of them, those with every scenario answered (the kappas' raters)")
    exclusions: Exclusions = Field(description="The exclusions applied")
    policies: dict[str, PolicyEntry] = Field(description="policy id -> the policy")
    scenarios: list[ScenarioAgreement] = Field(description="One per catalog scenario")
    kappa: dict[str, KappaSummary] = Field(
        description="policy id -> respondents' Cohen's kappa against it, each respondent's "
                    "over the scenarios they answered and the policy decided (policies that "
                    "decided at least one scenario)")
    majority_match: dict[str, MajorityMatch] = Field(
        description="policy id -> scenarios where it decides the majority's choice")
    fleiss_kappa: float | None = Field(
        description="Fleiss' kappa among respondents (human consensus) who answered every "
                    "scenario: how much they agree with one another beyond chance; not a bound "
                    "on a policy's mean Cohen's kappa, which can exceed it. Needs the same "
                    "raters on every scenario: null when no respondent answered them all (each "
                    "asked a random subset)")
    krippendorff_alpha: float | None = Field(
        default=None,
        description="Krippendorff's alpha (nominal) among every respondent counted, over the "
                    "scenarios each answered: the consensus that allows missing answers, so "
                    "it applies when each respondent is asked a random subset")
    consensus: Literal["fleiss_kappa", "krippendorff_alpha"] = Field(
        default="fleiss_kappa",
        description="Which of the two is the human consensus the dashboard shows: Fleiss' "
                    "kappa when every respondent counted answered every scenario, else "
                    "Krippendorff's alpha")
    study: StudyItems | None = Field(
        default=None, description="Which dilemmas the study asks (STUDY_ITEMS, "
                                  "DILEMMAS_PER_RESPONDENT)")


class GroupAgreement(BaseModel):
    groups: dict[str, ProportionOut] = Field(
        description="group -> answers agreeing with the policy (every scenario's answers)")
    respondents: dict[str, int] = Field(
        default_factory=dict, description="group -> respondents whose answers are counted")
    chi2_test: ChiSquare | None = Field(
        description="Chi-square test of independence of agreement and group (answers as the "
                    "unit); null when not computable")
    warning: str | None = Field(
        default=None, description="Set when the test's p-value is unreliable: an expected "
                                  "count below 5 (Cochran) or fewer than 10 respondents in a "
                                  "group (backend.analysis.MIN_EXPECTED_COUNT, "
                                  "MIN_RESPONDENTS_PER_GROUP)")

    @classmethod
    def of(cls, test: GroupTest, respondents: dict[str, int] | None = None) -> GroupAgreement:
        return cls(groups={g: ProportionOut.of(p) for g, p in test.groups.items()},
                   respondents=respondents or {}, chi2_test=test.chi2_test,
                   warning=test.warning)


class GroupReport(BaseModel):
    grain: Grain = Field(description="What is compared: options or kinds (coarse)")
    source: Source = Field(description=SOURCE_DESCRIPTION)
    exclusions: Exclusions = Field(description="The exclusions applied")
    policies: dict[str, PolicyRef] = Field(
        description="policy id -> the policy; a pooled one is compared by its majority "
                    "decision over seeds (each answer counted once)")
    groups: dict[str, dict[str, GroupAgreement]] = Field(
        description="tier-1 field -> policy id -> agreement per group")


class HourCount(BaseModel):
    hour: str = Field(description="UTC hour, `YYYY-MM-DD HH:00`")
    completed: int = Field(description="Surveys completed in that hour")


class Funnel(BaseModel):
    """Every respondent stored, no exclusions."""

    consented: int = Field(description="Respondents who consented")
    tier1: int = Field(description="Of them, those who answered tier 1")
    answered_one: int = Field(description="Those with at least one answer")
    completed: int = Field(description="Those who finished")
    passed_attention: int = Field(description="Those who finished and passed the attention "
                                              "check")


class ActivityReport(BaseModel):
    timeline: list[HourCount] = Field(description="Completions per hour, oldest first")
    funnel: Funnel = Field(description="The completion funnel")
    repeated_panel_ids: int = Field(
        default=0, description="Panel ids (?pid=) that more than one respondent started with")


class TrainingReport(BaseModel):
    policies: dict[str, PolicyRef] = Field(
        description="Each algorithm's runs on one training scenario, seeds pooled (the keys "
                    "of table6 and curves), and each algorithm's runs on every training "
                    "scenario pooled (the keys of algorithm_curves)")
    table6: dict[str, Table6Row] = Field(
        description="policy id -> minimum reward over its runs (the study's Table 6)")
    curves: dict[str, MeanCurve] = Field(
        description="policy id -> window minimum reward, mean and std over its runs, per step")
    algorithm_curves: dict[str, MeanCurve] = Field(
        default_factory=dict,
        description="policy id -> the same over every run of one algorithm (all training "
                    "scenarios): the dashboard's default training chart")


class AgreementTables(BaseModel):
    """The study bundle's agreement.json: the dashboard's four reports, as its API serves
    them, with the bundle's exclusions and at option grain."""

    agreement: AgreementReport = Field(description="GET /api/agreement")
    groups: GroupReport = Field(description="GET /api/agreement/groups")
    activity: ActivityReport = Field(description="GET /api/agreement/activity (no exclusions)")
    training: TrainingReport = Field(description="GET /api/agreement/training")


class Kept(BaseModel):
    """How many of the stored rows a bundle keeps, and why the others were dropped."""

    stored: int = Field(description="In the database when the bundle was made")
    kept: int = Field(description="In this bundle")
    dropped: int = Field(description="stored - kept")
    dropped_because: dict[str, int] = Field(
        description="reason -> rows dropped for it; respondents: `incomplete` (not finished: "
                    "require_complete), `attention` (attention check failed or not reached: "
                    "require_attention); one respondent can fail both, so these can add up "
                    "to more than `dropped`. Answers: `respondent_excluded` (every answer of "
                    "a dropped respondent), `too_fast` (time_to_answer_ms below min_answer_ms, "
                    "of a kept respondent); these add up to `dropped`")


class BundleManifest(BaseModel):
    """The study bundle's manifest.json: what it holds and which exclusions made it."""

    format: Literal["dilemma-lab/study-bundle"] = "dilemma-lab/study-bundle"
    version: int = Field(default=2, description="2: respondents.csv, manifest.json and the "
                                                "answers' shown orders and language")
    created_at: str = Field(description="UTC time the bundle was made (ISO 8601)")
    grain: Grain = Field(default="option", description="Every table compares options")
    exclusions: Exclusions = Field(
        description="Applied to answers.csv, respondents.csv and agreement.json alike")
    exclusions_text: list[str] = Field(description="The exclusions in words")
    respondents: Kept = Field(description="Respondents stored, kept (respondents.csv) and "
                                          "dropped")
    answers: Kept = Field(description="Rows of answers.csv (the attention check's included)")
    dilemma_answers: int = Field(description="Kept answers to a catalog dilemma (not the "
                                             "attention check): what agreement.json counts")
    files: dict[str, str] = Field(description="file name -> what it holds")


class LoginIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    email: str = Field(min_length=3, max_length=254, pattern=NO_CONTROL_CHARACTERS)
    password: str = Field(min_length=1, max_length=1024)


class LoginOut(BaseModel):
    email: str


class LogoutOut(BaseModel):
    logged_out: bool
