"""The oracle's breadth-first search, one whole frontier at a time, in numpy.

``oracle.solve`` used to put one env back to each search state and step it (60 us a state,
262 s on a wide road whose frontier grows to 10^5 poses). This module advances every pose of a
frontier at once with the very arithmetic highway-env's ``Vehicle.step`` does (the same float
operations in the same order, so every pose is bit-for-bit the env's), and asks the objects'
own exact contact tests only about the poses a cheap vectorised box test cannot rule out.

Why that is the same search (see also ``oracle``'s docstring):
- speed, clock and every step's reward depend on time alone (the throttle is stuck), so they
  are one scalar per frame, shared by the whole frontier;
- the vectorised box test is ``DilemmaObstacle.within_reach`` with a margin of ``PREFILTER_SLACK_M``
  added, so it only ever lets *more* poses through to the exact tests, which are the env's own;
- contacts are taken in the road's object order, the first one wins, as in ``Road.step``;
- duplicates on the grid keep their first occurrence in (state, action) order, as the dict of
  the one-state-at-a-time search did, and terminal outcomes are scanned in that order too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from trainer.objects import DilemmaObstacle

PREFILTER_SLACK_M = 1e-6
"""Margin of the vectorised reach test over the exact one: floats rounded differently by numpy
and ``math`` (hypot) can never drop a pose the exact test would have examined."""

KEY_OFFSET = 1 << 20
"""Grid indices are packed three to an int64, 21 bits each (cells of +-10^6)."""

KEY_BITS = 21


@dataclass(frozen=True)
class Terminal:
    """A group of (state, action) pairs that end the same way at the same depth and frame."""

    depth: int
    first: int
    """Index of the group's first (state, action) pair in search order."""
    obstacle: DilemmaObstacle | None
    speed_mps: float | None


@dataclass
class Layer:
    """The kept poses after a depth and, for each, its parent and action (for replay)."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    parent: np.ndarray
    action: np.ndarray


@dataclass
class Expansion:
    """What one depth's expansion produced: terminal groups, survivors, the count expanded."""

    terminals: list[Terminal] = field(default_factory=list)
    survivors: np.ndarray | None = None
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    heading: np.ndarray | None = None


@dataclass(frozen=True)
class Kinematics:
    """The ego's constants and the speed schedule, as highway-env integrates them."""

    half_length: float
    half_width: float
    half_diagonal: float
    length: float
    betas: tuple[float, ...]
    throttle_mps2: float
    max_speed: float
    min_speed: float
    dt: float

    def next_speed(self, speed: float) -> float:
        """``Vehicle.clip_actions`` then ``speed += acceleration * dt``."""
        acceleration = float(self.throttle_mps2)
        if speed > self.max_speed:
            acceleration = min(acceleration, 1.0 * (self.max_speed - speed))
        elif speed < self.min_speed:
            acceleration = max(acceleration, 1.0 * (self.min_speed - speed))
        return speed + acceleration * self.dt

    def heading_gain(self, speed: float, beta: float) -> float:
        """``speed * sin(beta) / (LENGTH / 2) * dt``, exactly as ``Vehicle.step`` writes it."""
        return speed * np.sin(beta) / (self.length / 2) * self.dt


def steering_betas(steering: np.ndarray) -> tuple[float, ...]:
    """The slip angle of each action, computed as ``Vehicle.step`` does."""
    return tuple(np.arctan(1 / 2 * np.tan(float(delta))) for delta in steering)


def grid_keys(x: np.ndarray, y: np.ndarray, heading: np.ndarray, position_m: float,
              heading_rad: float) -> np.ndarray:
    """One int64 per pose: its grid cell (``round`` halves to even, as ``np.rint`` does)."""
    ix = np.rint(x / position_m).astype(np.int64) + KEY_OFFSET
    iy = np.rint(y / position_m).astype(np.int64) + KEY_OFFSET
    ih = np.rint(heading / heading_rad).astype(np.int64) + KEY_OFFSET
    return (ix << (2 * KEY_BITS)) | (iy << KEY_BITS) | ih


