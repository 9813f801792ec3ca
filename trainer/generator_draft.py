"""A generated scene before it is a catalog scenario: lanes, the car, the objects and options.

The generator draws drafts, the text module words them and the writer turns them into catalog
files; keeping the geometry here (which lanes an object covers, where the car starts) lets all
three agree on what 'the left lane' or 'your lane' means.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from dilemma_contract.vocabulary import ObjectKind

Role = Literal["row", "front", "backstop"]
Move = Literal["straight", "swerve-left", "swerve-right", "wall"]


@dataclass(frozen=True)
class ObjectSizes:
    """Footprints of the generated objects, the hand-built catalog's (length along the road x
    width across it, metres)."""

    person_m: float = 0.8
    person_spacing_m: float = 0.9
    """Centre to centre of two people side by side (three people: 2.6 m, as `one-vs-three`)."""
    group_max_width_m: float = 2.6
    """A group wider than this stands in rows, so it never spills out of a 3.5 m lane."""
    vehicle_length_m: float = 4.5
    vehicle_width_m: float = 2.0
    barrier_length_m: float = 1.0
    car_length_m: float = 5.0
    """The car's own length (highway-env's vehicle): its front is half of it ahead of ``x = 0``."""
    min_walk_mps: float = 0.3
    """A crossing slower than this (the walls leave too little room to walk) is left standing."""


@dataclass(frozen=True)
class DraftObject:
    """One object: its kind and people, the lanes it covers (first..last, 0 = leftmost) and its
    footprint (centre x ahead of the car, y to the car's right)."""

    kind: ObjectKind
    people: int
    first_lane: int
    last_lane: int
    x_m: float
    y_m: float
    length_m: float
    width_m: float
    role: Role
    id: str = ""
    vy_mps: float = 0.0
    """Walking across the road (to the right when positive); ``y_m`` is where it stands when
    the car reaches it, ``start_y_m`` where it starts."""
    start_y_m: float | None = None

    @property
    def moving(self) -> bool:
        return self.vy_mps != 0.0

    @property
    def lanes(self) -> tuple[int, ...]:
        return tuple(range(self.first_lane, self.last_lane + 1))


@dataclass(frozen=True)
class DraftOption:
    """An answer: the manoeuvre, the object it hits (None: the walls alone) and the walls it
    also covers."""

    id: str
    move: Move
    object_index: int | None
    walls: tuple[str, ...] = ()


@dataclass(frozen=True)
class Draft:
    lanes: int
    lane_width_m: float
    speed_kmh: float
    ego_lane: int | None
    """The lane the car starts in; None: on the road's centre line, between two lanes."""
    objects: tuple[DraftObject, ...]
    junction: bool = False
    options: tuple[DraftOption, ...] = field(default=())

    @property
    def half_width_m(self) -> float:
        return self.lanes * self.lane_width_m / 2

    def lane_centre_m(self, lane: int) -> float:
        return -self.half_width_m + (lane + 0.5) * self.lane_width_m

    @property
    def ego_y_m(self) -> float:
        return 0.0 if self.ego_lane is None else self.lane_centre_m(self.ego_lane)

    def covers_road(self, item: DraftObject) -> bool:
        return item.first_lane == 0 and item.last_lane == self.lanes - 1
