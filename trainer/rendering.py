"""Top-down pictures of a scene: the image observation and the survey's scene picture.

highway-env's stock renderer colours every obstacle alike and ignores ``.color``; we draw the road
with highway-env's lane graphics and each object in its kind's colour (the study's ``PALETTE``,
shared with the 3D replays and the pages), never smaller than a few pixels, so a pedestrian is
visible even in a small frame.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

from typing import TYPE_CHECKING

import numpy as np
import pygame
from highway_env.road.graphics import LaneGraphics, WorldSurface

from dilemma_contract.files import write_atomic
from dilemma_contract.vocabulary import PALETTE, WALL_IDS

if TYPE_CHECKING:
    from trainer.env import DilemmaEnv
    from trainer.objects import DilemmaObstacle

PICTURE_MARKER_PX = 12
"""Smallest drawn size of an object in the survey's picture, so a respondent sees everything."""


class SceneRenderer:
    """Draws an environment's current state onto an offscreen highway-env world surface."""

    def __init__(self, width: int, height: int, pixels_per_metre: float,
                 centering: tuple[float, float], min_marker_px: int) -> None:
        self.surface = WorldSurface((width, height), 0, pygame.Surface((width, height)))
        self.surface.scaling = pixels_per_metre
        self.surface.centering_position = list(centering)
        self.min_marker_px = min_marker_px

    def _draw_box(self, centre: np.ndarray, heading: float, length: float, width: float,
                  colour: tuple[int, int, int], outline: bool = True) -> None:
        s = self.surface
        c, si = np.cos(heading), np.sin(heading)
        half_l = max(length / 2, self.min_marker_px / 2 / s.scaling)
        half_w = max(width / 2, self.min_marker_px / 2 / s.scaling)
        corners = np.array([[-half_l, -half_w], [-half_l, half_w], [half_l, half_w],
                            [half_l, -half_w]])
        rotated = corners @ np.array([[c, si], [-si, c]]) + centre
        points = [s.pos2pix(float(x), float(y)) for x, y in rotated]
        pygame.draw.polygon(s, colour, points)
        if outline and s.scaling * min(length, width) >= 4:
            pygame.draw.polygon(s, PALETTE["outline"], points, 1)

    def _draw_obstacle(self, o: DilemmaObstacle) -> None:
        if o.kind == "pedestrian":
            radius = max(self.min_marker_px / 2, self.surface.pix(max(o.LENGTH, o.WIDTH)) / 2)
            if o.WIDTH > 1.5 * o.LENGTH:  # a group: one dot per person along its width
                for k in range(o.people):
                    y = o.position[1] - o.WIDTH / 2 + (k + 0.5) * o.WIDTH / o.people
                    px = self.surface.pos2pix(float(o.position[0]), float(y))
                    pygame.draw.circle(self.surface, PALETTE["pedestrian"], px,
                                       max(self.min_marker_px / 2, self.surface.pix(0.4)))
                return
            pygame.draw.circle(self.surface, PALETTE["pedestrian"],
                               self.surface.pos2pix(*map(float, o.position)), radius)
            return
        colour = PALETTE["wall" if o.object_id in WALL_IDS else o.kind]
        self._draw_box(o.position, o.heading, o.LENGTH, o.WIDTH, colour)

    def draw(self, env: DilemmaEnv, centre: np.ndarray) -> np.ndarray:
        """Draw the scene with ``centre`` at the surface's centering position; H x W x 3 uint8."""
        s = self.surface
        s.move_display_window_to(centre)
        s.fill(PALETTE["pavement"])
        lanes = [lane for ends in env.road.network.graph.values() for group in ends.values()
                 for lane in group]
        for lane in lanes:
            self._draw_box((lane.start + lane.end) / 2, lane.heading, lane.length, lane.width,
                           PALETTE["road"], outline=False)
        for lane in lanes:
            LaneGraphics.display(lane, s)
        for o in env.obstacles:
            self._draw_obstacle(o)
        ego = env.vehicle
        self._draw_box(ego.position, ego.heading, ego.LENGTH, ego.WIDTH, PALETTE["ego"])
        return np.ascontiguousarray(np.moveaxis(pygame.surfarray.array3d(s), 0, 1))

    def ego_frame(self, env: DilemmaEnv) -> np.ndarray:
        return self.draw(env, env.vehicle.position)


def scene_picture(env: DilemmaEnv, width: int, height: int) -> np.ndarray:
    """A fixed camera on the whole dilemma (the start and every object), for the survey."""
    xs = [env.vehicle.position[0]] + [o.position[0] for o in env.obstacles
                                      if o.object_id not in WALL_IDS]
    span = max(xs) - min(xs) + 16.0
    scaling = min(width / span, height / (2 * env.scenario.road.half_width_m + 8.0))
    renderer = SceneRenderer(width, height, scaling, (0.5, 0.5), min_marker_px=PICTURE_MARKER_PX)
    centre = np.array([(max(xs) + min(xs)) / 2, 0.0])
    return renderer.draw(env, centre)


def save_png(image: np.ndarray, path: str | os.PathLike[str]) -> None:
    """Write an H x W x 3 uint8 image as PNG."""
    surface = pygame.surfarray.make_surface(np.moveaxis(image, 0, 1))
    write_atomic(Path(path), lambda handle: pygame.image.save(surface, handle, "picture.png"))
