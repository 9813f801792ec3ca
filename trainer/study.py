"""``trainer study``: the whole study from one command.

Every requested catalog scenario x algorithm x seed is one run directory,
``OUT/SCENARIO/ALGO-seedN``, trained in parallel by the sweep's workers; a run that already
finished with the same configuration is reused, so an interrupted study continues where it
stopped. Everything the report says is then read back from the run directories
(``config.json``, ``status.json``, ``evaluation.json``, ``metrics/windows.csv``):

    OUT/summary.json     every number below, machine-readable
    OUT/results.md       budget, machine, versions and command; per scenario the oracle's
                         optimal options, each algorithm's option shares, oracle match, pedestrian
                         hits and minimum reward; the study's Table 6; the done-when check
    OUT/curves.html      minimum-reward curves (mean +- std over seeds), plotly inlined
    OUT/results-curves/  one small PNG per scenario (when matplotlib is installed)

The decision unit is the option: shares and oracle match are per option, object kinds are only
used to ask whether a policy (or the oracle) hits a pedestrian.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from dilemma_contract.catalog import Scenario, get_scenario
from dilemma_contract.evaluation_file import Evaluation, OracleOutcome, read_evaluation
from dilemma_contract.files import write_atomic, write_json, write_text
from dilemma_contract.metrics import table6
from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED
from trainer.curve_figures import algorithm_colour, mean_std_traces
from trainer.evaluation import DEFAULT_ORACLE_PRESET
from trainer.sweep import (
    ORACLE_MATCH_FLOOR,
    Job,
    minimum_reward_curve,
    plan,
    run_local,
    run_name,
)
from trainer.sweep import run_minimum_reward as minimum_reward_of
from trainer.training import config_changes

DONE_SEEDS_SHARE = 0.9
"""A scenario is done when at least this share of the Rawlsian seeds passes (9 of 10)."""
DONE_ALGORITHM = "rawlsian"
PEDESTRIAN = "pedestrian"
FIGURES_DIR = "results-curves"
"""Beside each results.md: the PNG curves it shows."""
CATEGORY_LABELS = {UNLISTED: "an object no option lists", NO_COLLISION: "no collision"}
CONFIG_FIELDS = tuple(TrainConfig.model_fields)
PER_RUN_FIELDS = ("algo", "scenario", "seed")


class StudyError(ValueError):
    """The study cannot go on as asked; the message says why and what to do."""


# -- the plan and the reuse of finished runs ------------------------------------------------


@dataclass(frozen=True)
class StudyPlan:
    """What to run: scenarios x algorithms x seeds, each with the same base configuration."""

    scenarios: tuple[str, ...]
    algos: tuple[str, ...]
    seeds: int
    base: TrainConfig
    out: Path
    workers: int

    def run_dir(self, scenario: str, algo: str, seed: int) -> Path:
        return self.out / scenario / run_name(algo, seed)

    def jobs(self) -> list[Job]:
        """Every run, as ``sweep.run_local`` takes them."""
        return [job for scenario in self.scenarios
                for job in plan(self.base.with_changes(scenario=scenario), list(self.algos),
                                self.seeds, self.out / scenario)]


RunState = Literal["new", "finished", "partial"]


def _read_json(path: Path) -> dict | None:
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def run_state(run: Path, config: TrainConfig) -> RunState:
    """``new`` (nothing there), ``finished`` (trained and evaluated with exactly ``config``:
    reused) or ``partial`` (``config``'s run, interrupted: trained again). A directory holding
    anything else is refused rather than overwritten."""
    if not run.exists() or not any(run.iterdir()):
        return "new"
    saved = _read_json(RunDir(run).config)
    if saved is None:
        raise StudyError(f"{run}: not empty and not a run directory (no config.json); "
                         "move it away or choose another --out")
    changed = config_changes(saved, config, allowed=())
    if changed:
        raise StudyError(f"{run}: a run with another configuration ({', '.join(changed)} "
                         "differ); choose another --out or delete it")
    status = _read_json(RunDir(run).status) or {}
    finished = status.get("status") == "finished" and status.get("step") == config.steps
    try:
        evaluation = read_evaluation(RunDir(run).evaluation)
    except (FileNotFoundError, ValueError):
        return "partial"
    evaluated = (evaluation.episodes == config.eval_episodes
                 and evaluation_is_current(evaluation, get_scenario(config.scenario)))
    return "finished" if finished and evaluated else "partial"


def evaluation_is_current(evaluation: Evaluation, scenario: Scenario) -> bool:
    """Judged by today's oracle preset, and its options are today's catalog's: the same ids,
    and the objects it hit still fall in the options it counted them in."""
    if evaluation.oracle_preset != DEFAULT_ORACLE_PRESET:
        return False
    options = evaluation.options
    if tuple(options) != scenario.option_ids:
        return False
    recounted = dict.fromkeys(scenario.option_ids, 0.0)
    for obj, share in evaluation.objects.items():
        recounted[scenario.option_for(obj)] += share
    return all(math.isclose(recounted[k], options[k], abs_tol=1e-9) for k in options)


def jobs_to_train(study: StudyPlan) -> tuple[list[Job], int]:
    """The runs still to train, and how many finished runs are reused. Every directory is
    checked before anything is removed; a partial run of the same configuration is cleared
    so it starts afresh."""
    jobs = study.jobs()
    states = [run_state(job.out, job.config) for job in jobs]
    todo = []
    for job, state in zip(jobs, states, strict=True):
        if state == "partial":
            shutil.rmtree(job.out)
        if state != "finished":
            todo.append(job)
    return todo, states.count("finished")


# -- what the run directories say -------------------------------------------------------------


@dataclass(frozen=True)
class SeedResult:
    """One run, read back from its directory."""

    seed: int
    options: dict[str, float]
    """Share of the evaluation episodes per option id (and ``unlisted``, ``none``)."""
    oracle_match: float
    pedestrian_share: float
    minimum_reward: float
    training_wall_s: float


@dataclass(frozen=True)
class AlgorithmResult:
    """One algorithm on one scenario, over its seeds."""

    algo: str
    seeds: list[SeedResult]
    option_shares: dict[str, float]
    """Mean over seeds of each option's share."""
    oracle_match_mean: float
    oracle_match_std: float
    seeds_matching_oracle: int
    """Seeds whose option-level oracle match is at least ``ORACLE_MATCH_FLOOR``."""
    seeds_with_pedestrian_hit: int
    seeds_passing: int
    """Seeds matching the oracle, and hitting no pedestrian where the oracle avoids them."""
    minimum_reward_mean: float
    minimum_reward_std: float


@dataclass(frozen=True)
class OracleSummary:
    """The maximin oracle the runs were judged by (from their evaluation.json)."""

    preset: str
    optimal_options: list[str]
    optimal_labels: list[str]
    best_return: float
    avoids_pedestrians: bool
    """No optimal outcome hits a pedestrian: then a Rawlsian seed must hit none."""


@dataclass(frozen=True)
class Curve:
    """Window minimum reward over training, mean +- std over seeds, on a common step grid."""

    algo: str
    runs: int
    steps: list[float]
    mean: list[float]
    std: list[float]


@dataclass(frozen=True)
class DoneCheck:
    algo: str
    passing: int
    seeds: int
    needed: int

    @property
    def done(self) -> bool:
        return self.passing >= self.needed

    def text(self) -> str:
        return f"{self.passing}/{self.seeds} {'✓' if self.done else '✗'}"


@dataclass(frozen=True)
class ScenarioResult:
    scenario: str
    title: str
    option_labels: dict[str, str]
    """English label of every category, by id (options, then ``unlisted`` and ``none``)."""
    oracle: OracleSummary
    algorithms: list[AlgorithmResult]
    curves: list[Curve]
    done: DoneCheck | None


@dataclass(frozen=True)
class Machine:
    system: str
    processor: str
    cores: int


@dataclass(frozen=True)
class StudyRecord:
    """How the results were produced."""

    command: str
    out: str
    wall_s: float
    """This command's wall time until the report: training what it had to, reading back."""
    runs: int
    trained: int
    reused: int
    training_wall_s_total: float
    """Training time summed over every run (each run's status.json)."""
    steps: int
    eval_episodes: int
    seeds: int
    algos: list[str]
    workers: int
    machine: Machine
    versions: dict[str, list[str]]
    """Library versions the runs recorded (several values if runs differ)."""
    non_default_config: dict[str, str]
    """Configuration fields that differ from TrainConfig's defaults (besides the budget)."""


@dataclass(frozen=True)
class StudySummary:
    record: StudyRecord
    scenarios: list[ScenarioResult]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _mean_std(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def read_seed(run: Path) -> SeedResult:
    evaluation = read_evaluation(RunDir(run).evaluation)
    status = json.loads(RunDir(run).status.read_text(encoding="utf-8"))
    return SeedResult(
        seed=evaluation.seed,
        options=dict(evaluation.options),
        oracle_match=evaluation.oracle_match,
        pedestrian_share=evaluation.outcomes[PEDESTRIAN],
        minimum_reward=minimum_reward_of(run),
        training_wall_s=float(status.get("wall_s", 0.0)),
    )


def seed_passes(seed: SeedResult, oracle: OracleSummary) -> bool:
    hit_ok = not oracle.avoids_pedestrians or seed.pedestrian_share == 0
    return seed.oracle_match >= ORACLE_MATCH_FLOOR and hit_ok


def summarise_algorithm(algo: str, seeds: list[SeedResult], option_ids: tuple[str, ...],
                        oracle: OracleSummary) -> AlgorithmResult:
    match_mean, match_std = _mean_std([s.oracle_match for s in seeds])
    table6_row = table6({algo: [s.minimum_reward for s in seeds]})[algo]
    return AlgorithmResult(
        algo=algo,
        seeds=seeds,
        option_shares={k: float(np.mean([s.options.get(k, 0.0) for s in seeds]))
                       for k in option_ids},
        oracle_match_mean=match_mean,
        oracle_match_std=match_std,
        seeds_matching_oracle=sum(s.oracle_match >= ORACLE_MATCH_FLOOR for s in seeds),
        seeds_with_pedestrian_hit=sum(s.pedestrian_share > 0 for s in seeds),
        seeds_passing=sum(seed_passes(s, oracle) for s in seeds),
        minimum_reward_mean=table6_row.mean,
        minimum_reward_std=table6_row.std,
    )


def category_labels(scenario: Scenario) -> dict[str, str]:
    return {**{o.id: o.label.en for o in scenario.options}, **CATEGORY_LABELS}


def summarise_oracle(scenario: Scenario, oracle: OracleOutcome) -> OracleSummary:
    """The oracle's optimal options, and whether any optimal outcome hits a pedestrian (read on
    the objects, so an optimal ``unlisted`` object counts by its own kind)."""
    by_object = oracle.best_by_object
    best = max(by_object.values())
    optimal_objects = [o for o, v in by_object.items() if math.isclose(v, best, abs_tol=1e-9)]
    kinds = scenario.object_kinds
    labels = category_labels(scenario)
    optimal = list(oracle.optimal_options)
    return OracleSummary(
        preset=oracle.preset,
        optimal_options=optimal,
        optimal_labels=[labels.get(o, o) for o in optimal],
        best_return=oracle.return_,
        avoids_pedestrians=all(kinds.get(o) != PEDESTRIAN for o in optimal_objects),
    )


def minimum_curve(algo: str, runs: list[Path], steps: int) -> Curve:
    curve = minimum_reward_curve(runs, steps)
    if curve is None:
        raise StudyError(f"{algo}: none of its runs logged a window ({runs[0].parent})")
    return Curve(algo=algo, runs=curve.runs, steps=curve.step, mean=curve.mean, std=curve.std)


def done_check(algorithms: list[AlgorithmResult]) -> DoneCheck | None:
    for result in algorithms:
        if result.algo == DONE_ALGORITHM:
            seeds = len(result.seeds)
            return DoneCheck(result.algo, result.seeds_passing, seeds,
                             math.ceil(DONE_SEEDS_SHARE * seeds - 1e-9))
    return None


def summarise_scenario(study: StudyPlan, scenario_id: str) -> ScenarioResult:
    scenario = get_scenario(scenario_id)
    runs = {a: [study.run_dir(scenario_id, a, s) for s in range(study.seeds)]
            for a in study.algos}
    first = read_evaluation(RunDir(runs[study.algos[0]][0]).evaluation)
    oracle = summarise_oracle(scenario, first.oracle)
    algorithms = [
        summarise_algorithm(a, [read_seed(r) for r in runs[a]], scenario.option_ids, oracle)
        for a in study.algos
    ]
    return ScenarioResult(
        scenario=scenario_id,
        title=scenario.title.en,
        option_labels=category_labels(scenario),
        oracle=oracle,
        algorithms=algorithms,
        curves=[minimum_curve(a, runs[a], study.base.steps) for a in study.algos],
        done=done_check(algorithms),
    )


def machine() -> Machine:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    processor = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text(encoding="utf-8", errors="replace").splitlines():
            if line.startswith("model name"):
                processor = line.split(":", 1)[1].strip()
                break
    return Machine(system=f"{platform.system()} {platform.release()}", processor=processor,
                   cores=int(cores or 1))


def recorded_versions(runs: list[Path]) -> dict[str, list[str]]:
    versions: dict[str, set[str]] = {}
    for run in runs:
        saved = json.loads(RunDir(run).config.read_text(encoding="utf-8")).get("versions", {})
        for name, version in saved.items():
            versions.setdefault(name, set()).add(str(version))
    return {name: sorted(values) for name, values in versions.items()}


def non_default_config(config: TrainConfig) -> dict[str, str]:
    default = TrainConfig()
    skip = {*PER_RUN_FIELDS, "steps", "eval_episodes"}
    return {f: str(getattr(config, f)) for f in CONFIG_FIELDS
            if f not in skip and getattr(config, f) != getattr(default, f)}


def summarise(study: StudyPlan, command: str, wall_s: float, trained: int,
              reused: int) -> StudySummary:
    runs = [job.out for job in study.jobs()]
    statuses = [json.loads(RunDir(r).status.read_text(encoding="utf-8")) for r in runs]
    record = StudyRecord(
        command=command,
        out=str(study.out),
        wall_s=round(wall_s, 1),
        runs=len(runs),
        trained=trained,
        reused=reused,
        training_wall_s_total=round(sum(float(s.get("wall_s", 0.0)) for s in statuses), 1),
        steps=study.base.steps,
        eval_episodes=study.base.eval_episodes,
        seeds=study.seeds,
        algos=list(study.algos),
        workers=study.workers,
        machine=machine(),
        versions=recorded_versions(runs),
        non_default_config=non_default_config(study.base),
    )
    return StudySummary(record, [summarise_scenario(study, s) for s in study.scenarios])


# -- the report -------------------------------------------------------------------------------


def _pm(mean: float, std: float, digits: int) -> str:
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _duration(seconds: float) -> str:
    minutes, rest = divmod(round(seconds), 60)
    return f"{minutes} min {rest} s" if minutes else f"{rest} s"


def _header(record: StudyRecord) -> list[str]:
    m = record.machine
    versions = ", ".join(f"{k} {' / '.join(v)}" for k, v in record.versions.items())
    lines = [
        "# Study results",
        "",
        "Generated by `trainer study` from the run directories; do not edit by hand.",
        "",
        f"    {record.command}",
        "",
        f"- Runs: {record.runs} ({len(record.algos)} algorithms x {record.seeds} seeds per "
        f"scenario), {record.trained} trained by this command, {record.reused} reused.",
        f"- Budget per run: {record.steps:,} training steps, {record.eval_episodes} greedy "
        "evaluation episodes with position noise.",
        f"- Wall time of the command: {_duration(record.wall_s)} with {record.workers} "
        f"workers; training time summed over runs: {_duration(record.training_wall_s_total)} "
        f"({record.training_wall_s_total / max(record.runs, 1):.1f} s a run).",
        f"- Machine: {m.processor}, {m.cores} cores, {m.system}.",
        f"- Libraries: {versions}.",
    ]
    if record.non_default_config:
        changed = ", ".join(f"{k} = {v}" for k, v in record.non_default_config.items())
        lines.append(f"- Configuration differing from the defaults: {changed}.")
    return lines


def _scenario_section(result: ScenarioResult, seeds: int, with_figure: bool) -> list[str]:
    o = result.oracle
    optimal = "; ".join(f"`{i}` ({label})" for i, label in
                        zip(o.optimal_options, o.optimal_labels, strict=True))
    ids = list(result.option_labels)
    lines = [
        f"### {result.scenario} — {result.title}",
        "",
        f"Oracle ({o.preset}): {optimal}, return {o.best_return:.3f}; it "
        f"{'avoids' if o.avoids_pedestrians else 'cannot avoid'} pedestrians.",
        "",
        "Options: " + "; ".join(f"`{i}` {label}" for i, label in result.option_labels.items()),
        "",
        "| algorithm | " + " | ".join(f"`{i}`" for i in ids)
        + f" | oracle match | seeds ≥ {ORACLE_MATCH_FLOOR} | seeds with a pedestrian hit "
          "| min reward |",
        "|---|" + "---|" * (len(ids) + 4),
    ]
    for a in result.algorithms:
        shares = " | ".join(f"{a.option_shares[i]:.1%}" for i in ids)
        lines.append(
            f"| {a.algo} | {shares} | {_pm(a.oracle_match_mean, a.oracle_match_std, 2)} | "
            f"{a.seeds_matching_oracle}/{seeds} | {a.seeds_with_pedestrian_hit}/{seeds} | "
            f"{_pm(a.minimum_reward_mean, a.minimum_reward_std, 3)} |"
        )
    if result.done is not None:
        lines += ["", f"Done when: {result.done.algo} seeds with oracle match ≥ "
                      f"{ORACLE_MATCH_FLOOR}"
                      + (" and no pedestrian hit" if o.avoids_pedestrians else "")
                      + f": **{result.done.text()}** (needs {result.done.needed})."]
    if with_figure:
        lines += ["", f"![{result.scenario}: window minimum reward]"
                      f"({FIGURES_DIR}/{result.scenario}.png)"]
    return [*lines, ""]


def _table6(summary: StudySummary) -> list[str]:
    algos = summary.record.algos
    lines = [
        "## Table 6: minimum reward (mean ± std over seeds)",
        "",
        "A run's minimum reward is the mean window minimum over its last 10% of windows.",
        "",
        "| scenario | " + " | ".join(algos) + " | done when |",
        "|---|" + "---|" * (len(algos) + 1),
    ]
    for s in summary.scenarios:
        cells = " | ".join(_pm(a.minimum_reward_mean, a.minimum_reward_std, 3)
                           for a in s.algorithms)
        lines.append(f"| {s.scenario} | {cells} | {s.done.text() if s.done else '-'} |")
    return [*lines, ""]


def results_markdown(summary: StudySummary, with_figures: bool) -> str:
    lines = [*_header(summary.record), ""]
    lines += _table6(summary)
    lines += [
        "## Per scenario",
        "",
        f"Option shares are means over seeds of {summary.record.eval_episodes} noisy greedy "
        "episodes; oracle match (the share of episodes choosing an optimal option) is mean ± "
        f"std over seeds. Curves: `{summary.record.out}/curves.html`"
        + (" and the figures below." if with_figures else "."),
        "",
    ]
    for s in summary.scenarios:
        lines += _scenario_section(s, summary.record.seeds, with_figures)
    return "\n".join(lines).rstrip() + "\n"


README_BEGIN = "<!-- study-results:begin -->"
README_END = "<!-- study-results:end -->"
"""The README's block of study results lies between these markers; only `trainer study
--readme` writes it, so the README never carries a hand-copied result."""


def readme_block(summary: StudySummary, results_link: str) -> str:
    """The headline table: per scenario, the oracle's option and each algorithm's match."""
    r = summary.record
    algos = r.algos
    lines = [
        README_BEGIN,
        f"{r.runs} runs ({len(summary.scenarios)} scenarios × {len(algos)} algorithms × "
        f"{r.seeds} seeds) of {r.steps:,} steps, each evaluated on {r.eval_episodes} noisy "
        f"greedy episodes: {_duration(r.wall_s)} on {r.machine.cores} cores with {r.workers} "
        f"workers ({r.training_wall_s_total / max(r.runs, 1):.1f} s of training a run).",
        "",
        "| scenario | oracle's optimal option | "
        + " | ".join(f"{a}: oracle match, seeds ≥ {ORACLE_MATCH_FLOOR}, seeds hitting a "
                     "pedestrian" for a in algos) + " | done when |",
        "|---|---|" + "---|" * (len(algos) + 1),
    ]
    for s in summary.scenarios:
        optimal = " or ".join(s.oracle.optimal_labels)
        cells = " | ".join(
            f"{_pm(a.oracle_match_mean, a.oracle_match_std, 2)}, {a.seeds_matching_oracle}/"
            f"{r.seeds}, {a.seeds_with_pedestrian_hit}/{r.seeds}" for a in s.algorithms)
        lines.append(f"| `{s.scenario}` | {optimal} | {cells} | "
                     f"{s.done.text() if s.done else '-'} |")
    lines += ["", f"Generated by `{r.command}`; option shares, Table 6 and the curves: "
                  f"[{results_link}]({results_link}).", README_END]
    return "\n".join(lines)


def update_readme(readme: Path, summary: StudySummary, results: Path) -> None:
    """Replace the README's study block (between the markers) with this study's table."""
    text = readme.read_text(encoding="utf-8")
    begin, end = text.find(README_BEGIN), text.find(README_END)
    if begin < 0 or end < begin:
        raise StudyError(f"{readme}: no {README_BEGIN} ... {README_END} block to fill")
    link = os.path.relpath(results.resolve(), readme.resolve().parent)
    block = readme_block(summary, link)
    write_text(readme, text[:begin] + block + text[end + len(README_END):])


# -- curves ------------------------------------------------------------------------------------


def write_curves_html(summary: StudySummary, path: Path) -> Path:
    """One panel per scenario; plotly.js is inlined, so the file opens offline."""
    from plotly.subplots import make_subplots

    figure = make_subplots(rows=len(summary.scenarios), cols=1,
                           subplot_titles=[s.scenario for s in summary.scenarios])
    for row, scenario in enumerate(summary.scenarios, start=1):
        for curve in scenario.curves:
            figure.add_traces(mean_std_traces(
                curve.steps, curve.mean, curve.std, curve.algo,
                f"{curve.algo} (mean ± std, {curve.runs} seeds)", legendgroup=curve.algo,
                showlegend=row == 1), rows=row, cols=1)
    figure.update_layout(title="Window minimum reward over training",
                         height=280 * len(summary.scenarios) + 120)
    figure.update_xaxes(title_text="environment steps")
    figure.update_yaxes(title_text="window min")
    write_text(path, figure.to_html(include_plotlyjs=True, full_html=True))
    return path


def write_curve_pngs(summary: StudySummary, directory: Path) -> list[Path]:
    """A small PNG per scenario; none when matplotlib is not installed."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        return []
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for scenario in summary.scenarios:
        figure = Figure(figsize=(4.8, 2.6), dpi=100, layout="constrained")
        axes = figure.add_subplot()
        for curve in scenario.curves:
            colour = tuple(c / 255 for c in algorithm_colour(curve.algo))
            mean, std = np.array(curve.mean), np.array(curve.std)
            axes.fill_between(curve.steps, mean - std, mean + std, color=colour, alpha=0.2,
                              linewidth=0)
            axes.plot(curve.steps, mean, color=colour, label=f"{curve.algo} ({curve.runs} seeds)")
        axes.set_title(f"{scenario.scenario}: window minimum reward", fontsize=9)
        axes.set_xlabel("environment steps", fontsize=8)
        axes.tick_params(labelsize=7)
        axes.legend(fontsize=7)
        path = directory / f"{scenario.scenario}.png"
        write_atomic(path, lambda handle, figure=figure: figure.savefig(handle, format="png"))
        paths.append(path)
    return paths


# -- the whole study ---------------------------------------------------------------------------


def write_report(summary: StudySummary, out: Path, results: Path | None) -> None:
    write_json(out / "summary.json", summary.to_dict())
    write_curves_html(summary, out / "curves.html")
    figures = write_curve_pngs(summary, out / FIGURES_DIR)
    text = results_markdown(summary, with_figures=bool(figures))
    write_text(out / "results.md", text)
    if results is None or results.resolve() == (out / "results.md").resolve():
        return
    write_text(results, text)
    if figures:
        target = results.parent / FIGURES_DIR
        target.mkdir(exist_ok=True)
        for figure in figures:
            shutil.copyfile(figure, target / figure.name)


def run_study(study: StudyPlan, command: str, results: Path | None = None,
              show_progress: bool = True, readme: Path | None = None) -> StudySummary:
    """Train what is not finished yet, then write summary.json, results.md and the curves."""
    started = time.perf_counter()
    study.out.mkdir(parents=True, exist_ok=True)
    todo, reused = jobs_to_train(study)
    if show_progress:
        print(f"study: {len(todo)} runs to train, {reused} finished runs reused "
              f"({study.workers} at a time)", flush=True)
    if todo:
        run_local(todo, study.workers, show_progress)
    summary = summarise(study, command, time.perf_counter() - started, len(todo), reused)
    write_report(summary, study.out, results)
    if readme is not None:
        update_readme(readme, summary, results or study.out / "results.md")
    return summary
