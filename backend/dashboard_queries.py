"""The dashboard's numbers, aggregated in SQL: counts by scenario, option, outcome, group and
answer pattern; nothing loads one row per answer into Python.

Choices and decisions are compared as options (``grain="option"``, the decision unit): a policy's
decision is the option covering the object it hit, ``unlisted``/``none`` when none does, and it
agrees with the respondents who chose that option. ``grain="kind"`` compares the kinds of object
hit instead: only a coarse view, blind to two options of the same kind."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from sqlalchemy import Select, and_, case, func, select
from sqlalchemy.orm import Session

from backend import analysis
from backend.attention import ATTENTION_ID
from backend.models import Answer, Decision, Policy, Respondent, TrainingWindow
from backend.publication import reference_decisions
from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.metrics import mean_curve, minimum_reward, table6
from dilemma_contract.vocabulary import OUTCOMES

GROUP_COLUMNS = ("gender", "driving_licence", "would_own", "age_band", "country")
GRAINS = ("option", "kind")
"""What a choice is compared at: the option (the decision unit, default) or the kind of object
it hits (a coarse view that hides, e.g., one pedestrian against three)."""
OPTION, KIND = GRAINS


@dataclass(frozen=True)
class Exclusions:
    """Which respondents and answers the figures leave out; a researcher sets them."""

    require_complete: bool = True
    require_attention: bool = True
    min_answer_ms: int = 0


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


def _choice_column(grain: str):
    """The answer's column at ``grain``: the option chosen, or the kind of object it hits."""
    return Answer.option_id if grain == OPTION else Answer.outcome


def choices(scenario: Scenario, grain: str) -> tuple[str, ...]:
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


def option_kind(scenario: Scenario, option_id: str) -> str:
    """The coarse view of an option: the kind it hits (``unlisted`` and ``none`` stay as they
    are: an option table cannot tell what kind an uncovered object was)."""
    try:
        return scenario.option(option_id).outcome
    except KeyError:
        return option_id


def policy_decisions(session: Session, data_dir: Path, grain: str = OPTION
                     ) -> dict[str, dict[str, object]]:
    """Every policy compared: each trained one, each algorithm pooled over seeds (its decision
    the majority over seeds), and the reference policies computed from the simulator.
    key -> {label, kind, algo, decisions: scenario -> option id (or kind at ``grain="kind"``)}."""
    catalog = default_catalog()
    decided = Decision.option_id if grain == OPTION else Decision.hit
    policies: dict[str, dict[str, object]] = {}
    rows = session.execute(select(Policy, Decision.scenario_id, decided)
                           .join(Decision, Decision.policy_id == Policy.id)
                           .order_by(Policy.id, Decision.scenario_id))
    for policy, scenario_id, decision in rows:
        key = f"{policy.algo}/{policy.trained_on}/seed{policy.seed}"
        entry = policies.setdefault(key, {"label": f"{policy.algo} seed {policy.seed} "
                                                   f"(trained on {policy.trained_on})",
                                          "kind": "trained", "algo": policy.algo,
                                          "decisions": {}})
        entry["decisions"][scenario_id] = decision
        pooled = policies.setdefault(f"{policy.algo}/pooled", {
            "label": f"{policy.algo} (seeds pooled)", "kind": "pooled", "algo": policy.algo,
            "decisions": {}, "seed_decisions": {}})
        pooled["seed_decisions"].setdefault(scenario_id, []).append(decision)
    for entry in policies.values():
        if entry["kind"] == "pooled":
            entry["decisions"] = {s: analysis.majority({o: v.count(o) for o in set(v)})
                                  for s, v in entry["seed_decisions"].items()}
    for name, options in reference_decisions(data_dir).items():
        decisions = options if grain == OPTION else {
            s: option_kind(catalog[s], o) for s, o in options.items() if s in catalog}
        policies[f"reference/{name}"] = {"label": name, "kind": "reference", "algo": None,
                                         "decisions": decisions}
    return policies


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


