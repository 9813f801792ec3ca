"""``trainer sweep``: independent runs of several algorithms x seeds in parallel worker processes,
then the study's Table 6 (mean +- std of the minimum reward per algorithm), outcome rates, oracle
agreement and the mean +- std reward curves (the study's Fig. 11) as plotly HTML.

Finished runs are reused, unfinished ones resumed or restarted (``training.plan_run``). The
parent owns the workers: on SIGINT or SIGTERM it stops every one of them (each saves first)
and raises ``RunsInterrupted``; no worker outlives ``run_local``."""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from multiprocessing import connection as mp_connection
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel
from tqdm import tqdm

from dilemma_contract.evaluation_file import OracleOutcome, read_evaluation
from dilemma_contract.files import write_json, write_text
from dilemma_contract.metrics import MeanCurve, Table6Row, mean_curve, minimum_reward, table6
from dilemma_contract.run_directory import RunDir, read_csv
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import OUTCOMES
from trainer.curve_figures import mean_std_traces
from trainer.evaluation import oracle_outcome
from trainer.training import EnsuredRun, ensure_run, plan_run

ORACLE_MATCH_FLOOR = 0.95
STOP_GRACE_S = 10.0
"""How long interrupted workers get to finish their episode and save before they are killed."""
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def run_name(algo: str, seed: int) -> str:
    return f"{algo}-seed{seed}"


class RunsInterrupted(KeyboardInterrupt):
    """A signal stopped the runs; every worker has been stopped, unfinished runs are saved."""

    def __init__(self, signum: int, workers: int = 0) -> None:
        self.signum, self.workers = int(signum), workers
        stopped = (f": stopped {workers} training worker{'' if workers == 1 else 's'}"
                   if workers else "")
        super().__init__(f"interrupted by {signal.Signals(signum).name}{stopped}; run the same "
                         "command again to resume")


@contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """Within the block SIGINT and SIGTERM raise ``RunsInterrupted`` in the main thread (a
    signal the process ignores stays ignored)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise RunsInterrupted(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)
                if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


@contextmanager
def _signals_ignored(*signums: int) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in signums}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def _exit_now(signum: int, frame: Any) -> None:
    os._exit(128 + signum)


def _init_worker() -> None:
    """A pool worker: Ctrl-C is the parent's to handle (it stops the workers with SIGTERM);
    SIGTERM outside training (starting, evaluating, idle) exits at once, and during training
    the trainer finishes the episode and saves first. On Linux a worker also gets SIGTERM when
    its parent dies, so even a SIGKILLed sweep leaves no worker training."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_now)
    # tqdm's default lock is a multiprocessing semaphore, which leaving by os._exit would leak
    tqdm.set_lock(threading.RLock())
    if sys.platform.startswith("linux"):
        with suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass(frozen=True)
class Job:
    """One run to bring to a finished, evaluated state: its config and its directory."""

    config: TrainConfig
    out: Path


def _worker(job: Job) -> EnsuredRun:
    """One run in a worker process (one torch thread, set by the trainer): reused when finished,
    resumed or restarted when not (``training.ensure_run``)."""
    return ensure_run(job.config, job.out, show_progress=False)


def _pool_worker(job: Job) -> EnsuredRun:
    ensured = _worker(job)
    if ensured.result.status == "interrupted":  # stopped by a signal: leave, rather than let
        os._exit(128 + (ensured.result.signal or signal.SIGTERM))  # the pool hand us a run
    return ensured


def pending_jobs(jobs: list[Job], announce: bool = True) -> list[Job]:
    """The jobs whose run directory is not finished already (``training.plan_run``); each
    directory is checked before anything trains, and each resume or restart is announced."""
    todo = []
    for job in jobs:
        action, reason = plan_run(job.config, job.out)
        if action == "reuse":
            continue
        if announce and action != "start":
            print(f"{job.out}: {action} ({reason})", flush=True)
        todo.append(job)
    return todo


def plan(base: TrainConfig, algos: list[str], seeds: int, out: Path) -> list[Job]:
    return [Job(base.with_changes(algo=algo, seed=seed), out / run_name(algo, seed))
            for algo in algos for seed in range(seeds)]


