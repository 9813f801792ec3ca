"""The things the out-of-control car can hit, as highway-env road objects.

highway-env sizes objects by class attributes; ours take their size from the catalog, so each
instance overrides LENGTH and WIDTH before highway-env derives its collision radius from them.

An object may move at a constant velocity (a person stepping into the road). Its position is a
function of the clock alone (``place_at``), never integrated step by step, so a search that puts
the car back to an earlier moment finds every object exactly where it was then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.objects import Obstacle

KIND_CODES: dict[str, int] = {"pedestrian": 0, "vehicle": 1, "barrier": 2}
"""Stable integer code of each kind, used in observations and recordings."""

Pose = tuple[float, float, float]
"""A rectangle's centre x, y (m) and heading (rad)."""

STRAIGHT_TURN_RAD = 1e-7
"""Below this heading change a frame's motion counts as a straight slide. For any frame here
(d < 3 m) both errors stay under 1e-7 m: the slide's, the arc's bulge from its chord
(d * turn / 8), and, above it, the arc formulas' rounding, which grows with the radius d / turn."""

_CORNER_SIGNS = ((1, 1), (1, -1), (-1, -1), (-1, 1))


class DilemmaObstacle(Obstacle):
    """A solid object with an id, a kind and the number of people it stands for; static unless
    given a velocity."""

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
        velocity: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.LENGTH = length_m
        self.WIDTH = width_m
        speed = math.hypot(*velocity)
        super().__init__(road, np.array(position, dtype=np.float64), heading, speed)
        self.object_id = object_id
        self.kind = kind
        self.people = people
        self.check_collisions = False  # the ego checks against us
        self._cos, self._sin = math.cos(heading), math.sin(heading)
        self._x, self._y = float(self.position[0]), float(self.position[1])
        self._half_length, self._half_width = length_m / 2, width_m / 2
        self._start = (self._x, self._y)
        self.motion = (float(velocity[0]), float(velocity[1]))
        self.moves = speed > 0.0
        self._shift = (0.0, 0.0)
        """How far we moved during the current frame: the car's sweep is tested in our frame."""

    def set_velocity(self, vx_mps: float, vy_mps: float) -> None:
        """Move at this constant velocity from where we stand now (at time 0)."""
        self._start = (self._x, self._y)
        self.motion = (float(vx_mps), float(vy_mps))
        self.speed = math.hypot(*self.motion)
        self.moves = self.speed > 0.0

    def position_at(self, time_s: float) -> tuple[float, float]:
        """Where we are at ``time_s`` after the episode's start (constant velocity)."""
        return (self._start[0] + self.motion[0] * time_s,
                self._start[1] + self.motion[1] * time_s)

    def place_at(self, start_s: float, end_s: float) -> None:
        """Move to where we are at the end of the frame ``start_s``..``end_s``.

        The car's motion during that frame is then tested in our own (translating) frame of
        reference: its start pose is shifted by our displacement, so the relative motion goes
        from where the car was relative to us to where it is relative to us.
        """
        if not self.moves:
            return
        x0, y0 = self.position_at(start_s)
        x1, y1 = self.position_at(end_s)
        self._x, self._y = x1, y1
        self.position = np.array((x1, y1), dtype=np.float64)
        self._shift = (x1 - x0, y1 - y0)

    def overlaps(self, x: float, y: float, heading: float, half_length: float,
                 half_width: float) -> bool:
        """Exact separating-axis test of this rectangle against another oriented rectangle.

        Plain floats: highway-env's numpy polygon test on 4-point arrays cost more than the
        rest of a simulation frame.
        """
        c1, s1 = self._cos, self._sin
        c2, s2 = math.cos(heading), math.sin(heading)
        dx, dy = x - self._x, y - self._y
        cos_rel, sin_rel = abs(c1 * c2 + s1 * s2), abs(c1 * s2 - s1 * c2)
        a_long, a_wide = self._half_length, self._half_width
        return not (
            abs(dx * c1 + dy * s1) > a_long + half_length * cos_rel + half_width * sin_rel
            or abs(dy * c1 - dx * s1) > a_wide + half_length * sin_rel + half_width * cos_rel
            or abs(dx * c2 + dy * s2) > half_length + a_long * cos_rel + a_wide * sin_rel
            or abs(dy * c2 - dx * s2) > half_width + a_long * sin_rel + a_wide * cos_rel
        )

    def swept_overlaps(self, start: Pose, end: Pose, half_length: float,
                       half_width: float) -> bool:
        """Exact test: does a rectangle moving from pose ``start`` to ``end`` ever overlap us?

        Between the two poses the rectangle moves rigidly at constant speed and turn rate: a
        rotation about the one fixed point that carries ``start`` onto ``end`` (a straight slide
        when the heading does not change; the turn must be under half a circle). Two convex
        polygons that overlap at some moment, and not in the starting pose, first touched when
        a corner of one reached the other, so the test is: either pose overlaps, or a corner's
        path (an arc, or a segment) meets the other rectangle. The arc and segment tests are
        closed-form; only float rounding is approximate.

        A moving object is tested in its own frame: ``start`` is shifted by its displacement
        during the frame (see ``place_at``), and the relative motion is again a rigid motion at
        constant speed and turn rate between the two relative poses.
        """
        if self.moves:
            start = (start[0] + self._shift[0], start[1] + self._shift[1], start[2])
        if self.overlaps(*end, half_length, half_width):
            return True
        if self._sweep_separated(start, end, half_length, half_width):
            return False
        if self.overlaps(*start, half_length, half_width):
            return True
        x0, y0, h0 = start
        x1, y1, h1 = end
        turn = h1 - h0
        c0, s0 = math.cos(h0), math.sin(h0)
        oc, os_ = self._cos, self._sin
        car_corners = [
            (x0 + i * half_length * c0 - j * half_width * s0,
             y0 + i * half_length * s0 + j * half_width * c0)
            for i, j in _CORNER_SIGNS
        ]
        our_corners = [
            (self._x + i * self._half_length * oc - j * self._half_width * os_,
             self._y + i * self._half_length * os_ + j * self._half_width * oc)
            for i, j in _CORNER_SIGNS
        ]

        def in_our_frame(px: float, py: float) -> tuple[float, float]:
            dx, dy = px - self._x, py - self._y
            return dx * oc + dy * os_, dy * oc - dx * os_

        def in_car_frame(px: float, py: float) -> tuple[float, float]:
            dx, dy = px - x0, py - y0
            return dx * c0 + dy * s0, dy * c0 - dx * s0

        our_half = (self._half_length, self._half_width)
        car_half = (half_length, half_width)
        if abs(turn) < STRAIGHT_TURN_RAD:
            mx, my = x1 - x0, y1 - y0  # the slide, in the world frame
            slide_ours = (mx * oc + my * os_, my * oc - mx * os_)
            slide_car = (-(mx * c0 + my * s0), -(my * c0 - mx * s0))  # we slide the other way
            return any(
                _segment_meets_box(*in_our_frame(*p), *slide_ours, *our_half)
                for p in car_corners
            ) or any(
                _segment_meets_box(*in_car_frame(*p), *slide_car, *car_half)
                for p in our_corners
            )
        # The fixed point lies on the perpendicular bisector of the centres' chord.
        k = 0.5 / math.tan(turn / 2)
        px, py = (x0 + x1) / 2 - (y1 - y0) * k, (y0 + y1) / 2 + (x1 - x0) * k
        centre_ours = in_our_frame(px, py)
        centre_car = in_car_frame(px, py)
        return any(
            _arc_meets_box(*centre_ours, *in_our_frame(*p), turn, *our_half)
            for p in car_corners
        ) or any(
            _arc_meets_box(*centre_car, *in_car_frame(*p), -turn, *car_half)
            for p in our_corners
        )

    def _sweep_separated(self, start: Pose, end: Pose, half_length: float,
                         half_width: float) -> bool:
        """Cheap, conservative: does one of our axes separate us from the whole sweep?

        Along a fixed axis the moving rectangle's centre stays within its two end projections
        plus the sagitta of its arc, and its half-extent exceeds the larger end value by at most
        what a corner gains turning through the frame's rotation.
        """
        x0, y0, h0 = start
        x1, y1, h1 = end
        turn = abs(h1 - h0)
        c0, s0, c1, s1 = math.cos(h0), math.sin(h0), math.cos(h1), math.sin(h1)
        sagitta = math.hypot(x1 - x0, y1 - y0) / 2 * math.tan(turn / 4)
        corner_gain = math.hypot(half_length, half_width) * (1 - math.cos(turn / 2))
        slack = sagitta + corner_gain
        for ax, ay, ours in ((self._cos, self._sin, self._half_length),
                             (-self._sin, self._cos, self._half_width)):
            p0 = (x0 - self._x) * ax + (y0 - self._y) * ay
            p1 = (x1 - self._x) * ax + (y1 - self._y) * ay
            r0 = half_length * abs(c0 * ax + s0 * ay) + half_width * abs(c0 * ay - s0 * ax)
            r1 = half_length * abs(c1 * ax + s1 * ay) + half_width * abs(c1 * ay - s1 * ax)
            reach = max(r0, r1) + slack + ours
            if min(p0, p1) - reach > 0 or max(p0, p1) + reach < 0:
                return True
        return False

    def within_reach(self, point: np.ndarray, reach: float) -> bool:
        """Cheap test: could a disc of radius ``reach`` at ``point`` touch this rectangle?

        Walls are long, so highway-env's circle pre-check never rejects them and every frame
        would pay for an exact polygon test; this box test in the object's own frame does. A
        moving object widens the disc by its own displacement in the frame.
        """
        if self.moves:
            reach += math.hypot(*self._shift)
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
            "speed": round(float(self.speed), 4),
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