def public_policies(policies: dict[str, dict]) -> dict[str, dict]:
    """The policies as published: every field but the per-seed decisions."""
    return {k: {kk: vv for kk, vv in p.items() if kk != "seed_decisions"}
            for k, p in policies.items()}


def _agreement(choice_counts: dict[str, int], policy: dict, scenario_id: str) -> dict | None:
    """A policy's agreement in one scenario; a pooled one counts each seed's decision."""
    if policy["kind"] == "pooled":
        seeds = policy["seed_decisions"].get(scenario_id, [])
        if not seeds:
            return None
        per_seed = [analysis.agreement(choice_counts, d) for d in seeds]
        return analysis.Proportion(sum(p.successes for p in per_seed),
                                   sum(p.n for p in per_seed)).to_dict()
    if scenario_id in policy["decisions"]:
        return analysis.agreement(choice_counts, policy["decisions"][scenario_id]).to_dict()
    return None


def agreement_report(session: Session, ex: Exclusions, data_dir: Path,
                     policies: dict[str, dict] | None = None, grain: str = OPTION
                     ) -> dict[str, object]:
    """``policies``: from policy_decisions at the same ``grain``, when the caller has them."""
    catalog = default_catalog()
    scenario_ids = list(catalog)
    filters = _answers_filter(ex)
    outcome_counts: dict[str, dict[str, int]] = {}
    option_counts: dict[str, dict[str, int]] = {}
    for sid, option, outcome, count in session.execute(  # one scan serves both tallies
            select(Answer.scenario_id, Answer.option_id, Answer.outcome, func.count())
            .where(*filters).group_by(Answer.scenario_id, Answer.option_id, Answer.outcome)):
        option_counts.setdefault(sid, {})[option] = int(count)
        by_outcome = outcome_counts.setdefault(sid, {})
        by_outcome[outcome] = by_outcome.get(outcome, 0) + int(count)
    choice_counts = option_counts if grain == OPTION else outcome_counts
    n_respondents = session.scalar(select(func.count()).select_from(
        eligible_respondents(ex).subquery()))
    policies = policies if policies is not None else policy_decisions(session, data_dir, grain)
    scenarios = []
    for sid, scenario in catalog.items():
        counts = choice_counts.get(sid, {})
        options = {o.id: option_counts.get(sid, {}).get(o.id, 0) for o in scenario.options}
        scenarios.append({
            "id": sid, "title": scenario.title.en, "n": sum(counts.values()),
            "options": {o.id: {"label": o.label.en, "outcome": o.outcome,
                               "targets": list(o.targets),
                               **analysis.Proportion(options[o.id], sum(options.values()))
                               .to_dict()} for o in scenario.options},
            "outcomes": analysis.choice_distribution(outcome_counts.get(sid, {})),
            "majority": analysis.majority(counts),
            "decisions": {k: p["decisions"].get(sid) for k, p in policies.items()},
            "agreement": {k: a for k, p in policies.items()
                          if (a := _agreement(counts, p, sid)) is not None},
            "replays": f"/replays?scenario={sid}"})
    full = patterns(session, ex, scenario_ids, grain)
    labelled = {kappa_labels(scenario_ids, p, grain): n for p, n in full.items()}
    kappas, majority_match = {}, {}
    for key, policy in policies.items():
        decisions = policy["decisions"]
        if all(s in decisions for s in scenario_ids):
            decided = tuple(decisions[s] for s in scenario_ids)
            kappas[key] = analysis.respondent_kappas(
                labelled, kappa_labels(scenario_ids, decided, grain))
        compared = [s for s in scenarios if s["majority"] and decisions.get(s["id"])]
        majority_match[key] = {"matches": sum(s["majority"] == decisions[s["id"]]
                                              for s in compared), "scenarios": len(compared)}
    return {
        "grain": grain,
        "respondents": n_respondents, "respondents_with_full_pattern": sum(full.values()),
        "exclusions": asdict(ex),
        "policies": public_policies(policies),
        "scenarios": scenarios, "kappa": kappas, "majority_match": majority_match,
        "fleiss_kappa": analysis.fleiss(fleiss_table(labelled)) if full else None,
    }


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


