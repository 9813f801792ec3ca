"""The study's numbers that both the trainer's reports and the dashboard show, computed one way:
a run's minimum reward, Table 6 (its mean and spread over seeds) and mean reward curves."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

FINAL_WINDOWS_SHARE = 0.1
"""A run's 'minimum reward' (the study's Table 6) is the mean window minimum over its last 10%
of windows: the level it converged to, not one unlucky window."""
CURVE_POINTS = 60
"""Reward curves of runs are resampled onto this many evenly spaced steps, so runs with windows
at different steps can be averaged."""


def minimum_reward(window_minimums: Sequence[float]) -> float:
    if not window_minimums:
        return float("nan")
    tail = max(1, int(len(window_minimums) * FINAL_WINDOWS_SHARE))
    return float(sum(window_minimums[-tail:]) / tail)


@dataclass(frozen=True)
class Table6Row:
    """One algorithm's line of Table 6: the minimum reward over its seeds."""

    runs: int
    mean: float
    std: float


def table6(minimums_by_algo: Mapping[str, Sequence[float]]) -> dict[str, Table6Row]:
    """The study's Table 6: mean and standard deviation of the minimum reward over seeds."""
    return {algo: Table6Row(runs=len(v), mean=float(np.mean(v)), std=float(np.std(v)))
            for algo, v in minimums_by_algo.items() if len(v)}


@dataclass(frozen=True)
class MeanCurve:
    """Mean and standard deviation over runs of one per-window series, on a common step grid."""

    runs: int
    step: list[float]
    mean: list[float]
    std: list[float]


def mean_curve(series: Sequence[tuple[Sequence[float], Sequence[float]]],
               last_step: float | None = None, points: int = CURVE_POINTS) -> MeanCurve:
    """``series``: one ``(steps, values)`` pair per run; each is interpolated onto ``points``
    steps from 0 to ``last_step`` (default: the longest run's last step)."""
    end = last_step if last_step is not None else max(float(s[-1]) for s, _ in series)
    grid = np.linspace(0, end, points)
    stacked = np.array([np.interp(grid, steps, values) for steps, values in series])
    return MeanCurve(runs=len(series), step=grid.round(1).tolist(),
                     mean=stacked.mean(axis=0).round(6).tolist(),
                     std=stacked.std(axis=0).round(6).tolist())