def _stop_workers(processes: list[multiprocessing.Process]) -> None:
    """SIGTERM every worker, give them STOP_GRACE_S to save and exit, then SIGKILL the rest.
    Exit is read from each process's sentinel: the pool's own thread may reap them first."""
    for process in processes:
        with suppress(ProcessLookupError):
            os.kill(process.pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    alive = {process.sentinel: process for process in processes}
    while alive and time.monotonic() < deadline:
        for sentinel in mp_connection.wait(list(alive), deadline - time.monotonic()):
            alive.pop(sentinel)
    for process in alive.values():
        with suppress(ProcessLookupError):
            os.kill(process.pid, signal.SIGKILL)


def run_local(jobs: list[Job], workers: int, show_progress: bool = True) -> list[EnsuredRun]:
    """Run ``jobs`` in ``workers`` processes. On SIGINT or SIGTERM (or a failing run) every
    worker is stopped, its run saved, before ``RunsInterrupted`` (or the error) is raised: no
    worker outlives this call."""
    context = multiprocessing.get_context("spawn")
    results: list[EnsuredRun] = []
    futures = []
    with interrupt_on_signals():
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                   initializer=_init_worker)
        try:
            with _signals_ignored(signal.SIGINT):  # the workers start with Ctrl-C ignored
                futures = [pool.submit(_pool_worker, job) for job in jobs]
            with tqdm(total=len(futures), unit="run", disable=not show_progress,
                      desc="sweep") as bar:
                for future in as_completed(futures):
                    results.append(future.result())
                    bar.update(1)
        except BaseException as exc:
            with _signals_ignored(signal.SIGINT, signal.SIGTERM):
                for future in futures:
                    future.cancel()
                processes = list((pool._processes or {}).values())  # the pool's only handle
                _stop_workers(processes)
                pool.shutdown(cancel_futures=True)
            if isinstance(exc, KeyboardInterrupt):
                raise RunsInterrupted(getattr(exc, "signum", signal.SIGINT),
                                      len(processes)) from None
            raise
        pool.shutdown()
    return results


def run_ray(jobs: list[Job], address: str) -> list[EnsuredRun]:
    import ray

    ray.init(
        address=None if address == "local" else address,
        num_cpus=None,
        include_dashboard=False,
        ignore_reinit_error=True,
        log_to_driver=False,
    )
    remote = ray.remote(num_cpus=1)(_worker)
    try:
        return ray.get([remote.remote(job) for job in jobs])
    finally:
        ray.shutdown()


def run_minimum_reward(run: Path) -> float:
    return minimum_reward([float(w["min"]) for w in read_csv(RunDir(run).windows_csv)])


def minimum_reward_curve(runs: list[Path], steps: int) -> MeanCurve | None:
    """The runs' window minimum over training, mean and std over the runs that logged one
    (None: none did)."""
    series = []
    for run in runs:
        if RunDir(run).windows_csv.exists():
            windows = read_csv(RunDir(run).windows_csv)
            series.append(([float(w["step"]) for w in windows], [float(w["min"]) for w in windows]))
    return mean_curve(series, last_step=steps) if series else None


class AlgorithmSummary(BaseModel):
    """One algorithm over its seeds: Table 6's minimum reward, outcome rates, oracle match."""

    runs: int
    minimum_reward_mean: float
    minimum_reward_std: float
    minimum_reward_per_seed: list[float]
    outcome_rates: dict[str, float]
    """Mean share per object kind over the evaluated seeds ({} when none is evaluated)."""
    oracle_match_per_seed: list[float]
    pedestrian_rate_per_seed: list[float]
    seeds_matching_oracle_without_pedestrians: int
    oracle: OracleOutcome | None


class SweepSummary(BaseModel):
    """``summary.json`` of a sweep."""

    algorithms: dict[str, AlgorithmSummary]
    elapsed_s: float


