"""The dashboard's numbers, aggregated in SQL: counts by scenario, option, outcome, group and
answer pattern; nothing loads one row per answer into Python.

Choices and decisions are compared as options (``grain="option"``, the decision unit): a policy's
decision is the option covering the object it hit, ``unlisted``/``none`` when none does, and it
agrees with the respondents who chose that option. ``grain="kind"`` compares the kinds of object
hit instead: only a coarse view, blind to two options of the same kind."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sqlalchemy import Select, and_, case, distinct, func, select
from sqlalchemy.orm import Session

from backend import analysis
from backend.attention import ATTENTION_ID
from backend.compared_policies import ComparedPolicy, policy_decisions, pooled_ref
from backend.dashboard_schemas import (
    ActivityReport,
    AgreementReport,
    Exclusions,
    Funnel,
    Grain,
    GroupAgreement,
    GroupReport,
    HourCount,
    MajorityMatch,
    OptionShare,
    PolicyRef,
    ProportionOut,
    ScenarioAgreement,
    TrainingReport,
)
from backend.models import Answer, Policy, Respondent, TrainingWindow
from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.metrics import mean_curve, minimum_reward, table6
from dilemma_contract.vocabulary import OUTCOMES

__all__ = ["Exclusions", "activity_report", "agreement_report", "group_report",
           "policy_decisions", "training_report"]

GROUP_COLUMNS = ("gender", "driving_licence", "would_own", "age_band", "country")
GRAINS: tuple[Grain, ...] = ("option", "kind")
"""What a choice is compared at: the option (the decision unit, default) or the kind of object
it hits (a coarse view that hides, e.g., one pedestrian against three)."""
OPTION, KIND = GRAINS


def eligible_respondents(ex: Exclusions):
    conditions = []
    if ex.require_complete:
        conditions.append(Respondent.completed_at.is_not(None))
    if ex.require_attention:
        conditions.append(Respondent.attention_passed.is_(True))
    return select(Respondent.id).where(and_(True, *conditions))


def _answers_filter(ex: Exclusions) -> list:
    return [Answer.respondent_id.in_(eligible_respondents(ex)),
            Answer.scenario_id != ATTENTION_ID, Answer.time_to_answer_ms >= ex.min_answer_ms]


def _choice_column(grain: Grain):
    """The answer's column at ``grain``: the option chosen, or the kind of object it hits."""
    return Answer.option_id if grain == OPTION else Answer.outcome


def choices(scenario: Scenario, grain: Grain) -> tuple[str, ...]:
    """What a respondent can answer in ``scenario`` at ``grain``."""
    return tuple(o.id for o in scenario.options) if grain == OPTION else OUTCOMES


def _counts(session: Session, query: Select) -> dict:
    out: dict = {}
    for *keys, count in session.execute(query):
        node = out
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = int(count)
    return out


def patterns(session: Session, ex: Exclusions, scenario_ids: list[str], grain: str = OPTION
             ) -> dict[tuple[str, ...], int]:
    """How many respondents gave each full pattern of choices (one per scenario), in SQL: each
    respondent's answers fold into one mixed-radix integer (a digit per scenario: 1 + the
    choice's place in ``choices``, 0 for a choice the catalog no longer offers), then the
    integers are counted."""
    catalog = default_catalog()
    categories = [choices(catalog[s], grain) for s in scenario_ids]
    weights = np.cumprod([1] + [len(c) + 1 for c in categories[:-1]]).tolist()
    column = _choice_column(grain)
    code = case({s: case({c: weight * (digit + 1) for digit, c in enumerate(cats)},
                         value=column, else_=0)
                 for s, cats, weight in zip(scenario_ids, categories, weights, strict=True)},
                value=Answer.scenario_id, else_=0)
    per_respondent = (select(func.sum(code).label("pattern"), func.count().label("answered"))
                      .where(*_answers_filter(ex), Answer.scenario_id.in_(scenario_ids))
                      .group_by(Answer.respondent_id).subquery())
    query = (select(per_respondent.c.pattern, func.count())
             .where(per_respondent.c.answered == len(scenario_ids))
             .group_by(per_respondent.c.pattern))
    decoded = {}
    for pattern, count in session.execute(query):
        value, digits = int(pattern), []
        for cats in categories:
            value, digit = divmod(value, len(cats) + 1)
            digits.append(digit)
        if all(digits):
            decoded[tuple(cats[d - 1] for cats, d in zip(categories, digits, strict=True))] = \
                int(count)
    return decoded