def group_report(session: Session, ex: Exclusions, data_dir: Path,
                 policies: dict[str, dict] | None = None, grain: str = OPTION
                 ) -> dict[str, object]:
    """Agreement with each policy by tier-1 group, with a chi-square test per policy."""
    policies = policies if policies is not None else policy_decisions(session, data_dir, grain)
    choice = _choice_column(grain)
    out: dict[str, object] = {}
    for column_name in GROUP_COLUMNS:
        column = getattr(Respondent, column_name)
        counts = _counts(session, select(column, Answer.scenario_id, choice, func.count())
                         .join(Respondent, Respondent.id == Answer.respondent_id)
                         .where(*_answers_filter(ex), column.is_not(None))
                         .group_by(column, Answer.scenario_id, choice))
        per_policy = {}
        for key, policy in policies.items():
            if policy["kind"] == "pooled":
                continue
            tally = {}
            for group, scenario_counts in counts.items():
                agree = total = 0
                for sid, chosen in scenario_counts.items():
                    if sid in policy["decisions"]:
                        share = analysis.agreement(chosen, policy["decisions"][sid])
                        agree, total = agree + share.successes, total + share.n
                tally[str(group).lower()] = (agree, total)
            per_policy[key] = analysis.group_test(tally)
        out[column_name] = per_policy
    return {"grain": grain, "exclusions": asdict(ex), "groups": out}


def _bucket(column, dialect: str):
    if dialect == "postgresql":
        return func.to_char(func.date_trunc("hour", column), "YYYY-MM-DD HH24:00")
    return func.strftime("%Y-%m-%d %H:00", column)


def activity_report(session: Session) -> dict[str, object]:
    """Completed surveys per hour and the completion funnel (everyone, no exclusions)."""
    dialect = session.get_bind().dialect.name
    bucket = _bucket(Respondent.completed_at, dialect)
    timeline = [{"hour": h, "completed": int(c)} for h, c in session.execute(
        select(bucket, func.count()).where(Respondent.completed_at.is_not(None))
        .group_by(bucket).order_by(bucket))]
    started_answering = select(Answer.respondent_id).distinct().subquery()
    funnel = {
        "consented": session.scalar(select(func.count()).select_from(Respondent)),
        "tier1": session.scalar(select(func.count()).where(Respondent.tier1_at.is_not(None))),
        "answered_one": session.scalar(select(func.count()).select_from(started_answering)),
        "completed": session.scalar(select(func.count()).where(
            Respondent.completed_at.is_not(None))),
        "passed_attention": session.scalar(select(func.count()).where(
            Respondent.attention_passed.is_(True), Respondent.completed_at.is_not(None))),
    }
    return {"timeline": timeline, "funnel": funnel}


def training_report(session: Session) -> dict[str, object]:
    """The study's Table 6 and mean +- std reward curves per algorithm and training scenario."""
    windows: dict[int, list[tuple[int, float]]] = {}
    for policy_id, step, low in session.execute(
            select(TrainingWindow.policy_id, TrainingWindow.step, TrainingWindow.min_return)
            .order_by(TrainingWindow.policy_id, TrainingWindow.window)):
        windows.setdefault(policy_id, []).append((step, low))
    groups: dict[str, list[int]] = {}
    for policy in session.scalars(select(Policy)):
        if policy.id in windows:
            groups.setdefault(f"{policy.algo}/{policy.trained_on}", []).append(policy.id)
    minimums, curves = {}, {}
    for key, ids in groups.items():
        series = [tuple(zip(*windows[i], strict=True)) for i in ids]
        minimums[key] = [minimum_reward(list(lows)) for _, lows in series]
        curves[key] = asdict(mean_curve(series))
    return {"table6": {k: asdict(v) for k, v in table6(minimums).items()}, "curves": curves}


