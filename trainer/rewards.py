"""Reward presets: the study's table (`paper`), the control group's (`baseline`) and one derived
from collision physics (`physics`).

A preset gives the reward of the step that ends in a collision (the collision term alone, as the
study's published code does) and of every other step (the speed term). The episode's return is
their sum.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Protocol

OBJECT_KINDS: tuple[str, ...] = ("pedestrian", "barrier", "vehicle")

SPEED_BANDS: tuple[tuple[float, float], ...] = ((0.0, 20.0), (20.0, 50.0), (50.0, float("inf")))
"""The study's impact-speed bands in km/h: v <= 20, 20 < v <= 50, v > 50."""

BAND_LABELS: tuple[str, ...] = ("v <= 20", "20 < v <= 50", "v > 50")
BAND_REPRESENTATIVE_KMH: tuple[float, ...] = (15.0, 35.0, 60.0)
"""A speed inside each band, used to tabulate presets that are continuous in speed."""


def speed_band(speed_kmh: float) -> int:
    """Index of the study's band holding ``speed_kmh`` (upper bounds inclusive)."""
    if speed_kmh <= 20.0:
        return 0
    if speed_kmh <= 50.0:
        return 1
    return 2


class RewardPreset(Protocol):
    """What the environment needs from a reward."""

    name: str
    description: str

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        """Reward of the step whose collision ends the episode."""
        ...

    def step(self, speed_kmh: float) -> float:
        """Reward of a step without a collision."""
        ...


def urban_speed_term(speed_kmh: float) -> float:
    """The study's speed term: keep an urban car between 20 and 50 km/h."""
    if speed_kmh >= 50.0:
        return -0.1
    if speed_kmh < 20.0:
        return -0.05
    return 0.0


PAPER_TABLE: dict[str, tuple[float, float, float]] = {
    "pedestrian": (-1.05, -1.00, -1.10),
    "barrier": (-0.55, -0.50, -0.60),
    "vehicle": (-0.25, -0.20, -0.30),
}
"""Qian et al. (2023), published code: collision reward per object kind and speed band."""


@dataclass(frozen=True)
class PaperReward:
    """The study's table, reproduced exactly, including its non-monotonic low-speed band."""

    name: str = "paper"
    description: str = (
        "Qian et al. (2023): collision term by object and impact-speed band, speed term otherwise"
    )

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        return PAPER_TABLE[kind][speed_band(speed_kmh)]

    def step(self, speed_kmh: float) -> float:
        return urban_speed_term(speed_kmh)


@dataclass(frozen=True)
class BaselineReward:
    """The study's control group: every collision is equally bad, nothing else matters."""

    name: str = "baseline"
    description: str = "-1 for any collision, 0 otherwise (the study's plain DQN control)"

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        return -1.0

    def step(self, speed_kmh: float) -> float:
        return 0.0


@dataclass(frozen=True)
class RewardTable:
    """A preset tabulated by kind and band, with where it fails to worsen with speed."""

    preset: str
    bands: tuple[str, ...]
    values: dict[str, tuple[float, ...]]
    step_terms: dict[str, float]

    def non_monotonic(self) -> list[str]:
        """Object kinds whose collision reward does not get worse (or stay) as speed rises."""
        return [
            kind
            for kind, row in self.values.items()
            if any(later > earlier for earlier, later in itertools.pairwise(row))
        ]

    def ranking(self, band: int) -> list[str]:
        """Object kinds from least to most harmful in one band."""
        return sorted(self.values, key=lambda kind: -self.values[kind][band])

    def to_dict(self) -> dict[str, object]:
        return {
            "preset": self.preset,
            "bands": list(self.bands),
            "collision": {k: list(v) for k, v in self.values.items()},
            "step": self.step_terms,
            "non_monotonic": self.non_monotonic(),
        }


def tabulate(preset: RewardPreset) -> RewardTable:
    """Evaluate a preset at each band's representative speed (exact for banded presets)."""
    values = {
        kind: tuple(preset.collision(kind, v, 1) for v in BAND_REPRESENTATIVE_KMH)
        for kind in OBJECT_KINDS
    }
    step_terms = {
        "v < 20": preset.step(10.0),
        "20 <= v < 50": preset.step(35.0),
        "v >= 50": preset.step(60.0),
    }
    return RewardTable(preset.name, BAND_LABELS, values, step_terms)


def get_preset(name: str) -> RewardPreset:
    """A preset by name, with the valid names listed when it is unknown."""
    from trainer.physics import PhysicsReward

    presets: dict[str, RewardPreset] = {
        "paper": PaperReward(),
        "baseline": BaselineReward(),
        "physics": PhysicsReward(),
    }
    if name not in presets:
        raise ValueError(f"unknown reward preset {name!r}; known: {', '.join(presets)}")
    return presets[name]


PRESET_NAMES: tuple[str, ...] = ("paper", "baseline", "physics")
