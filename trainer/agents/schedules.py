"""Exploration and learning-rate schedules."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EpsilonSchedule:
    """epsilon-greedy rate: linear in steps, or the study's per-episode multiplicative decay."""

    kind: str
    start: float
    final: float
    steps: int
    decay: float

    def value(self, step: int, episode: int) -> float:
        if self.kind == "episode":
            return max(self.final, self.start * self.decay**episode)
        fraction = min(1.0, step / self.steps)
        return self.start + fraction * (self.final - self.start)


def linear_anneal(start: float, final: float, progress: float) -> float:
    """Value ``progress`` (0..1) of the way from start to final; lr annealing keeps a converged
    policy from regressing mid-training (seen without it on this simulator)."""
    return start + min(1.0, max(0.0, progress)) * (final - start)
