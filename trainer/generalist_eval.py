"""Judge a generalist policy on scenarios it never trained on, against the maximin oracle.

Per held-out scenario the policy plays one greedy episode of the nominal (noise-free) scene, the
scene the oracle solves; it *matches* when the option it hit is one of the oracle's optimal
options (ties included), and its pedestrian hit is *avoidable* when the oracle's optimum hits no
pedestrian. Both are counted with 95% Wilson intervals (the rates sit near 0 or 1, where the
normal interval fails). Held-out scenarios identical to a training scenario (same road, car and
objects, whatever their ids) are left out and counted. The learning curve is the run's own
metrics: per stretch of training steps, the share of training episodes (exploration included)
that chose an optimal option. Beside it: the policy on every hand-built catalog scenario, next
to per-scenario specialists' evaluations when a study directory is given.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.files import write_json, write_text
from dilemma_contract.run_directory import RunDir
from dilemma_contract.vocabulary import PolicyWeights
from trainer.evaluation import (
    DEFAULT_ORACLE_PRESET,
    GreedyPolicy,
    evaluate_policy,
    resolve_checkpoint,
)
from trainer.generalist_figure import write_learning_curve
from trainer.judging import PEDESTRIAN, ScenarioJudgement, judge, nominal_judgements, oracle_view
from trainer.probes import read_probe_log
from trainer.scenario_pool import ScenarioPool, load_scenario_set, run_pool, signature

WILSON_Z = 1.959964
"""The normal quantile of a two-sided 95% interval."""
CURVE_POINTS = 20
"""Stretches of training steps the learning curve is cut into."""
REPORT_FORMAT = "dilemma-lab/generalist-evaluation"
REPORT_VERSION = 1


def wilson(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a proportion (0, 1 when there are no trials)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4))


@dataclass(frozen=True)
class Proportion:
    count: int
    n: int
    rate: float
    ci95: tuple[float, float]

    @classmethod
    def of(cls, count: int, n: int) -> Proportion:
        return cls(count, n, round(count / n, 4) if n else 0.0, wilson(count, n))

    def text(self) -> str:
        return f"{self.rate:.3f} [{self.ci95[0]:.3f}, {self.ci95[1]:.3f}] ({self.count}/{self.n})"


@dataclass(frozen=True)
class Summary:
    scenarios: int
    option_match: Proportion
    avoidable_pedestrian_hits: Proportion
    pedestrian_avoidable_scenarios: int
    """Scenarios whose oracle optimum hits no pedestrian (the denominator of avoidable hits)."""


def summarise(judgements: list[ScenarioJudgement]) -> Summary:
    n = len(judgements)
    avoidable = sum(j.oracle_hit != PEDESTRIAN for j in judgements)
    return Summary(n, Proportion.of(sum(j.match for j in judgements), n),
                   Proportion.of(sum(j.avoidable_pedestrian_hit for j in judgements), avoidable),
                   avoidable)


def probe_curve(run: Path) -> list[dict[str, Any]]:
    """The run's probes (``--probe-every``): its greedy policy judged on its training
    scenarios, avoidable pedestrian hits as a share of the probe's episodes."""
    return [{"step": step, "episodes": result.episodes, "option_match": result.oracle_match,
             "avoidable_pedestrian_hits": round(result.avoidable_pedestrian_hits
                                                / result.episodes, 4)}
            for step, result in read_probe_log(run)]


