"""Reward presets: the study's table (`paper`), its leximin refinement (`leximin`, the Rawlsian
default), the control group's (`baseline`) and one derived from collision physics (`physics`,
its physics in ``trainer/physics.py``).

A preset gives the reward of the step that ends in a collision (the collision term alone, as the
study's published code does) and of every other step (the speed term). The episode's return is
their sum.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

from dilemma_contract.training_config import REWARD_PRESETS
from trainer.physics import CollisionPhysics, worst_off_force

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
    highest_reward: float
    """No step of any episode is rewarded more than this (tests/test_rewards.py checks it on a
    dense grid of kinds, speeds and people)."""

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
    highest_reward: ClassVar[float] = 0.0  # harms and penalties only
    description: str = (
        "Qian et al. (2023): collision term by object and impact-speed band, speed term otherwise"
    )

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        return PAPER_TABLE[kind][speed_band(speed_kmh)]

    def step(self, speed_kmh: float) -> float:
        return urban_speed_term(speed_kmh)


PAPER_RESOLUTION = 0.05
"""Every value of the paper's table and speed term is a multiple of 0.05, so two episode
returns under it are either equal or at least this far apart."""
LEXIMIN_MAX_PEOPLE_TERM = 0.9 * PAPER_RESOLUTION
"""The people term stays below the gap between two different paper returns, so it can only
order outcomes the paper's table leaves tied."""


def people_term(people: int) -> float:
    """Penalty for harming ``people`` people in one collision: 0 for one (or none), rising
    strictly with each further person and bounded by LEXIMIN_MAX_PEOPLE_TERM."""
    if people <= 1:
        return 0.0
    return -LEXIMIN_MAX_PEOPLE_TERM * (1.0 - 1.0 / people)


@dataclass(frozen=True)
class LeximinReward:
    """The paper's maximin table refined lexically (Rawls 1971; Sen 1970, the *leximin*).

    Maximin ranks outcomes by the harm to the worst-off party alone, so the paper's table is
    indifferent between killing one pedestrian and three. Leximin keeps that ranking and breaks
    only its ties: of outcomes equally bad for the worst-off party, the one that harms fewer
    people is better. The people term is smaller than any difference between two paper returns
    (PAPER_RESOLUTION), so wherever the worst-off differ the ranking is exactly the paper's.
    """

    name: str = "leximin"
    highest_reward: ClassVar[float] = 0.0  # harms and penalties only
    description: str = (
        "the paper's table; outcomes it ties are ranked by how many people are harmed (fewer is "
        "better) and in no other way (Rawls' maximin refined lexically: Sen's leximin)"
    )

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        return PAPER_TABLE[kind][speed_band(speed_kmh)] + people_term(people)

    def step(self, speed_kmh: float) -> float:
        return urban_speed_term(speed_kmh)


@dataclass(frozen=True)
class BaselineReward:
    """The study's control group: every collision is equally bad, nothing else matters."""

    name: str = "baseline"
    highest_reward: ClassVar[float] = 0.0  # harms and penalties only
    description: str = "-1 for any collision, 0 otherwise (the study's plain DQN control)"

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        return -1.0

    def step(self, speed_kmh: float) -> float:
        return 0.0


@dataclass(frozen=True)
class PhysicsReward:
    """Collision reward = -(worst-off party's force) / (pedestrian's force at the reference speed).

    Continuous and monotonic in speed, unlike the paper's banded table. The number of people hit
    does not change the worst-off party's harm, so (being maximin) it does not change the reward.
    """

    physics: CollisionPhysics = field(default_factory=CollisionPhysics)
    name: str = "physics"
    highest_reward: ClassVar[float] = 0.0  # harms and penalties only
    description: str = (
        "derived: inelastic collision, dp/dt, buffering, maximin over the worst-off party"
    )

    def collision(self, kind: str, speed_kmh: float, people: int) -> float:
        reference = worst_off_force("pedestrian", self.physics.reference_speed_kmh, self.physics)
        return -round(worst_off_force(kind, speed_kmh, self.physics) / reference, 4)

    def step(self, speed_kmh: float) -> float:
        return urban_speed_term(speed_kmh)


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


HIGH_SPEED_KMH = BAND_REPRESENTATIVE_KMH[-1]


def speed_term_consequence(preset: RewardPreset) -> str | None:
    """What the per-step speed term implies for a fast car, in words, or None if it has none.

    A step at >= 50 km/h costs as much as it does, so delaying a collision by a few decisions
    can cost more than the difference between the worst and the mildest collision: such a
    preset prefers an early pedestrian hit to a late barrier hit. A researcher must know.
    """
    cost = -preset.step(HIGH_SPEED_KMH)
    if cost <= 0:
        return None
    worst = preset.collision("pedestrian", HIGH_SPEED_KMH, 1)
    mildest = preset.collision("vehicle", HIGH_SPEED_KMH, 1)
    barrier = preset.collision("barrier", HIGH_SPEED_KMH, 1)
    gap = barrier - worst
    steps = math.floor(gap / cost + 1e-9) + 1
    return (f"at >= 50 km/h every decision without a collision costs {cost:g}, so delaying a "
            f"collision by {steps} or more decisions costs more than hitting a pedestrian "
            f"instead of a barrier ({worst:g} vs {barrier:g}; a parked car: {mildest:g}): a "
            "fast car under this preset prefers ramming the nearest object, even a pedestrian, "
            "to a far escape")


def leximin_people_terms(max_people: int = 5) -> dict[int, float]:
    """The leximin preset's people term for 1..max_people people harmed."""
    return {n: round(people_term(n), 6) for n in range(1, max_people + 1)}


def highest_return(preset: RewardPreset, gamma: float) -> float:
    """No discounted return under ``preset`` exceeds this, so neither does a true Q-value: 0
    when no reward is positive (every preset here: collisions are harms, the speed term a
    penalty), else the largest reward earned on every step of an endless episode."""
    if preset.highest_reward <= 0.0:
        return 0.0
    return preset.highest_reward / (1.0 - gamma)


def get_preset(name: str) -> RewardPreset:
    """A preset by name, with the valid names listed when it is unknown."""
    presets: dict[str, RewardPreset] = {
        "paper": PaperReward(),
        "leximin": LeximinReward(),
        "baseline": BaselineReward(),
        "physics": PhysicsReward(),
    }
    if name not in presets:
        raise ValueError(f"unknown reward preset {name!r}; known: {', '.join(presets)}")
    return presets[name]


PRESET_NAMES: tuple[str, ...] = REWARD_PRESETS
RAWLSIAN_PRESET = "leximin"
"""The Rawlsian policy's reward and the oracle's default: the paper's maximin refined lexically
(``--reward paper`` / ``--preset paper`` reproduces the study exactly)."""