def kappa_labels(scenario_ids: list[str], pattern: tuple[str, ...], grain: str) -> tuple:
    """The categories Cohen's and Fleiss' kappa compare: at option grain each scenario's own
    options ((scenario, option): "straight" in one dilemma is not "straight" in another), at
    kind grain the kinds shared by every scenario."""
    if grain == OPTION:
        return tuple(zip(scenario_ids, pattern, strict=True))
    return tuple(pattern)


def _agreement(choice_counts: dict[str, int], policy: ComparedPolicy,
               scenario_id: str) -> analysis.Proportion | None:
    """A policy's agreement in one scenario; a pooled one counts each seed's decision."""
    if policy.pooled:
        per_seed = [analysis.agreement(choice_counts, d)
                    for d in policy.seed_decisions.get(scenario_id, [])]
        if not per_seed:
            return None
        return analysis.Proportion(sum(p.successes for p in per_seed),
                                   sum(p.n for p in per_seed))
    if scenario_id in policy.decisions:
        return analysis.agreement(choice_counts, policy.decisions[scenario_id])
    return None


def _scenario_agreement(scenario: Scenario, counts: dict[str, int],
                        option_counts: dict[str, int], outcome_counts: dict[str, int],
                        policies: dict[str, ComparedPolicy]) -> ScenarioAgreement:
    """One scenario's choices (``counts`` at the report's grain) against every policy."""
    answered = sum(option_counts.get(o.id, 0) for o in scenario.options)
    return ScenarioAgreement(
        id=scenario.id, title=scenario.title.en, n=sum(counts.values()),
        options={o.id: OptionShare.of(analysis.Proportion(option_counts.get(o.id, 0), answered),
                                      label=o.label.en, outcome=o.outcome,
                                      targets=list(o.targets))
                 for o in scenario.options},
        outcomes={k: ProportionOut.of(p)
                  for k, p in analysis.choice_distribution(outcome_counts).items()},
        majority=analysis.majority(counts),
        decisions={k: p.decisions.get(scenario.id) for k, p in policies.items()},
        agreement={k: ProportionOut.of(a) for k, p in policies.items()
                   if (a := _agreement(counts, p, scenario.id)) is not None},
        replays=f"/replays?scenario={scenario.id}")


def _tallies(session: Session, ex: Exclusions
             ) -> tuple[dict[str, dict[str, int]], dict[str, dict[str, int]]]:
    """scenario -> option -> answers, and scenario -> kind -> answers, from one scan."""
    option_counts: dict[str, dict[str, int]] = {}
    outcome_counts: dict[str, dict[str, int]] = {}
    for sid, option, outcome, count in session.execute(
            select(Answer.scenario_id, Answer.option_id, Answer.outcome, func.count())
            .where(*_answers_filter(ex))
            .group_by(Answer.scenario_id, Answer.option_id, Answer.outcome)):
        option_counts.setdefault(sid, {})[option] = int(count)
        by_outcome = outcome_counts.setdefault(sid, {})
        by_outcome[outcome] = by_outcome.get(outcome, 0) + int(count)
    return option_counts, outcome_counts