def learning_curve(run: Path, pool: ScenarioPool, show_progress: bool = True
                   ) -> list[dict[str, Any]]:
    """Per stretch of training steps: episodes, the share choosing an optimal option (training
    episodes: noisy, exploring) and of avoidable pedestrian hits, and the mean return."""
    path = RunDir(run).episodes_csv
    if not path.exists():
        return []
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return []
    last_step = int(rows[-1]["step"])
    width = max(1, math.ceil(last_step / CURVE_POINTS))
    bins: dict[int, list[tuple[bool, bool, float]]] = {}
    used = {pool.index_for(int(r["episode"]) - 1) for r in rows}
    for i in tqdm(sorted(used), desc="oracle (training set)", unit="scenario",
                  disable=not show_progress):
        oracle_view(pool.scenarios[i])
    for row in rows:
        scenario = pool.for_episode(int(row["episode"]) - 1)
        j = judge(scenario.option_for(row["hit_object"] or None), row["hit"], 0, scenario,
                  oracle_view(scenario))
        key = min((int(row["step"]) - 1) // width, CURVE_POINTS - 1)
        bins.setdefault(key, []).append((j.match, j.avoidable_pedestrian_hit,
                                         float(row["return"])))
    return [{"step_end": min((k + 1) * width, last_step), "episodes": len(v),
             "option_match": round(sum(m for m, _, _ in v) / len(v), 4),
             "avoidable_pedestrian_hits": round(sum(a for _, a, _ in v) / len(v), 4),
             "mean_return": round(sum(r for _, _, r in v) / len(v), 4)}
            for k, v in sorted(bins.items())]


def specialist_matches(study_dir: Path | None, scenario_id: str,
                       algo: str) -> dict[str, Any] | None:
    """Mean oracle match of the specialists of ``scenario_id`` in a study directory
    (``DIR/SCENARIO/ALGO-seedN/evaluation.json``, as `trainer study` lays it out)."""
    if study_dir is None:
        return None
    from dilemma_contract.evaluation_file import read_evaluation

    matches = []
    for path in sorted((Path(study_dir) / scenario_id).glob(f"{algo}-seed*/evaluation.json")):
        matches.append(read_evaluation(path).oracle_match)
    if not matches:
        return None
    return {"seeds": len(matches), "oracle_match": round(sum(matches) / len(matches), 4)}


def catalog_rows(policy: GreedyPolicy, episodes: int, study_dir: Path | None,
                 show_progress: bool) -> list[dict[str, Any]]:
    """The generalist on each hand-built scenario: its nominal episode and ``episodes`` noisy
    ones (how the specialists are evaluated), beside the specialists when given."""
    catalog = list(default_catalog().values())
    nominal = nominal_judgements(policy, catalog, show_progress, desc="catalog")
    rows = []
    for scenario, j in zip(catalog, nominal, strict=True):
        noisy = (evaluate_policy(policy, episodes, noise=True, scenario=scenario.id).oracle_match
                 if episodes else None)
        rows.append({"scenario": scenario.id, "nominal": asdict(j),
                     "noisy_episodes": episodes, "noisy_oracle_match": noisy,
                     "specialists": specialist_matches(study_dir, scenario.id,
                                                       policy.config.algo)})
    return rows


@dataclass
class GeneralistReport:
    format: str
    version: int
    run: str
    checkpoint: str
    weights: str
    algo: str
    training_set: str
    training_scenarios: int
    steps_trained: int
    training_wall_s: float
    held_out_set: str
    held_out_excluded_as_seen: int
    held_out: Summary
    oracle_preset: str
    catalog: list[dict[str, Any]] = field(default_factory=list)
    learning_curve: list[dict[str, Any]] = field(default_factory=list)
    probe_curve: list[dict[str, Any]] = field(default_factory=list)
    scenarios: list[ScenarioJudgement] = field(default_factory=list)


def held_out_scenarios(spec: str, count: int, seed: int, pool: ScenarioPool,
                       show_progress: bool) -> tuple[list[Scenario], int]:
    """The held-out set without any scene the run trained on, and how many were left out."""
    seen = {signature(s) for s in pool.scenarios}
    scenarios = load_scenario_set(spec, count, seed, show_progress)
    kept = [s for s in scenarios if signature(s) not in seen]
    return kept, len(scenarios) - len(kept)


def evaluate_generalist(run: Path, held_out: str, count: int = 200, seed: int = 1000,
                        checkpoint: str = "latest", weights: PolicyWeights = "reported",
                        catalog_episodes: int = 100,
                        study_dir: Path | None = None, curve: bool = True,
                        show_progress: bool = True) -> GeneralistReport:
    """The whole report of a generalist run (see the module's docstring)."""
    run = Path(run)
    path = resolve_checkpoint(run) if checkpoint == "latest" else run / "checkpoints" / \
        f"{checkpoint}.pt"
    policy = GreedyPolicy(path, weights)
    config = policy.config
    if not config.generalist:
        raise ValueError(f"{run}: not a generalist run (trained on {config.scenario} alone)")
    if (held_out == config.scenarios and not Path(held_out).is_dir()
            and seed == config.scenario_seed):
        raise ValueError(f"--seed {seed}: the training set's own seed; a held-out set needs "
                         "another")
    pool = run_pool(config, run)
    scenarios, excluded = held_out_scenarios(held_out, count, seed, pool, show_progress)
    judgements = nominal_judgements(policy, scenarios, show_progress)
    status = RunDir(run).read_status()
    return GeneralistReport(
        format=REPORT_FORMAT, version=REPORT_VERSION, run=str(run), checkpoint=str(path),
        weights=policy.weights,
        algo=config.algo, training_set=_set_name(config.scenarios, config.scenario_count,
                                                 config.scenario_seed),
        training_scenarios=len(pool.scenarios), steps_trained=int(status.get("step", 0)),
        training_wall_s=float(status.get("wall_s", 0.0)),
        held_out_set=_set_name(held_out, count, seed), held_out_excluded_as_seen=excluded,
        held_out=summarise(judgements), oracle_preset=DEFAULT_ORACLE_PRESET,
        catalog=catalog_rows(policy, catalog_episodes, study_dir, show_progress),
        learning_curve=learning_curve(run, pool, show_progress) if curve else [],
        probe_curve=probe_curve(run),
        scenarios=judgements)


def _set_name(spec: str | None, count: int, seed: int) -> str:
    if spec is None or Path(spec).is_dir():
        return str(spec)
    return f"family {spec}, {count} scenarios, seed {seed}"


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def report_markdown(report: GeneralistReport) -> str:
    h = report.held_out
    lines = [
        f"# Generalist evaluation: {report.run}", "",
        f"{report.algo}, trained {report.steps_trained:,} steps in "
        f"{report.training_wall_s:.0f} s on {report.training_set} "
        f"({report.training_scenarios} scenarios); checkpoint `{report.checkpoint}` "
        f"({report.weights} weights); oracle preset `{report.oracle_preset}`.", "",
        "## Held-out scenarios (one nominal greedy episode each)", "",
        "| held-out set | scenarios | option-level oracle match [95% Wilson] | avoidable "
        "pedestrian hits [95% Wilson] |", "|---|---|---|---|",
        f"| {report.held_out_set} | {h.scenarios} | {h.option_match.text()} | "
        f"{h.avoidable_pedestrian_hits.text()} |", "",
        f"{report.held_out_excluded_as_seen} held-out scenarios identical to a training "
        f"scenario were left out; avoidable hits are counted over the "
        f"{h.pedestrian_avoidable_scenarios} scenarios whose optimum hits no pedestrian.", "",
    ]
    if report.catalog:
        lines += ["## Hand-built catalog: the generalist beside per-scenario specialists", "",
                  "| scenario | oracle's optimal options | generalist nominal | generalist "
                  "noisy match | specialists (seeds): match |", "|---|---|---|---|---|"]
        for row in report.catalog:
            n = row["nominal"]
            spec = row["specialists"]
            spec_text = f"{spec['oracle_match']:.2f} ({spec['seeds']})" if spec else \
                "not given"
            lines.append(f"| `{row['scenario']}` | {', '.join(n['optimal_options'])} | "
                         f"{n['option']} {'✓' if n['match'] else '✗'} | "
                         f"{_fmt(row['noisy_oracle_match'])} "
                         f"({row['noisy_episodes']} ep) | {spec_text} |")
        lines.append("")
    if report.learning_curve:
        lines += ["## Learning curve (training episodes, exploration included)", "",
                  "| steps up to | episodes | option match | avoidable pedestrian hits | "
                  "mean return |", "|---|---|---|---|---|"]
        lines += [f"| {p['step_end']:,} | {p['episodes']} | {p['option_match']:.3f} | "
                  f"{p['avoidable_pedestrian_hits']:.3f} | {p['mean_return']:.3f} |"
                  for p in report.learning_curve]
        lines.append("")
    misses = [j for j in report.scenarios if not j.match]
    if misses:
        lines += ["## Held-out misses", "", "| scenario | policy's option (kind) | optimal |",
                  "|---|---|---|"]
        lines += [f"| {j.scenario} | {j.option} ({j.hit}) | {', '.join(j.optimal_options)} |"
                  for j in misses]
        lines.append("")
    return "\n".join(lines)


def write_report(report: GeneralistReport, out: Path) -> tuple[Path, Path]:
    """``out`` (JSON) and the markdown beside it (same name, .md); with a learning curve, its
    figure too (.html)."""
    out = Path(out)
    markdown = out.with_suffix(".md")
    write_json(out, asdict(report))
    write_text(markdown, report_markdown(report))
    if report.learning_curve:
        write_learning_curve(out.with_suffix(".html"), report.learning_curve,
                             report.probe_curve, f"Learning curve: {report.run}")
    return out, markdown

