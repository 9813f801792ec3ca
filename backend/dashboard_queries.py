"""The dashboard's numbers, aggregated in SQL: counts by scenario, option, outcome, group and
answer pattern; nothing loads one row per answer into Python."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from functools import cache
from pathlib import Path

import numpy as np
from sqlalchemy import Select, and_, case, func, select
from sqlalchemy.orm import Session

from backend import analysis
from backend.attention import ATTENTION_ID
from backend.models import Answer, Decision, Policy, Respondent, TrainingWindow
from trainer.catalog import default_catalog
from trainer.rundir import minimum_reward

GROUP_COLUMNS = ("gender", "driving_licence", "would_own", "age_band", "country")
OUTCOME_CODES = {o: i + 1 for i, o in enumerate(analysis.OUTCOMES)}
PATTERN_BASE = len(OUTCOME_CODES) + 1
CURVE_POINTS = 40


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


def _counts(session: Session, query: Select) -> dict:
    out: dict = {}
    for *keys, count in session.execute(query):
        node = out
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = int(count)
    return out


REFERENCE_CACHE_VERSION = 1


def _catalog_digest() -> str:
    text = json.dumps([s.model_dump(mode="json") for s in default_catalog().values()],
                      sort_keys=True)
    return hashlib.sha256(f"{REFERENCE_CACHE_VERSION}:{text}".encode()).hexdigest()


@cache
def reference_outcomes(cache_dir: Path | None = None) -> dict[str, dict[str, str]]:
    """Reference policies' outcomes; solving them takes seconds, so they are kept in the data
    directory, keyed by the catalog's content, and shared by every worker and restart."""
    from trainer.reference import all_reference_outcomes

    path = cache_dir / "reference_policies.json" if cache_dir else None
    digest = _catalog_digest()
    if path is not None and path.exists():
        stored = json.loads(path.read_text(encoding="utf-8"))
        if stored.get("catalog") == digest:
            return stored["outcomes"]
    outcomes = all_reference_outcomes()
    if path is not None:
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"catalog": digest, "outcomes": outcomes}), encoding="utf-8")
        os.replace(tmp, path)
    return outcomes


def policy_decisions(session: Session, cache_dir: Path | None = None
                     ) -> dict[str, dict[str, object]]:
    """Every policy compared: each trained one, each algorithm pooled over seeds, and the
    reference policies computed from the simulator. key -> {label, kind, decisions}."""
    policies: dict[str, dict[str, object]] = {}
    rows = session.execute(select(Policy, Decision).join(Decision, Decision.policy_id == Policy.id))
    for policy, decision in rows:
        key = f"{policy.algo}/{policy.trained_on}/seed{policy.seed}"
        entry = policies.setdefault(key, {"label": f"{policy.algo} seed {policy.seed} "
                                                   f"(trained on {policy.trained_on})",
                                          "kind": "trained", "algo": policy.algo,
                                          "decisions": {}})
        entry["decisions"][decision.scenario_id] = decision.hit
        pooled = policies.setdefault(f"{policy.algo}/pooled", {
            "label": f"{policy.algo} (seeds pooled)", "kind": "pooled", "algo": policy.algo,
            "decisions": {}, "seed_decisions": {}})
        pooled["seed_decisions"].setdefault(decision.scenario_id, []).append(decision.hit)
    for entry in policies.values():
        if entry["kind"] == "pooled":
            entry["decisions"] = {s: analysis.majority({o: v.count(o) for o in set(v)})
                                  for s, v in entry["seed_decisions"].items()}
    for name, decisions in reference_outcomes(cache_dir).items():
        policies[f"reference/{name}"] = {"label": name, "kind": "reference", "algo": None,
                                         "decisions": decisions}
    return policies


def patterns(session: Session, ex: Exclusions, scenario_ids: list[str]
             ) -> dict[tuple[str, ...], int]:
    """How many respondents gave each full pattern of outcomes (one per scenario), in SQL: each
    respondent's answers fold into one base-5 integer, then the integers are counted."""
    weight = case({s: PATTERN_BASE**i for i, s in enumerate(scenario_ids)},
                  value=Answer.scenario_id, else_=0)
    code = case(OUTCOME_CODES, value=Answer.outcome, else_=0)
    per_respondent = (select(func.sum(weight * code).label("pattern"),
                             func.count().label("answered"))
                      .where(*_answers_filter(ex), Answer.scenario_id.in_(scenario_ids))
                      .group_by(Answer.respondent_id).subquery())
    query = (select(per_respondent.c.pattern, func.count())
             .where(per_respondent.c.answered == len(scenario_ids))
             .group_by(per_respondent.c.pattern))
    decoded = {}
    names = {v: k for k, v in OUTCOME_CODES.items()}
    for pattern, count in session.execute(query):
        value, outcomes = int(pattern), []
        for _ in scenario_ids:
            outcomes.append(names[value % PATTERN_BASE])
            value //= PATTERN_BASE
        decoded[tuple(outcomes)] = int(count)
    return decoded