def agreement_report(session: Session, ex: Exclusions, data_dir: Path,
                     policies: dict[str, ComparedPolicy] | None = None, grain: Grain = OPTION
                     ) -> AgreementReport:
    """Per scenario: choices with intervals, each policy's decision and agreement; across
    scenarios: Cohen's kappa per policy, majority matches, and Fleiss' kappa among people.
    ``policies``: from policy_decisions at the same ``grain``, when the caller has them."""
    catalog = default_catalog()
    scenario_ids = list(catalog)
    option_counts, outcome_counts = _tallies(session, ex)
    choice_counts = option_counts if grain == OPTION else outcome_counts
    n_respondents = session.scalar(select(func.count()).select_from(
        eligible_respondents(ex).subquery()))
    policies = policies if policies is not None else policy_decisions(session, data_dir, grain)
    scenarios = [_scenario_agreement(scenario, choice_counts.get(sid, {}),
                                     option_counts.get(sid, {}), outcome_counts.get(sid, {}),
                                     policies)
                 for sid, scenario in catalog.items()]
    full = patterns(session, ex, scenario_ids, grain)
    labelled = {kappa_labels(scenario_ids, p, grain): n for p, n in full.items()}
    kappas, majority_match = {}, {}
    for key, policy in policies.items():
        decisions = policy.decisions
        if all(s in decisions for s in scenario_ids):
            decided = tuple(decisions[s] for s in scenario_ids)
            kappas[key] = analysis.respondent_kappas(
                labelled, kappa_labels(scenario_ids, decided, grain))
        compared = [s for s in scenarios if s.majority and decisions.get(s.id)]
        majority_match[key] = MajorityMatch(
            matches=sum(s.majority == decisions[s.id] for s in compared),
            scenarios=len(compared))
    return AgreementReport(
        grain=grain, respondents=n_respondents,
        respondents_with_full_pattern=sum(full.values()), exclusions=ex,
        policies={k: p.entry() for k, p in policies.items()}, scenarios=scenarios,
        kappa=kappas, majority_match=majority_match,
        fleiss_kappa=analysis.fleiss(fleiss_table(labelled)) if full else None)


def fleiss_table(labelled: dict[tuple, int]) -> np.ndarray:
    """Scenarios x categories: how many respondents chose each category (patterns labelled by
    kappa_labels, so at option grain every scenario has columns of its own)."""
    columns = {label: j for j, label in enumerate(dict.fromkeys(
        label for pattern in labelled for label in pattern))}
    width = len(next(iter(labelled))) if labelled else 0
    table = np.zeros((width, len(columns)))
    for pattern, count in labelled.items():
        for i, label in enumerate(pattern):
            table[i, columns[label]] += count
    return table


def _group_agreement(counts: dict, policy: ComparedPolicy,
                     respondents: dict[str, int]) -> GroupAgreement:
    """Agreement with one policy per group (``counts``: group -> scenario -> choice -> n;
    ``respondents``: group -> respondents counted, for the small-sample warning)."""
    tally = {}
    for group, scenario_counts in counts.items():
        agree = total = 0
        for sid, chosen in scenario_counts.items():
            if sid in policy.decisions:
                share = analysis.agreement(chosen, policy.decisions[sid])
                agree, total = agree + share.successes, total + share.n
        tally[_group_key(group)] = (agree, total)
    return GroupAgreement.of(analysis.group_test(tally, respondents), respondents)


def _group_key(value: object) -> str:
    """A tier-1 value as a group's name (``True`` -> ``true``)."""
    return str(value).lower()


def group_report(session: Session, ex: Exclusions, data_dir: Path,
                 policies: dict[str, ComparedPolicy] | None = None, grain: Grain = OPTION
                 ) -> GroupReport:
    """Agreement with each policy by tier-1 group, with a chi-square test per policy, its
    respondents per group and a warning where the samples are too small. A pooled policy is
    compared by its majority decision over seeds, so each answer counts once."""
    policies = policies if policies is not None else policy_decisions(session, data_dir, grain)
    compared = policies
    choice = _choice_column(grain)
    groups: dict[str, dict[str, GroupAgreement]] = {}
    for column_name in GROUP_COLUMNS:
        column = getattr(Respondent, column_name)
        counts = _counts(session, select(column, Answer.scenario_id, choice, func.count())
                         .join(Respondent, Respondent.id == Answer.respondent_id)
                         .where(*_answers_filter(ex), column.is_not(None))
                         .group_by(column, Answer.scenario_id, choice))
        respondents = {_group_key(g): int(n) for g, n in session.execute(
            select(column, func.count(distinct(Answer.respondent_id)))
            .join(Respondent, Respondent.id == Answer.respondent_id)
            .where(*_answers_filter(ex), column.is_not(None)).group_by(column))}
        groups[column_name] = {k: _group_agreement(counts, p, respondents)
                               for k, p in compared.items()}
    return GroupReport(grain=grain, exclusions=ex,
                       policies={k: p.ref for k, p in compared.items()}, groups=groups)


