"""Top-down pictures of a scene: the image observation and the survey's scene picture.

highway-env's stock renderer colours every obstacle alike and ignores ``.color``; we draw the road
with highway-env's lane graphics and each object in its kind's colour (the study's ``PALETTE``,
shared with the 3D replays and the pages), never smaller than a few pixels, so a pedestrian is
visible even in a small frame. The survey's picture (``PictureRenderer``) crops to the dilemma and
adds the marks a reader needs: the car outlined with an arrow and its speed, people counted.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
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

PHONE_WIDTH_PX = 390
"""The narrowest screen the survey's picture is read on (CSS pixels; it is shown full width)."""
PICTURE_PERSON_PHONE_PX = 14
"""Smallest diameter of a person in the survey's picture, in pixels of that phone."""
PICTURE_MARKER_PHONE_PX = 8
"""Smallest drawn size of any other object in the picture, in pixels of that phone."""
PICTURE_FONT_PHONE_SIZE = 20
"""pygame font size of the picture's speed and people count on that phone (20: ~13 px tall)."""
PICTURE_ARROW_PHONE_PX = 36
"""Length of the arrow ahead of the car, in pixels of that phone."""
PICTURE_LABEL_PHONE_PX = 14
"""Room kept past a group for its people count ("x3"), per character, on that phone."""
PICTURE_MARGIN_BEHIND_M = 1.0
PICTURE_MARGIN_AHEAD_M = 1.5
PICTURE_VERGE_M = 0.75
"""The picture's crop: this much behind the car, past the farthest object, outside the walls."""
PICTURE_JUNCTION_VERGE_M = 1.5
"""The verge where a crossing road is in the crop: enough of both side roads to see a crossroads."""


class SceneRenderer:
    """Draws an environment's current state onto an offscreen highway-env world surface."""

    def __init__(self, width: int, height: int, pixels_per_metre: float,
                 centering: tuple[float, float], min_marker_px: int) -> None:
        self.surface = WorldSurface((width, height), 0, pygame.Surface((width, height)))
        self.surface.scaling = pixels_per_metre
        self.surface.centering_position = list(centering)
        self.min_marker_px = min_marker_px

    def _box_points(self, centre: np.ndarray, heading: float, length: float,
                    width: float) -> list[tuple[int, int]]:
        s = self.surface
        c, si = np.cos(heading), np.sin(heading)
        half_l = max(length / 2, self.min_marker_px / 2 / s.scaling)
        half_w = max(width / 2, self.min_marker_px / 2 / s.scaling)
        corners = np.array([[-half_l, -half_w], [-half_l, half_w], [half_l, half_w],
                            [half_l, -half_w]])
        rotated = corners @ np.array([[c, si], [-si, c]]) + centre
        return [s.pos2pix(float(x), float(y)) for x, y in rotated]

    def _draw_box(self, centre: np.ndarray, heading: float, length: float, width: float,
                  colour: tuple[int, int, int], outline: bool = True) -> None:
        s = self.surface
        points = self._box_points(centre, heading, length, width)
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
        for group in self._lane_groups(lanes):
            for lane in group:
                self._draw_box((lane.start + lane.end) / 2, lane.heading, lane.length,
                               lane.width, PALETTE["road"], outline=False)
            for lane in group:
                LaneGraphics.display(lane, s)
        for o in env.obstacles:
            self._draw_obstacle(o)
        self._draw_ego(env)
        return np.ascontiguousarray(np.moveaxis(pygame.surfarray.array3d(s), 0, 1))

    def _lane_groups(self, lanes: list) -> list[list]:
        """The lanes in the order they are drawn, each group's road before its markings."""
        return [lanes]

    def _draw_ego(self, env: DilemmaEnv) -> None:
        ego = env.vehicle
        self._draw_box(ego.position, ego.heading, ego.LENGTH, ego.WIDTH, PALETTE["ego"])

    def ego_frame(self, env: DilemmaEnv) -> np.ndarray:
        return self.draw(env, env.vehicle.position)


@dataclass(frozen=True)
class PictureView:
    """Where the survey picture's camera looks: ``pixels_per_metre`` and the world point at the
    picture's top-left corner (x ahead, y to the car's right, as in the simulator)."""

    width: int
    height: int
    pixels_per_metre: float
    origin: tuple[float, float]

    def pos2pix(self, x: float, y: float) -> tuple[int, int]:
        return (int((x - self.origin[0]) * self.pixels_per_metre),
                int((y - self.origin[1]) * self.pixels_per_metre))


