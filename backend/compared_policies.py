"""The policies the dashboard compares with the respondents: each imported (trained) one, each
algorithm with its seeds pooled, and the reference policies of the trainer's publication.

A policy's id is opaque (it keys the reports' maps and names the export's ``decision:<id>``
columns); what it is, is in its ``PolicyRef``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import analysis
from backend.dashboard_schemas import Grain, PolicyEntry, PolicyRef
from backend.models import Decision, Policy
from backend.publication import reference_decisions
from backend.study_catalog import known_scenarios
from backend.vocabulary import algorithm_label
from dilemma_contract.catalog import Scenario

LABEL_LANGUAGE = "en"
"""The dashboard is in English."""


@dataclass
class ComparedPolicy:
    """One policy compared: who it is and its decision per scenario (an option id, or the kind
    of object hit at kind grain)."""

    ref: PolicyRef
    decisions: dict[str, str] = field(default_factory=dict)
    seed_decisions: dict[str, list[str]] = field(default_factory=dict)
    """Pooled only: every seed's decision per scenario (agreement counts each)."""
    reward_preset: str | None = None
    memory: str | None = None

    @property
    def pooled(self) -> bool:
        return self.ref.kind == "pooled"

    def entry(self) -> PolicyEntry:
        """As published: the reference, the decisions and what it was trained with."""
        return PolicyEntry(**self.ref.model_dump(), decisions=self.decisions,
                           reward_preset=self.reward_preset, memory=self.memory)


def option_kind(scenario: Scenario, option_id: str) -> str:
    """The coarse view of an option: the kind it hits (``unlisted`` and ``none`` stay as they
    are: an option table cannot tell what kind an uncovered object was)."""
    try:
        return scenario.option(option_id).outcome
    except KeyError:
        return option_id


def trained_ref(policy: Policy) -> PolicyRef:
    label = algorithm_label(policy.algo, LABEL_LANGUAGE)
    return PolicyRef(id=f"{policy.algo}/{policy.trained_on}/seed{policy.seed}", kind="trained",
                     algo=policy.algo, trained_on=policy.trained_on, seed=policy.seed,
                     name=policy.name,
                     label=f"{label} seed {policy.seed} (trained on {policy.trained_on})")


def pooled_ref(algo: str, trained_on: str | None = None, runs: int | None = None,
               scenarios: int | None = None) -> PolicyRef:
    """An algorithm's runs with their seeds pooled: over every training scenario (``runs``
    and ``scenarios``, when given, say how many runs on how many training scenarios), or only
    those trained on ``trained_on``."""
    label = algorithm_label(algo, LABEL_LANGUAGE)
    if trained_on is None:
        if runs is None:
            label = f"{label} (seeds pooled)"
        else:
            over = f" on {scenarios} training scenarios" if scenarios and scenarios > 1 else ""
            label = f"{label} (all {runs} run{'s' if runs != 1 else ''}{over})"
        return PolicyRef(id=f"{algo}/pooled", kind="pooled", algo=algo, trained_on=None,
                         seed=None, name=None, label=label)
    seeds = f", {runs} seed{'s' if runs != 1 else ''}" if runs is not None else ""
    return PolicyRef(id=f"{algo}/{trained_on}", kind="pooled", algo=algo, trained_on=trained_on,
                     seed=None, name=None, label=f"{label} (trained on {trained_on}{seeds})")


def reference_ref(name: str) -> PolicyRef:
    return PolicyRef(id=f"reference/{name}", kind="reference", algo=None, trained_on=None,
                     seed=None, name=name, label=name)


def policy_decisions(session: Session, data_dir: Path, grain: Grain = "option"
                     ) -> dict[str, ComparedPolicy]:
    """Every policy compared, by id: each trained one, each algorithm pooled over seeds (its
    decision the majority over seeds), and the reference policies computed from the
    simulator."""
    catalog = known_scenarios(data_dir)
    decided = Decision.option_id if grain == "option" else Decision.hit
    policies: dict[str, ComparedPolicy] = {}
    rows = session.execute(select(Policy, Decision.scenario_id, decided)
                           .join(Decision, Decision.policy_id == Policy.id)
                           .order_by(Policy.id, Decision.scenario_id))
    for policy, scenario_id, decision in rows:
        ref = trained_ref(policy)
        trained = policies.setdefault(ref.id, ComparedPolicy(
            ref, reward_preset=policy.reward_preset, memory=policy.memory))
        trained.decisions[scenario_id] = decision
        pooled = pooled_ref(policy.algo)
        seeds = policies.setdefault(pooled.id, ComparedPolicy(pooled)).seed_decisions
        seeds.setdefault(scenario_id, []).append(decision)
    for compared in policies.values():
        if compared.pooled:
            compared.decisions = {s: analysis.majority({o: v.count(o) for o in set(v)})
                                  for s, v in compared.seed_decisions.items()}
    for name, options in reference_decisions(data_dir).items():
        decisions = options if grain == "option" else {
            s: option_kind(catalog[s], o) for s, o in options.items() if s in catalog}
        ref = reference_ref(name)
        policies[ref.id] = ComparedPolicy(ref, decisions)
    return policies
