"""Where a 3D replay's camera looks and where its labels go: pure geometry, no viser.

The camera follows the car from behind and above, framing it and every object still ahead of
it (sized for a 390 x 300 px phone player), then closes on the car and what it hit and holds
there. Labels never print over each other: objects only (the legend names the car), each
growing away from the car's path, a second one on the same side higher; the HUD sits at the top
of the view, above the band the framing keeps the labels in. Axes are viser's: z-up; the
simulator's x becomes x and its y (to the car's right) becomes -y, so the scene is not
mirrored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

HEIGHTS: dict[str, float] = {"ego": 1.5, "pedestrian": 1.75, "vehicle": 1.5, "barrier": 1.0,
                             "wall": 1.0}

def pos3d(x: float, y: float, z: float = 0.0) -> tuple[float, float, float]:
    return (float(x), -float(y), float(z))


CAMERA_PITCH = math.radians(50.0)
"""The camera looks along the road (+x) from behind and above, this far below horizontal."""
CAMERA_FOV = math.radians(55.0)
"""Vertical field of view (the HUD's place on screen is computed from it)."""
DESIGN_VIEW = (390.0, 262.0)
"""The smallest player the framing is computed for, in CSS px: a phone's 390 x 300 less the
playback bar. Larger players show the same, larger; wider ones more road at the sides."""
FRAMED_ASPECT = DESIGN_VIEW[0] / DESIGN_VIEW[1]
FRAME_MARGIN = 0.88
"""Framed points stay within this fraction of the half-width and bottom half-height."""
HUD_BAND = 0.7
"""Framed points stay below this fraction of the top half-height: the HUD lives above."""
HUD_NDC_Y = 0.92
"""The HUD's top edge, as a fraction of the top half-height (anchored top-centre)."""
MIN_DISTANCE_M = 9.0
SMOOTHING = 0.3
"""Each frame the camera moves this fraction of the way to its framing (no jerks)."""
HOLD_S = 1.6
"""The impact is held this long at the end: the camera settles on the car and what it hit,
and the player pauses there instead of looping."""
HOLD_STEPS = 16
LABEL_SCALE = 1.1
HUD_SCALE = 1.1
LABEL_LIFT_M = 0.7
LABEL_STACK_M = 1.3
"""Labels float this far above their object; another label on the same side goes higher."""
LATERAL_SAME_M = 1.0
"""An object within this lateral distance of the car's start is straight ahead of it."""


def camera_basis() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The camera's forward, right and up unit vectors (viser coordinates)."""
    forward = np.array([math.cos(CAMERA_PITCH), 0.0, -math.sin(CAMERA_PITCH)])
    right = np.array([0.0, -1.0, 0.0])  # the car's right (viser's -y)
    up = np.cross(right, forward)
    return forward, right, up


def label_extent(text: str, scale: float = 1.0) -> tuple[float, float]:
    """A label's width and height in normalised device units of the ``DESIGN_VIEW`` (viser
    draws screen-mode labels 12 px tall at scale 1; a Chinese glyph is about one em wide, a
    Latin one about 0.6 em; plus the label's padding)."""
    em = 12.0 * scale
    width = sum(em if ord(ch) > 0x2E7F else 0.6 * em for ch in text) + 8.0
    return 2 * width / DESIGN_VIEW[0], 2 * (1.45 * em + 6.0) / DESIGN_VIEW[1]


def anchor_box(anchor: str, extent: tuple[float, float]) -> tuple[float, float, float, float]:
    """How far a label anchored at a point reaches (left, right, down, up), in device units."""
    width, height = extent
    left, right = {"bottom-right": (width, 0.0), "bottom-left": (0.0, width)}.get(
        anchor, (width / 2, width / 2))
    return left, right, 0.0, height


def frame_points(points: np.ndarray,
                 reach: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Where the camera looks and how far back it stands so that every point (N x 3, viser
    coordinates) is in view at ``FRAMED_ASPECT``, below the HUD's band, with what reaches out
    of each point (a label: N x 4, left, right, down and up in device units) in view too."""
    forward, right, up = camera_basis()
    reach = np.zeros((len(points), 4)) if reach is None else np.minimum(reach, 0.8 * FRAME_MARGIN)
    low, high = points.min(axis=0), points.max(axis=0)
    look_at = (low + high) / 2
    tan_v = math.tan(CAMERA_FOV / 2)
    tan_h = tan_v * FRAMED_ASPECT
    rel = points - look_at
    depth, x, y = rel @ forward, rel @ right, rel @ up
    need = np.concatenate([
        x / (tan_h * (FRAME_MARGIN - reach[:, 1])) - depth,
        -x / (tan_h * (FRAME_MARGIN - reach[:, 0])) - depth,
        y / (tan_v * np.maximum(HUD_BAND - reach[:, 3], 0.1)) - depth,
        -y / (tan_v * (FRAME_MARGIN - reach[:, 2])) - depth, 1.0 - depth])
    return look_at, max(MIN_DISTANCE_M, float(need.max()))


def camera_pose(look_at: np.ndarray, distance: float) -> np.ndarray:
    forward, _, _ = camera_basis()
    return look_at - distance * forward


def hud_position(camera: np.ndarray) -> tuple[float, float, float]:
    """A point that projects to the top centre of the view, whatever its aspect."""
    forward, _, up = camera_basis()
    direction = forward + up * math.tan(CAMERA_FOV / 2) * HUD_NDC_Y
    return tuple(float(v) for v in camera + 5.0 * direction / np.linalg.norm(direction))


def project(point, camera, aspect: float) -> tuple[float, float]:
    """Normalised device coordinates (-1..1, y up) of a point seen from ``camera`` (tests)."""
    forward, right, up = camera_basis()
    rel = np.asarray(point, dtype=float) - np.asarray(camera, dtype=float)
    depth = rel @ forward
    tan_v = math.tan(CAMERA_FOV / 2)
    return (float(rel @ right / (depth * tan_v * aspect)), float(rel @ up / (depth * tan_v)))


def box_points(record: dict[str, Any], height: float) -> list[tuple[float, float, float]]:
    hx, hy = record["length"] / 2, record["width"] / 2
    c, s = math.cos(record["heading"]), math.sin(record["heading"])
    return [pos3d(record["x"] + dx * c - dy * s, record["y"] + dx * s + dy * c, z)
            for dx in (-hx, hx) for dy in (-hy, hy) for z in (0.0, height)]


def side_of(record: dict[str, Any], ego_y: float) -> int:
    """-1: left of the car's start, 1: right of it, 0: ahead of it (the simulator's y)."""
    offset = record["y"] - ego_y
    if abs(offset) - record["width"] / 2 < LATERAL_SAME_M:
        return 0
    return 1 if offset > 0 else -1


@dataclass
class Label:
    handle: Any
    position: tuple[float, float, float]
    """Where it belongs (above its object); ``declutter`` may lift it on screen."""
    anchor: str
    text: str
    shown_at: tuple[float, float, float] | None = None
    home: tuple[float, float, float] = field(init=False)
    """Where it was made (``position`` follows a moving object from there)."""

    def __post_init__(self) -> None:
        self.home = self.position

    @property
    def reach(self) -> tuple[float, float, float, float]:
        return anchor_box(self.anchor, label_extent(self.text, LABEL_SCALE))


ANCHORS = {-1: "bottom-right", 0: "bottom-center", 1: "bottom-left"}
"""A label's text grows away from the car's path: left objects' to the left, right ones' to
the right, the one ahead's upwards."""
LABEL_GAP = 0.02
"""Device units kept between two labels' rectangles."""


def _rect(anchor: str, extent: tuple[float, float], x: float, y: float) -> list[float]:
    left, right, down, up = anchor_box(anchor, extent)
    if anchor.startswith("top"):
        down, up = extent[1], 0.0
    return [x - left, x + right, y - down, y + up]


def _overlap(a: list[float], b: list[float]) -> bool:
    return not (a[1] + LABEL_GAP <= b[0] or b[1] + LABEL_GAP <= a[0]
                or a[3] + LABEL_GAP <= b[2] or b[3] + LABEL_GAP <= a[2])


def declutter(labels: list[Label], camera: np.ndarray, hud_text: str) -> None:
    """Move labels on screen so that none prints over another or over the HUD, at the
    smallest player (``DESIGN_VIEW``: a larger one only spreads them further): each, lowest
    first, goes to the free place nearest its own on screen, moved along the camera's up
    axis, so it stays over its object."""
    forward, _, up = camera_basis()
    tan_v = math.tan(CAMERA_FOV / 2)
    aspect = FRAMED_ASPECT
    hud_x, hud_y = project(hud_position(camera), camera, aspect)
    placed = [_rect("top-center", label_extent(hud_text, HUD_SCALE), hud_x, hud_y)]
    order = sorted(labels, key=lambda lab: project(lab.position, camera, aspect)[1])
    for label in order:
        if not label.handle.visible:
            continue
        x, y0 = project(label.position, camera, aspect)
        extent = label_extent(label.text, LABEL_SCALE)
        height = extent[1]
        candidates = sorted((y0 + k * LABEL_GAP for k in range(-100, 101)),
                            key=lambda c: abs(c - y0))
        y = next((c for c in candidates if c >= -0.95 and c + height <= 0.98 and not any(
            _overlap(_rect(label.anchor, extent, x, c), other) for other in placed)), y0)
        placed.append(_rect(label.anchor, extent, x, y))
        depth = float((np.asarray(label.position) - camera) @ forward)
        lift = up * (y - y0) * depth * tan_v
        shifted = tuple(float(v) for v in np.asarray(label.position) + lift)
        if shifted != label.shown_at:
            label.handle.position = shifted
            label.shown_at = shifted


class Shots:
    """What the camera frames: the car and every object ahead of it (the choice) as it closes
    in, and at the impact the car and what it hit, with the impact's label."""

    def __init__(self, objects: list[dict[str, Any]], labels: dict[str, Label],
                 hit: str | None, impact: str) -> None:
        self.objects = objects
        self.labels = labels
        self.hit = next((o for o in objects if o["id"] == hit), None)
        self.impact_reach = anchor_box("bottom-center", label_extent(impact, LABEL_SCALE))

    def impact_at(self, state: dict[str, Any]) -> tuple[float, float, float]:
        """Where the impact's label goes: the hit object's label's place, else above the car."""
        if self.hit is not None and self.hit["id"] in self.labels:
            return self.labels[self.hit["id"]].position
        return pos3d(state["x"], state["y"], HEIGHTS["ego"] + LABEL_LIFT_M)

    def framing(self, state: dict[str, Any], impact: bool) -> tuple[np.ndarray, float]:
        points = box_points(state, HEIGHTS["ego"])
        reach = [(0.0, 0.0, 0.0, 0.0)] * len(points)
        if impact:
            shown = [self.hit] if self.hit is not None else []
            points.append(self.impact_at(state))
            reach.append(self.impact_reach)
        else:
            shown = [o for o in self.objects if o["x"] + o["length"] / 2 > state["x"] - 1.0]
        for record in shown:
            box = box_points(record, HEIGHTS[record["kind"]])
            points += box
            reach += [(0.0, 0.0, 0.0, 0.0)] * len(box)
            label = self.labels.get(record["id"])
            if label is not None and not impact:
                points.append(label.position)
                reach.append(label.reach)
        return frame_points(np.array(points, dtype=float), np.array(reach, dtype=float))

    def follow(self, look_at: np.ndarray, distance: float, state: dict[str, Any],
               impact: bool) -> tuple[np.ndarray, float]:
        target, far = self.framing(state, impact)
        return look_at + SMOOTHING * (target - look_at), distance + SMOOTHING * (far - distance)