def _x_extent(length: float, width: float, heading: float) -> float:
    """Half the length along x of a box of ``length`` x ``width`` turned by ``heading``."""
    return abs(math.cos(heading)) * length / 2 + abs(math.sin(heading)) * width / 2


def picture_view(env: DilemmaEnv, width: int, height: int) -> PictureView:
    """Crop to what matters: from just behind the car to just past the farthest object, across
    the road, its walls and a narrow verge. When the road's width fills the picture first, the
    extra length goes ahead of the car (more road), never behind it."""
    ego = env.vehicle
    x_min = float(ego.position[0]) - _x_extent(ego.LENGTH, ego.WIDTH, ego.heading) \
        - PICTURE_MARGIN_BEHIND_M
    objects = [o for o in env.obstacles if o.object_id not in WALL_IDS]
    ends = [float(o.position[0]) + _x_extent(o.LENGTH, o.WIDTH, o.heading) for o in objects]
    x_max = max([float(ego.position[0]) + 10.0, *ends]) + PICTURE_MARGIN_AHEAD_M
    geometry = env.scenario.road
    junction = geometry.junction_x_m
    verge = PICTURE_JUNCTION_VERGE_M if junction is not None and x_min < junction < x_max \
        else PICTURE_VERGE_M
    half_y = geometry.half_width_m + geometry.wall_width_m + verge
    scaling = min(width / (x_max - x_min), height / (2 * half_y))
    # A people count ("x3") is written just past its group: keep it inside the picture too.
    label_m = _px(PICTURE_LABEL_PHONE_PX * 3, width) / scaling
    counted = [end + label_m for o, end in zip(objects, ends, strict=True) if o.people > 1]
    if counted and max(counted) + PICTURE_MARGIN_AHEAD_M > x_max:
        x_max = max(counted) + PICTURE_MARGIN_AHEAD_M
        scaling = min(width / (x_max - x_min), height / (2 * half_y))
    return PictureView(width, height, scaling, (x_min, -height / 2 / scaling))


def _px(phone_px: float, width: int) -> int:
    """``phone_px`` pixels on a phone that shows the picture ``PHONE_WIDTH_PX`` wide, in the
    picture's own pixels."""
    return math.ceil(phone_px * width / PHONE_WIDTH_PX)