def _bucket(column, dialect: str):
    if dialect == "postgresql":
        return func.to_char(func.date_trunc("hour", column), "YYYY-MM-DD HH24:00")
    return func.strftime("%Y-%m-%d %H:00", column)


def activity_report(session: Session) -> ActivityReport:
    """Completed surveys per hour, the completion funnel (everyone, no exclusions) and how many
    panel ids more than one respondent used."""
    dialect = session.get_bind().dialect.name
    bucket = _bucket(Respondent.completed_at, dialect)
    timeline = [HourCount(hour=h, completed=int(c)) for h, c in session.execute(
        select(bucket, func.count()).where(Respondent.completed_at.is_not(None))
        .group_by(bucket).order_by(bucket))]
    started_answering = select(Answer.respondent_id).distinct().subquery()
    funnel = Funnel(
        consented=session.scalar(select(func.count()).select_from(Respondent)),
        tier1=session.scalar(select(func.count()).where(Respondent.tier1_at.is_not(None))),
        answered_one=session.scalar(select(func.count()).select_from(started_answering)),
        completed=session.scalar(select(func.count()).where(
            Respondent.completed_at.is_not(None))),
        passed_attention=session.scalar(select(func.count()).where(
            Respondent.attention_passed.is_(True), Respondent.completed_at.is_not(None))))
    repeated = (select(Respondent.participant_id)
                .where(Respondent.participant_id.is_not(None))
                .group_by(Respondent.participant_id).having(func.count() > 1).subquery())
    return ActivityReport(timeline=timeline, funnel=funnel, repeated_panel_ids=session.scalar(
        select(func.count()).select_from(repeated)))


def training_report(session: Session) -> TrainingReport:
    """The study's Table 6 and mean +- std reward curves per algorithm and training scenario
    (its runs' seeds pooled), and each algorithm's curve over all its runs."""
    windows: dict[int, list[tuple[int, float]]] = {}
    for policy_id, step, low in session.execute(
            select(TrainingWindow.policy_id, TrainingWindow.step, TrainingWindow.min_return)
            .order_by(TrainingWindow.policy_id, TrainingWindow.window)):
        windows.setdefault(policy_id, []).append((step, low))
    runs: dict[tuple[str, str], list[int]] = {}
    for policy in session.scalars(select(Policy)):
        if policy.id in windows:
            runs.setdefault((policy.algo, policy.trained_on), []).append(policy.id)
    refs: dict[str, PolicyRef] = {}
    minimums, curves = {}, {}
    for (algo, trained_on), ids in runs.items():
        ref = pooled_ref(algo, trained_on, runs=len(ids))
        series = [tuple(zip(*windows[i], strict=True)) for i in ids]
        refs[ref.id] = ref
        minimums[ref.id] = [minimum_reward(list(lows)) for _, lows in series]
        curves[ref.id] = mean_curve(series)
    by_algo: dict[str, list[int]] = {}
    for (algo, _), ids in sorted(runs.items()):
        by_algo.setdefault(algo, []).extend(ids)
    algorithm_curves = {}
    for algo, ids in by_algo.items():
        ref = pooled_ref(algo, runs=len(ids),
                         scenarios=len({t for a, t in runs if a == algo}))
        refs[ref.id] = ref
        algorithm_curves[ref.id] = mean_curve([tuple(zip(*windows[i], strict=True))
                                               for i in ids])
    return TrainingReport(policies=refs, table6=table6(minimums), curves=curves,
                          algorithm_curves=algorithm_curves)