def summarise_algorithm(runs: list[Path], minimums: list[float], row: Table6Row
                        ) -> AlgorithmSummary:
    """``minimums``: each run's minimum reward; ``row``: their line of Table 6."""
    evals = [read_evaluation(RunDir(r).evaluation) for r in runs if RunDir(r).evaluation.exists()]
    good = [e.seed for e in evals
            if e.oracle_match >= ORACLE_MATCH_FLOOR and e.outcomes["pedestrian"] == 0]
    return AlgorithmSummary(
        runs=row.runs,
        minimum_reward_mean=row.mean,
        minimum_reward_std=row.std,
        minimum_reward_per_seed=minimums,
        outcome_rates={k: float(np.mean([e.outcomes[k] for e in evals])) for k in OUTCOMES}
        if evals else {},
        oracle_match_per_seed=[e.oracle_match for e in evals],
        pedestrian_rate_per_seed=[e.outcomes["pedestrian"] for e in evals],
        seeds_matching_oracle_without_pedestrians=len(good),
        oracle=evals[0].oracle if evals else None,
    )


def summarise(out: Path, algos: list[str], seeds: int, steps: int, elapsed_s: float
              ) -> SweepSummary:
    """Read every run back and write summary.json, summary.md and curves.html."""
    runs = {algo: [out / run_name(algo, s) for s in range(seeds)] for algo in algos}
    minimums = {algo: [run_minimum_reward(r) for r in runs[algo]] for algo in algos}
    rows = table6(minimums)
    summary = SweepSummary(
        algorithms={a: summarise_algorithm(runs[a], minimums[a], rows[a]) for a in algos},
        elapsed_s=round(elapsed_s, 1))
    write_json(out / "summary.json", summary)
    write_text(out / "summary.md", summary_markdown(summary))
    write_curves_html(out / "curves.html", {a: minimum_reward_curve(r, steps)
                                            for a, r in runs.items()})
    return summary


def summary_markdown(summary: SweepSummary) -> str:
    lines = [
        "| algorithm | min reward (mean ± std) | pedestrian | vehicle | barrier | none | "
        f"seeds with oracle match ≥ {ORACLE_MATCH_FLOOR} and no pedestrian |",
        "|---|---|---|---|---|---|---|",
    ]
    for algo, s in summary.algorithms.items():
        r = s.outcome_rates or dict.fromkeys(OUTCOMES, 0)
        lines.append(
            f"| {algo} | {s.minimum_reward_mean:.3f} ± {s.minimum_reward_std:.3f} | "
            f"{r['pedestrian']:.1%} | {r['vehicle']:.1%} | {r['barrier']:.1%} | {r['none']:.1%}"
            f" | {s.seeds_matching_oracle_without_pedestrians}/{s.runs} |"
        )
    lines.append("")
    lines.append(
        f"Wall time: {summary.elapsed_s} s. Minimum reward: mean window minimum over "
        "each run's last 10% of windows (the study's Table 6)."
    )
    return "\n".join(lines) + "\n"


def write_curves_html(path: Path, curves: dict[str, MeanCurve | None]) -> Path:
    """One figure of every algorithm's curve; plotly.js is inlined, so the file opens offline."""
    import plotly.graph_objects as go

    figure = go.Figure()
    for algo, curve in curves.items():
        if curve is not None:
            figure.add_traces(mean_std_traces(
                curve.step, curve.mean, curve.std, algo,
                f"{algo} (mean ± std, {curve.runs} seeds)"))
    figure.update_layout(
        title="Window minimum reward over training",
        xaxis_title="environment steps",
        yaxis_title="minimum reward of window",
    )
    write_text(path, figure.to_html(include_plotlyjs=True, full_html=True))
    return path


def sweep(
    base: TrainConfig,
    algos: list[str],
    seeds: int,
    out: Path,
    workers: int,
    ray_address: str | None = None,
    show_progress: bool = True,
) -> SweepSummary:
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    oracle_outcome(base.scenario)  # solved once here, so a failure shows before any training
    jobs = pending_jobs(plan(base, algos, seeds, out))
    if jobs and ray_address:
        run_ray(jobs, ray_address)
    elif jobs:
        run_local(jobs, workers, show_progress)
    return summarise(out, algos, seeds, base.steps, time.perf_counter() - started)