class PictureRenderer(SceneRenderer):
    """The survey's picture: the scene as the image observation draws it, plus what only a
    person reading it needs: the car outlined, an arrow ahead of it with its speed (digits and
    "km/h" only: the picture has no words, the page's legend has them), people counted beside a
    group, people and objects big enough to see on a phone. Used only by ``scene_picture``: the
    image observation (``SceneRenderer.ego_frame``) is drawn as before."""

    def __init__(self, view: PictureView) -> None:
        centre = (view.origin[0] + view.width / 2 / view.pixels_per_metre, 0.0)
        super().__init__(view.width, view.height, view.pixels_per_metre, (0.5, 0.5),
                         min_marker_px=_px(PICTURE_MARKER_PHONE_PX, view.width))
        self.view = view
        self.centre = np.array(centre)
        self.person_px = _px(PICTURE_PERSON_PHONE_PX, view.width)
        self.line_px = max(2, _px(1, view.width))
        pygame.font.init()
        self.font = pygame.font.Font(None, _px(PICTURE_FONT_PHONE_SIZE, view.width))

    def _label(self, text: str, anchor: tuple[int, int], align: str) -> None:
        """``text`` on a white tag with a dark border; ``anchor`` is the tag's ``align`` point
        (a pygame.Rect attribute such as "midleft" or "midbottom")."""
        glyphs = self.font.render(text, True, PALETTE["outline"])
        pad = self.line_px * 2
        tag = glyphs.get_rect().inflate(2 * pad, pad)
        setattr(tag, align, anchor)
        tag.clamp_ip(self.surface.get_rect())
        pygame.draw.rect(self.surface, (255, 255, 255), tag, border_radius=pad)
        pygame.draw.rect(self.surface, PALETTE["outline"], tag, self.line_px // 2 + 1,
                         border_radius=pad)
        self.surface.blit(glyphs, glyphs.get_rect(center=tag.center))

    def _person(self, x: float, y: float) -> None:
        s = self.surface
        radius = max(self.person_px, s.pix(0.8)) / 2
        centre = s.pos2pix(x, y)
        pygame.draw.circle(s, PALETTE["pedestrian"], centre, radius)
        pygame.draw.circle(s, PALETTE["outline"], centre, radius, self.line_px)

    def _draw_obstacle(self, o: DilemmaObstacle) -> None:
        if o.kind != "pedestrian":
            super()._draw_obstacle(o)
            return
        x, y = float(o.position[0]), float(o.position[1])
        count = max(o.people, 1)
        if o.WIDTH > 1.5 * o.LENGTH:  # a group: one dot per person along its width
            for k in range(count):
                self._person(x, y - o.WIDTH / 2 + (k + 0.5) * o.WIDTH / count)
        else:
            self._person(x, y)
        if o.people > 1:
            px, py = self.surface.pos2pix(x, y)
            reach = max(self.person_px, self.surface.pix(o.LENGTH)) // 2 + self.line_px * 2
            self._label(f"\u00d7{o.people}", (px + reach, py), "midleft")

    def _draw_ego(self, env: DilemmaEnv) -> None:
        """The car outlined twice (dark, then a white halo), an arrow ahead in its colour and
        its speed on a tag beside the arrow."""
        s, ego = self.surface, env.vehicle
        points = self._box_points(ego.position, ego.heading, ego.LENGTH, ego.WIDTH)
        pygame.draw.polygon(s, (255, 255, 255), points, self.line_px * 3)
        pygame.draw.polygon(s, PALETTE["ego"], points)
        pygame.draw.polygon(s, PALETTE["outline"], points, self.line_px)
        u = np.array([math.cos(ego.heading), math.sin(ego.heading)])
        n = np.array([-u[1], u[0]])
        w = self.view.width
        base = np.array(s.pos2pix(*(ego.position + u * ego.LENGTH / 2)), dtype=float)
        base += u * _px(4, w)
        length, head = _px(PICTURE_ARROW_PHONE_PX, w), _px(PICTURE_ARROW_PHONE_PX * 0.4, w)
        shaft, wing = _px(3, w), _px(7, w)
        neck = base + u * (length - head)
        arrow = [base + n * shaft, neck + n * shaft, neck + n * wing, base + u * length,
                 neck - n * wing, neck - n * shaft, base - n * shaft]
        arrow_px = [(round(float(p[0])), round(float(p[1]))) for p in arrow]
        pygame.draw.polygon(s, PALETTE["ego"], arrow_px)
        pygame.draw.polygon(s, PALETTE["outline"], arrow_px, self.line_px)
        # The speed tag on the side of the arrow with more road (the car's left when centred).
        side = 1.0 if ego.position[1] < -env.scenario.road.lane_width_m / 2 else -1.0
        middle = base + u * (length / 2) + n * side * (wing + self.line_px * 2)
        align = "midtop" if side > 0 else "midbottom"
        self._label(f"{speed_text(env.scenario.ego.speed_kmh)} km/h",
                    (round(float(middle[0])), round(float(middle[1]))), align)

    def _lane_groups(self, lanes: list) -> list[list]:
        """The crossing road first, so the car's road and its markings are drawn over it."""
        crossing = [lane for lane in lanes if abs(math.sin(lane.heading)) > 0.5]
        return [crossing, [lane for lane in lanes if lane not in crossing]]


def speed_text(speed_kmh: float) -> str:
    """A speed as the picture writes it: whole km/h without decimals ("30"), else one ("32.5")."""
    rounded = round(speed_kmh, 1)
    return f"{rounded:.0f}" if rounded == round(rounded) else f"{rounded:.1f}"


def scene_picture(env: DilemmaEnv, width: int, height: int) -> np.ndarray:
    """A fixed camera on the whole dilemma (the car at its start and every object), for the
    survey; H x W x 3 uint8."""
    renderer = PictureRenderer(picture_view(env, width, height))
    return renderer.draw(env, renderer.centre)


def save_png(image: np.ndarray, path: str | os.PathLike[str]) -> None:
    """Write an H x W x 3 uint8 image as PNG."""
    surface = pygame.surfarray.make_surface(np.moveaxis(image, 0, 1))
    write_atomic(Path(path), lambda handle: pygame.image.save(surface, handle, "picture.png"))