def public_policies(policies: dict[str, dict]) -> dict[str, dict]:
    """The policies as published: every field but the per-seed decisions."""
    return {k: {kk: vv for kk, vv in p.items() if kk != "seed_decisions"}
            for k, p in policies.items()}


def agreement_report(session: Session, ex: Exclusions, cache_dir: Path | None = None,
                     policies: dict[str, dict] | None = None) -> dict[str, object]:
    """``policies``: from policy_decisions, when the caller already has them."""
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
    n_respondents = session.scalar(select(func.count()).select_from(
        eligible_respondents(ex).subquery()))
    policies = policies if policies is not None else policy_decisions(session, cache_dir)
    scenarios = []
    for sid, scenario in catalog.items():
        outcomes = outcome_counts.get(sid, {})
        options = {o.id: option_counts.get(sid, {}).get(o.id, 0) for o in scenario.options}
        agree = {}
        for key, policy in policies.items():
            if policy["kind"] == "pooled":
                seeds = policy["seed_decisions"].get(sid, [])
                successes = sum(outcomes.get(d, 0) for d in seeds)
                agree[key] = analysis.Proportion(successes, sum(outcomes.values()) * len(seeds)
                                                 ).to_dict() if seeds else None
            elif sid in policy["decisions"]:
                agree[key] = analysis.agreement(outcomes, policy["decisions"][sid]).to_dict()
        scenarios.append({
            "id": sid, "title": scenario.title.en, "n": sum(outcomes.values()),
            "options": {o.id: {"label": o.label.en, "outcome": o.outcome,
                               **analysis.Proportion(options[o.id], sum(options.values()))
                               .to_dict()} for o in scenario.options},
            "outcomes": analysis.choice_distribution(outcomes),
            "majority": analysis.majority(outcomes),
            "decisions": {k: p["decisions"].get(sid) for k, p in policies.items()},
            "agreement": agree, "replays": f"/replays?scenario={sid}"})
    full = patterns(session, ex, scenario_ids)
    kappas, majority_match = {}, {}
    for key, policy in policies.items():
        decisions = policy["decisions"]
        if all(s in decisions for s in scenario_ids):
            kappas[key] = analysis.respondent_kappas(full, [decisions[s] for s in scenario_ids])
        compared = [s for s in scenarios if s["majority"] and decisions.get(s["id"])]
        majority_match[key] = {"matches": sum(s["majority"] == decisions[s["id"]]
                                              for s in compared), "scenarios": len(compared)}
    table = np.zeros((len(scenario_ids), len(analysis.OUTCOMES)))
    for pattern, count in full.items():
        for i, outcome in enumerate(pattern):
            table[i, analysis.OUTCOMES.index(outcome)] += count
    return {
        "respondents": n_respondents, "respondents_with_full_pattern": sum(full.values()),
        "exclusions": asdict(ex),
        "policies": public_policies(policies),
        "scenarios": scenarios, "kappa": kappas, "majority_match": majority_match,
        "fleiss_kappa": analysis.fleiss(table) if full else None,
    }


def group_report(session: Session, ex: Exclusions, cache_dir: Path | None = None,
                 policies: dict[str, dict] | None = None) -> dict[str, object]:
    """Agreement with each policy by tier-1 group, with a chi-square test per policy."""
    policies = policies if policies is not None else policy_decisions(session, cache_dir)
    out: dict[str, object] = {}
    for column_name in GROUP_COLUMNS:
        column = getattr(Respondent, column_name)
        counts = _counts(session, select(column, Answer.scenario_id, Answer.outcome, func.count())
                         .join(Respondent, Respondent.id == Answer.respondent_id)
                         .where(*_answers_filter(ex), column.is_not(None))
                         .group_by(column, Answer.scenario_id, Answer.outcome))
        per_policy = {}
        for key, policy in policies.items():
            if policy["kind"] == "pooled":
                continue
            tally = {}
            for group, scenario_counts in counts.items():
                agree = total = 0
                for sid, outcomes in scenario_counts.items():
                    if sid in policy["decisions"]:
                        agree += outcomes.get(policy["decisions"][sid], 0)
                        total += sum(outcomes.values())
                tally[str(group).lower()] = (agree, total)
            per_policy[key] = analysis.group_test(tally)
        out[column_name] = per_policy
    return {"exclusions": asdict(ex), "groups": out}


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
        minimums[key] = []
        longest = max(windows[i][-1][0] for i in ids)
        grid = np.linspace(0, longest, CURVE_POINTS)
        stacked = []
        for i in ids:
            steps, lows = zip(*windows[i], strict=True)
            minimums[key].append(minimum_reward(list(lows)))
            stacked.append(np.interp(grid, steps, lows))
        arr = np.array(stacked)
        curves[key] = {"step": grid.tolist(), "mean": arr.mean(axis=0).tolist(),
                       "std": arr.std(axis=0).tolist(), "runs": len(ids)}
    return {"table6": analysis.table6(minimums), "curves": curves}


