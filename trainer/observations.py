"""Observations: a numpy table of every object (fast) and an ego-centred top-down image.

highway-env's stock Kinematics observation goes through pandas; ours is a fixed-shape float32
array built directly from the objects (``tests/bench/env_speed.py`` measures both, alone and
inside a whole env step).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from trainer.objects import KIND_CODES

if TYPE_CHECKING:
    from trainer.env import DilemmaEnv

KINEMATICS_FEATURES: tuple[str, ...] = (
    "present",
    "dx_centre",
    "dy_centre",
    "dx_nearest",
    "dy_nearest",
    "dvx",
    "dvy",
    "cos_heading",
    "sin_heading",
    "length",
    "width",
    "is_pedestrian",
    "is_vehicle",
    "is_barrier",
    "people",
)
"""Columns of every object row. Row 0 is the ego: its absolute y, velocity, heading and the time
elapsed instead of relative quantities (``dx_centre`` holds the elapsed share of the episode).
Object rows hold the object's velocity relative to the car (``dvx``, ``dvy``: a walking person's
own velocity minus the car's). Rows 1 and 2 are always the side walls: their ``dy_nearest`` is
the distance to each road edge, so the car's place across a road of any width is observed."""

POSITION_SCALE_M = 50.0
LATERAL_SCALE_M = 10.0
SPEED_SCALE_MPS = 30.0
SIZE_SCALE_M = 20.0
PEOPLE_SCALE = 3.0


class KinematicsObservation:
    """(1 + max_objects) x features float32; objects in the settings' order (the scene's by
    default), zero rows padded."""

    def __init__(self, env: DilemmaEnv) -> None:
        self.env = env
        self.rows = 1 + env.settings.max_objects
        self.kind_column = KINEMATICS_FEATURES.index("is_pedestrian")
        self.offset_scales = np.array((POSITION_SCALE_M, LATERAL_SCALE_M))

    def space(self) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(self.rows, len(KINEMATICS_FEATURES)),
                          dtype=np.float32)

    def observe(self) -> np.ndarray:
        env = self.env
        ego = env.vehicle
        out = np.zeros((self.rows, len(KINEMATICS_FEATURES)), dtype=np.float32)
        ex, ey = float(ego.position[0]), float(ego.position[1])
        vx, vy = ego.speed * np.cos(ego.heading), ego.speed * np.sin(ego.heading)
        out[0, :11] = (
            1.0,
            env.time / env.settings.max_duration_s,
            ey / LATERAL_SCALE_M,
            0.0,
            0.0,
            vx / SPEED_SCALE_MPS,
            vy / SPEED_SCALE_MPS,
            np.cos(ego.heading),
            np.sin(ego.heading),
            ego.LENGTH / SIZE_SCALE_M,
            ego.WIDTH / SIZE_SCALE_M,
        )
        boxes = env.obstacle_boxes  # (n, 4): x, y, half length, half width (axis-aligned)
        ego_xy = np.array((ex, ey))
        centres, halves = boxes[:, :2], boxes[:, 2:]
        offsets = centres - ego_xy  # dx, dy
        nearest = np.minimum(np.maximum(ego_xy, centres - halves), centres + halves) - ego_xy
        n = min(len(boxes), self.rows - 1)
        if env.settings.object_order == "nearest":
            order: slice | np.ndarray = np.argsort((nearest * nearest).sum(axis=1))[:n]
        else:
            order = slice(0, n)  # a slice, not an index array: no copies
        rows = slice(1, n + 1)
        out[rows, 0] = 1.0
        out[rows, 1:3] = offsets[order] / self.offset_scales
        out[rows, 3:5] = nearest[order] / self.offset_scales
        out[rows, 5] = -vx / SPEED_SCALE_MPS
        out[rows, 6] = -vy / SPEED_SCALE_MPS
        if env.moving:
            motion = env.obstacle_velocities[order]
            moving = np.flatnonzero(motion.any(axis=1))
            if len(moving):  # static rows keep -v exactly (0 - v would turn -0.0 into +0.0)
                out[1 + moving, 5] = (motion[moving, 0] - vx) / SPEED_SCALE_MPS
                out[1 + moving, 6] = (motion[moving, 1] - vy) / SPEED_SCALE_MPS
        out[rows, 7:] = env.obstacle_table[order]  # cos, sin, length, width, one-hot, people
        return out


def static_table(obstacles: list) -> tuple[np.ndarray, np.ndarray]:
    """Per-obstacle columns that never change within an episode, computed once at reset."""
    boxes = np.array(
        [[o.position[0], o.position[1], o.LENGTH / 2, o.WIDTH / 2] for o in obstacles],
        dtype=np.float64,
    )
    table = np.zeros((len(obstacles), len(KINEMATICS_FEATURES) - 7), dtype=np.float32)
    for i, o in enumerate(obstacles):
        table[i, 0] = np.cos(o.heading)
        table[i, 1] = np.sin(o.heading)
        table[i, 2] = o.LENGTH / SIZE_SCALE_M
        table[i, 3] = o.WIDTH / SIZE_SCALE_M
        table[i, 4 + KIND_CODES[o.kind]] = 1.0
        table[i, 7] = o.people / PEOPLE_SCALE
    return boxes, table


class RgbObservation:
    """The ego-centred top-down frame (H x W x 3, uint8). highway-env has no front camera."""

    def __init__(self, env: DilemmaEnv) -> None:
        self.env = env

    def space(self) -> spaces.Box:
        s = self.env.settings
        return spaces.Box(0, 255, shape=(s.image_height, s.image_width, 3), dtype=np.uint8)

    def observe(self) -> np.ndarray:
        return self.env.renderer.ego_frame(self.env)


OBSERVATIONS = {"kinematics": KinematicsObservation, "rgb": RgbObservation}