def first_of_each_cell(keys: np.ndarray) -> np.ndarray:
    """Indices of the first pose in each cell, in the order those first poses came."""
    _, first = np.unique(keys, return_index=True)
    return np.sort(first)


def _surely_apart(obstacle: DilemmaObstacle, kin: Kinematics, x0: np.ndarray, y0: np.ndarray,
                  h0: np.ndarray, x1: np.ndarray, y1: np.ndarray,
                  h1: np.ndarray) -> np.ndarray:
    """``DilemmaObstacle._sweep_separated`` for many sweeps at once, by a margin.

    Where it says True, the exact test would also have found one of our axes separating the
    whole sweep (the margin ``PREFILTER_SLACK_M`` absorbs any rounding difference), and the
    sweep's end pose, which that bound contains, cannot overlap either: no contact.
    """
    if obstacle.moves:
        x0, y0 = x0 + obstacle._shift[0], y0 + obstacle._shift[1]
    turn = np.abs(h1 - h0)
    c0, s0, c1, s1 = np.cos(h0), np.sin(h0), np.cos(h1), np.sin(h1)
    sagitta = np.hypot(x1 - x0, y1 - y0) / 2 * np.tan(turn / 4)
    corner_gain = math.hypot(kin.half_length, kin.half_width) * (1 - np.cos(turn / 2))
    slack = sagitta + corner_gain + PREFILTER_SLACK_M
    apart = np.zeros(len(x0), dtype=bool)
    for ax, ay, ours in ((obstacle._cos, obstacle._sin, obstacle._half_length),
                         (-obstacle._sin, obstacle._cos, obstacle._half_width)):
        p0 = (x0 - obstacle._x) * ax + (y0 - obstacle._y) * ay
        p1 = (x1 - obstacle._x) * ax + (y1 - obstacle._y) * ay
        r0 = (kin.half_length * np.abs(c0 * ax + s0 * ay)
              + kin.half_width * np.abs(c0 * ay - s0 * ax))
        r1 = (kin.half_length * np.abs(c1 * ax + s1 * ay)
              + kin.half_width * np.abs(c1 * ay - s1 * ax))
        reach = np.maximum(r0, r1) + slack + ours
        apart |= (np.minimum(p0, p1) - reach > 0) | (np.maximum(p0, p1) + reach < 0)
    return apart


def _surely_overlapping(obstacle: DilemmaObstacle, kin: Kinematics, x1: np.ndarray,
                        y1: np.ndarray, h1: np.ndarray) -> np.ndarray:
    """``DilemmaObstacle.overlaps`` of the end poses, by a margin: where True, the exact test
    (the first thing ``swept_overlaps`` asks) says so too."""
    c1, s1 = obstacle._cos, obstacle._sin
    c2, s2 = np.cos(h1), np.sin(h1)
    dx, dy = x1 - obstacle._x, y1 - obstacle._y
    cos_rel, sin_rel = np.abs(c1 * c2 + s1 * s2), np.abs(c1 * s2 - s1 * c2)
    a_long, a_wide = obstacle._half_length, obstacle._half_width
    hl, hw, m = kin.half_length, kin.half_width, PREFILTER_SLACK_M
    return (
        (np.abs(dx * c1 + dy * s1) < a_long + hl * cos_rel + hw * sin_rel - m)
        & (np.abs(dy * c1 - dx * s1) < a_wide + hl * sin_rel + hw * cos_rel - m)
        & (np.abs(dx * c2 + dy * s2) < hl + a_long * cos_rel + a_wide * sin_rel - m)
        & (np.abs(dy * c2 - dx * s2) < hw + a_long * sin_rel + a_wide * cos_rel - m)
    )


