"""The dashboard's numbers from counts by scenario, option, outcome, group and answer pattern
(``backend.dashboard_tallies``: the running totals, or a scan in SQL); nothing loads one row
per answer into Python.

Choices and decisions are compared as options (``grain="option"``, the decision unit): a policy's
decision is the option covering the object it hit, ``unlisted``/``none`` when none does, and it
agrees with the respondents who chose that option. ``grain="kind"`` compares the kinds of object
hit instead: only a coarse view, blind to two options of the same kind."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import exists, func, select
from sqlalchemy.orm import Session

from backend import analysis, rollups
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
    StudyItems,
    TrainingReport,
)
from backend.dashboard_tallies import tallies_for
from backend.models import Answer, Policy, Respondent, TrainingWindow
from backend.pattern_matrix import PatternMatrix
from backend.rollups import GROUP_COLUMNS
from backend.study_catalog import Study, describe, hand_built_study
from dilemma_contract.catalog import Scenario
from dilemma_contract.metrics import mean_curve, minimum_reward, table6

__all__ = ["Exclusions", "activity_report", "agreement_report", "group_report",
           "policy_decisions", "training_report"]

GRAINS: tuple[Grain, ...] = ("option", "kind")
"""What a choice is compared at: the option (the decision unit, default) or the kind of object
it hits (a coarse view that hides, e.g., one pedestrian against three)."""
OPTION, KIND = GRAINS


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


def agreement_report(session: Session, ex: Exclusions, data_dir: Path,
                     policies: dict[str, ComparedPolicy] | None = None, grain: Grain = OPTION,
                     study: Study | None = None) -> AgreementReport:
    """Per scenario of the ``study`` (default: the hand-built catalog, every dilemma asked):
    choices with intervals, each policy's decision and agreement; across scenarios: Cohen's
    kappa per policy (each respondent over the scenarios they answered and it decided),
    majority matches, and the consensus among people: Fleiss' kappa over the respondents who
    answered every scenario, and Krippendorff's alpha over everyone's answers (the consensus
    the report shows when respondents answered different subsets). ``policies``: from
    policy_decisions at the same ``grain``, when the caller has them."""
    study = study or hand_built_study()
    catalog = study.scenarios
    scenario_ids = list(catalog)
    tallies = tallies_for(session, ex)
    option_counts, outcome_counts = tallies.choice_counts()
    choice_counts = option_counts if grain == OPTION else outcome_counts
    n_respondents = tallies.respondents()
    policies = policies if policies is not None else policy_decisions(session, data_dir, grain)
    scenarios = [_scenario_agreement(scenario, choice_counts.get(sid, {}),
                                     option_counts.get(sid, {}), outcome_counts.get(sid, {}),
                                     policies)
                 for sid, scenario in catalog.items()]
    answered = PatternMatrix.of(tallies.patterns(catalog, grain, complete=False),
                                len(scenario_ids), per_scenario=grain == OPTION)
    complete = answered.complete
    with_full_pattern = int(answered.counts[complete].sum())
    kappas, majority_match = {}, {}
    for key, policy in policies.items():
        decisions = policy.decisions
        if any(s in decisions for s in scenario_ids):
            kappas[key] = answered.kappas([decisions.get(s) for s in scenario_ids])
        compared = [s for s in scenarios if s.majority and decisions.get(s.id)]
        majority_match[key] = MajorityMatch(
            matches=sum(s.majority == decisions[s.id] for s in compared),
            scenarios=len(compared))
    # Fleiss' kappa needs the same raters on every scenario; with subsets, alpha applies.
    everyone_answered_all = not len(answered.counts) or with_full_pattern == n_respondents
    return AgreementReport(
        grain=grain, source=tallies.source, respondents=n_respondents,
        respondents_with_full_pattern=with_full_pattern, exclusions=ex,
        policies={k: p.entry() for k, p in policies.items()}, scenarios=scenarios,
        kappa=kappas, majority_match=majority_match,
        fleiss_kappa=(analysis.fleiss(answered.category_table(complete))
                      if complete.any() else None),
        krippendorff_alpha=analysis.krippendorff_alpha(answered.category_table()),
        consensus="fleiss_kappa" if everyone_answered_all else "krippendorff_alpha",
        study=study_items(study))


def study_items(study: Study) -> StudyItems:
    """What the study asks, for the researcher reading the report."""
    return StudyItems(item_set=study.item_set, dilemmas=len(study.scenarios),
                      dilemmas_per_respondent=study.dilemmas_per_respondent,
                      description=describe(study))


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
        tally[group] = (agree, total)
    return GroupAgreement.of(analysis.group_test(tally, respondents), respondents)


def group_report(session: Session, ex: Exclusions, data_dir: Path,
                 policies: dict[str, ComparedPolicy] | None = None, grain: Grain = OPTION
                 ) -> GroupReport:
    """Agreement with each policy by tier-1 group, with a chi-square test per policy, its
    respondents per group and a warning where the samples are too small. A pooled policy is
    compared by its majority decision over seeds, so each answer counts once."""
    policies = policies if policies is not None else policy_decisions(session, data_dir, grain)
    compared = policies
    tallies = tallies_for(session, ex)
    groups: dict[str, dict[str, GroupAgreement]] = {}
    for column_name in GROUP_COLUMNS:
        counts = tallies.group_counts(column_name, grain)
        respondents = tallies.group_respondents(column_name)
        groups[column_name] = {k: _group_agreement(counts, p, respondents)
                               for k, p in compared.items()}
    return GroupReport(grain=grain, source=tallies.source, exclusions=ex,
                       policies={k: p.ref for k, p in compared.items()}, groups=groups)


def activity_report(session: Session) -> ActivityReport:
    """Completed surveys per hour, the completion funnel (everyone, no exclusions) and how many
    panel ids more than one respondent used. What finished comes from the running totals, and
    every finished survey has consented, given tier 1 and answered; so only the unfinished
    surveys are counted here, through the index on ``completed_at`` (their answers probed
    through theirs): the cost follows the surveys left unfinished, not the respondents or the
    answers (counting every respondent was the dashboard poll's one scan: 53 ms at 111,112
    respondents, and it held up the survey's answers meanwhile)."""
    hours = rollups.completions_per_hour(session)
    timeline = [HourCount(hour=h, completed=n) for h, n in sorted(hours.items())]
    unfinished, unfinished_tier1, unfinished_answering = session.execute(
        select(func.count(), func.count(Respondent.tier1_at),
               func.count().filter(exists().where(Answer.respondent_id == Respondent.id)))
        .where(Respondent.completed_at.is_(None))).one()
    completed = rollups.people(session, require_attention=False).get("", 0)
    funnel = Funnel(consented=completed + unfinished, tier1=completed + unfinished_tier1,
                    answered_one=completed + unfinished_answering, completed=completed,
                    passed_attention=rollups.people(session, require_attention=True).get("", 0))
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