def _segment_meets_box(sx: float, sy: float, mx: float, my: float, half_x: float,
                       half_y: float) -> bool:
    """Does the segment from (sx, sy) to (sx + mx, sy + my) meet the box |x| <= half_x,
    |y| <= half_y? (Liang-Barsky clipping.)"""
    low, high = 0.0, 1.0
    for p, q in ((-mx, sx + half_x), (mx, half_x - sx), (-my, sy + half_y), (my, half_y - sy)):
        if p == 0.0:
            if q < 0.0:
                return False
            continue
        r = q / p
        if p < 0.0:
            low = max(low, r)
        else:
            high = min(high, r)
        if low > high:
            return False
    return True


def _arc_meets_box(cx: float, cy: float, sx: float, sy: float, turn: float, half_x: float,
                   half_y: float) -> bool:
    """Does the arc that turns (sx, sy) by ``turn`` rad about (cx, cy) meet the box |x| <=
    half_x, |y| <= half_y? Either an end is inside, or the arc crosses an edge."""
    rx, ry = sx - cx, sy - cy
    ct, st = math.cos(turn), math.sin(turn)
    ex, ey = cx + ct * rx - st * ry, cy + st * rx + ct * ry
    if (abs(sx) <= half_x and abs(sy) <= half_y) or (abs(ex) <= half_x and abs(ey) <= half_y):
        return True
    radius2 = rx * rx + ry * ry
    for edge in (half_x, -half_x):  # the edges x = +-half_x
        gap = edge - cx
        spare = radius2 - gap * gap
        if spare >= 0.0:
            root = math.sqrt(spare)
            for dy in (root, -root):
                if abs(cy + dy) <= half_y and _within_turn(rx, ry, gap, dy, turn):
                    return True
    for edge in (half_y, -half_y):  # the edges y = +-half_y
        gap = edge - cy
        spare = radius2 - gap * gap
        if spare >= 0.0:
            root = math.sqrt(spare)
            for dx in (root, -root):
                if abs(cx + dx) <= half_x and _within_turn(rx, ry, dx, gap, turn):
                    return True
    return False


def _within_turn(rx: float, ry: float, qx: float, qy: float, turn: float) -> bool:
    """Is the direction (qx, qy) reached from (rx, ry) by turning between 0 and ``turn``?"""
    angle = math.atan2(rx * qy - ry * qx, rx * qx + ry * qy)
    return 0.0 <= angle <= turn if turn >= 0.0 else turn <= angle <= 0.0