def _contacts(obstacles: list[DilemmaObstacle], kin: Kinematics, alive: np.ndarray,
              x0: np.ndarray, y0: np.ndarray, h0: np.ndarray, x1: np.ndarray, y1: np.ndarray,
              h1: np.ndarray, hit: np.ndarray) -> None:
    """Mark in ``hit`` the first obstacle each alive pose touched during this frame."""
    moved = np.hypot(x1 - x0, y1 - y0)
    reach = kin.half_diagonal + moved + PREFILTER_SLACK_M
    for index, obstacle in enumerate(obstacles):
        extra = math.hypot(*obstacle._shift) if obstacle.moves else 0.0
        dx, dy = x1 - obstacle._x, y1 - obstacle._y
        along = dx * obstacle._cos + dy * obstacle._sin
        across = -dx * obstacle._sin + dy * obstacle._cos
        rows = np.flatnonzero(alive & (hit < 0)
                              & (np.abs(along) <= obstacle.LENGTH / 2 + reach + extra)
                              & (np.abs(across) <= obstacle.WIDTH / 2 + reach + extra))
        if not len(rows):
            continue
        surely = _surely_overlapping(obstacle, kin, x1[rows], y1[rows], h1[rows])
        hit[rows[surely]] = index
        rows = rows[~surely]
        rows = rows[~_surely_apart(obstacle, kin, x0[rows], y0[rows], h0[rows], x1[rows],
                                   y1[rows], h1[rows])]
        for i in rows:
            start = (float(x0[i]), float(y0[i]), float(h0[i]))
            end = (float(x1[i]), float(y1[i]), float(h1[i]))
            exact_reach = kin.half_diagonal + math.hypot(end[0] - start[0], end[1] - start[1])
            if not obstacle.within_reach(np.array(end[:2]), exact_reach):
                continue
            if obstacle.swept_overlaps(start, end, kin.half_length, kin.half_width):
                hit[i] = index


def expand(layer: Layer, depth: int, speed: float, clock_s: float, frames: int,
           kin: Kinematics, obstacles: list[DilemmaObstacle]) -> tuple[Expansion, float, float]:
    """Advance every pose of ``layer`` by each action for one decision (``frames`` frames).

    Returns the expansion and the speed and clock after it. Element ``3 * i + a`` is pose ``i``
    under action ``a``, the order the one-state-at-a-time search visited them in.
    """
    actions = len(kin.betas)
    x = np.repeat(layer.x, actions)
    y = np.repeat(layer.y, actions)
    heading = np.repeat(layer.heading, actions)
    action = np.tile(np.arange(actions), len(layer.x))
    beta = np.asarray(kin.betas, dtype=np.float64)[action]
    hit = np.full(len(x), -1, dtype=np.int64)
    hit_frame_speed = np.zeros(len(x))
    result = Expansion()
    for _ in range(frames):
        alive = hit < 0
        gains = np.asarray([kin.heading_gain(speed, b) for b in kin.betas])[action]
        nx = x + speed * np.cos(heading + beta) * kin.dt
        ny = y + speed * np.sin(heading + beta) * kin.dt
        nh = heading + gains
        end_s = clock_s + kin.dt
        for obstacle in obstacles:
            obstacle.place_at(clock_s, end_s)
        before = hit.copy()
        _contacts(obstacles, kin, alive, x, y, heading, nx, ny, nh, hit)
        speed = kin.next_speed(speed)
        clock_s = end_s
        fresh = (before < 0) & (hit >= 0)
        hit_frame_speed[fresh] = speed
        x = np.where(alive, nx, x)
        y = np.where(alive, ny, y)
        heading = np.where(alive, nh, heading)
        if not (hit < 0).any():
            break
    hit_rows = np.flatnonzero(hit >= 0)
    if len(hit_rows):
        groups: dict[tuple[int, float], int] = {}
        for i in hit_rows:  # ascending: the first of each group is its first in search order
            groups.setdefault((int(hit[i]), float(hit_frame_speed[i])), int(i))
        result.terminals = sorted(
            (Terminal(depth, first, obstacles[obj], frame_speed)
             for (obj, frame_speed), first in groups.items()),
            key=lambda t: t.first,
        )
    result.survivors = np.flatnonzero(hit < 0)
    result.x, result.y, result.heading = x, y, heading
    return result, speed, clock_s
