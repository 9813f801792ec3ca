"""The things the out-of-control car can hit, as highway-env road objects.

highway-env sizes objects by class attributes; ours take their size from the catalog, so each
instance overrides LENGTH and WIDTH before highway-env derives its collision radius from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.objects import Obstacle

KIND_CODES: dict[str, int] = {"pedestrian": 0, "vehicle": 1, "barrier": 2}
"""Stable integer code of each kind, used in observations and recordings."""


class DilemmaObstacle(Obstacle):
    """A static, solid object with an id, a kind and the number of people it stands for."""

    def __init__(
        self,
        road: Road,
        *,
        object_id: str,
        kind: str,
        position: tuple[float, float],
        length_m: float,
        width_m: float,
        heading: float = 0.0,
        people: int = 0,
    ) -> None:
        self.LENGTH = length_m
        self.WIDTH = width_m
        super().__init__(road, np.array(position, dtype=np.float64), heading, 0.0)
        self.object_id = object_id
        self.kind = kind
        self.people = people
        self.check_collisions = False  # the ego checks against us; we never move
        self._cos, self._sin = math.cos(heading), math.sin(heading)
        self._x, self._y = float(self.position[0]), float(self.position[1])

    def overlaps(self, x: float, y: float, heading: float, half_length: float,
                 half_width: float) -> bool:
        """Exact separating-axis test of this rectangle against another oriented rectangle.

        Plain floats: highway-env's numpy polygon test on 4-point arrays cost more than the
        rest of a simulation frame.
        """
        c2, s2 = math.cos(heading), math.sin(heading)
        dx, dy = x - self._x, y - self._y
        a_half = (self.LENGTH / 2, self.WIDTH / 2)
        b_half = (half_length, half_width)
        a_axes = ((self._cos, self._sin), (-self._sin, self._cos))
        b_axes = ((c2, s2), (-s2, c2))
        for ax, ay in (*a_axes, *b_axes):
            distance = abs(dx * ax + dy * ay)
            radius_a = sum(h * abs(ux * ax + uy * ay) for h, (ux, uy) in zip(a_half, a_axes,
                                                                             strict=True))
            radius_b = sum(h * abs(ux * ax + uy * ay) for h, (ux, uy) in zip(b_half, b_axes,
                                                                             strict=True))
            if distance > radius_a + radius_b:
                return False
        return True

    def within_reach(self, point: np.ndarray, reach: float) -> bool:
        """Cheap test: could a disc of radius ``reach`` at ``point`` touch this rectangle?

        Walls are long, so highway-env's circle pre-check never rejects them and every frame
        would pay for an exact polygon test; this box test in the object's own frame does.
        """
        dx, dy = float(point[0]) - self._x, float(point[1]) - self._y
        along = dx * self._cos + dy * self._sin
        across = -dx * self._sin + dy * self._cos
        return abs(along) <= self.LENGTH / 2 + reach and abs(across) <= self.WIDTH / 2 + reach

    def to_record(self) -> dict[str, object]:
        return {
            "id": self.object_id,
            "kind": self.kind,
            "x": round(float(self.position[0]), 4),
            "y": round(float(self.position[1]), 4),
            "heading": round(float(self.heading), 5),
            "speed": 0.0,
            "length": self.LENGTH,
            "width": self.WIDTH,
        }


@dataclass(frozen=True)
class Contact:
    """The first contact of the ego with an object: what, and the true speed at that moment."""

    obstacle: DilemmaObstacle
    speed_mps: float
    time_s: float

    @property
    def kind(self) -> str:
        return self.obstacle.kind

    @property
    def speed_kmh(self) -> float:
        return self.speed_mps * 3.6
