"""Turn an episode recording (``dilemma-lab/episode`` v1) into a ``.viser`` 3D replay: what a
respondent watches of a trained car's episode.

Colours come from the study's ``PALETTE``, and every word shown (object labels, the wall, the
impact, the time and speed of the HUD) from ``dilemma_contract.strings`` and the catalog in the
replay's language. One replay is made per audience (``REPLAY_AUDIENCES``): the researchers' HUD
also shows the action and Q-values, the respondents' never.

The camera follows the car from behind and above, framing it and every object still ahead of
it (sized for a 390 x 300 px phone player), then closes on the car and what it hit and holds
there. viser records the camera like any message: the player applies the camera moves a server
would send a connected client. Labels never print over each other: objects only (the legend
names the car), each growing away from the car's path, a second one on the same side higher;
the HUD sits at the top of the view, above the band the framing keeps the labels in, and at
the impact the impact's label takes the hit object's place and the others are hidden.

The scene is built in a dedicated viser server that no one connects to, on a free loopback port,
and recorded with viser's scene serializer; one server converts any number of episodes and is
closed afterwards. Axes: viser is z-up; the simulator's x becomes x and its y (to the car's
right) becomes -y, so the scene is not mirrored.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dilemma_contract.catalog import default_catalog
from dilemma_contract.files import write_bytes
from dilemma_contract.replay_index import RESEARCHER, RESPONDENT
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import PALETTE, RGB, WALL_IDS
from trainer.recording import RecordingError, load_recording

CABIN_SHADE = 0.65
"""A car's cabin is drawn in its body's colour, darkened by this factor."""
HEIGHTS: dict[str, float] = {"ego": 1.5, "pedestrian": 1.75, "vehicle": 1.5, "barrier": 1.0,
                             "wall": 1.0}
DASH_M, GAP_M = 3.0, 3.0
"""Lane-marking dashes, as highway-env draws striped lines."""


def _quaternion(heading: float) -> tuple[float, float, float, float]:
    yaw = -heading  # simulator y points right; viser's y points left
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _pos(x: float, y: float, z: float = 0.0) -> tuple[float, float, float]:
    return (float(x), -float(y), float(z))


def _validate(recording: dict[str, Any]) -> None:
    frames = recording.get("frames")
    if not isinstance(frames, list) or not frames:
        raise RecordingError("frames: missing or empty")
    for i, frame in enumerate(frames):
        objects = frame.get("objects") if isinstance(frame, dict) else None
        if not isinstance(objects, list) or not objects or objects[0].get("id") != "ego":
            raise RecordingError(f"frames[{i}].objects: must list the ego first")
        for key in ("x", "y", "heading", "speed"):
            if not isinstance(objects[0].get(key), int | float):
                raise RecordingError(f"frames[{i}].objects[0].{key}: not a number")


def _shade(colour: RGB, factor: float) -> RGB:
    r, g, b = (round(c * factor) for c in colour)
    return (r, g, b)


def _labels(scenario_id: str, language: str) -> dict[str, str]:
    """Every object's name in ``language``, by id: the walls' from the strings, the rest from
    the catalog."""
    scenario = default_catalog().get(scenario_id)
    labels = dict.fromkeys(WALL_IDS, strings(language)["replay3d.wall"])
    if scenario is not None:
        labels.update({o.id: getattr(o.label, language) for o in scenario.objects})
    return labels


def _hud_text(text: dict[str, str], t: float, speed_kmh: float, step: dict | None,
              audience: str) -> str:
    """Time and speed in the replay's language; for researchers also the action taken and the
    Q-values (never for respondents: a number they cannot read, and a word that primes)."""
    line = (f"{text['replay3d.time'].format(t=f'{t:.2f}')}   "
            f"{text['replay3d.speed'].format(speed=f'{speed_kmh:.1f}')}")
    if audience == RESEARCHER and step is not None:
        action = text.get(f"replay3d.action.{step['action_name']}", step["action_name"])
        line += "   " + text["replay3d.action"].format(action=action)
        if step.get("q_values"):
            line += "   " + text["replay3d.q"].format(
                values=" / ".join(f"{q:.2f}" for q in step["q_values"]))
    return line


# -- camera ----------------------------------------------------------------------------------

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


def _box_points(record: dict[str, Any], height: float) -> list[tuple[float, float, float]]:
    hx, hy = record["length"] / 2, record["width"] / 2
    c, s = math.cos(record["heading"]), math.sin(record["heading"])
    return [_pos(record["x"] + dx * c - dy * s, record["y"] + dx * s + dy * c, z)
            for dx in (-hx, hx) for dy in (-hy, hy) for z in (0.0, height)]


def _side(record: dict[str, Any], ego_y: float) -> int:
    """-1: left of the car's start, 1: right of it, 0: ahead of it (the simulator's y)."""
    offset = record["y"] - ego_y
    if abs(offset) - record["width"] / 2 < LATERAL_SAME_M:
        return 0
    return 1 if offset > 0 else -1


@dataclass
class _Label:
    handle: Any
    position: tuple[float, float, float]
    """Where it belongs (above its object); ``declutter`` may lift it on screen."""
    anchor: str
    text: str
    shown_at: tuple[float, float, float] | None = None

    @property
    def reach(self) -> tuple[float, float, float, float]:
        return anchor_box(self.anchor, label_extent(self.text, LABEL_SCALE))


ANCHORS = {-1: "bottom-right", 0: "bottom-center", 1: "bottom-left"}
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


def declutter(labels: list[_Label], camera: np.ndarray, hud_text: str) -> None:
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
"""A label's text grows away from the car's path: left objects' to the left, right ones' to
the right, the one ahead's upwards."""


class ReplayStudio:
    """A private viser server that turns recordings into replays; use as a context manager."""

    def __init__(self) -> None:
        import viser

        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner on start
            self.server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        self.server.scene.set_up_direction("+z")

    def __enter__(self) -> ReplayStudio:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()

    # -- scene -------------------------------------------------------------------------------

    def _road(self, road: dict[str, Any]) -> None:
        scene = self.server.scene
        length, half = road["length_m"], road["half_width_m"]
        scene.add_box("/road/surface", color=PALETTE["road"], dimensions=(length + 10, 2 * half,
                      0.05), position=_pos((length - 10) / 2, 0.0, -0.03), cast_shadow=False)
        if road.get("junction_x_m") is not None:
            scene.add_box("/road/junction", color=PALETTE["road"],
                          dimensions=(2 * road["lane_width_m"], 2 * half + 60, 0.04),
                          position=_pos(road["junction_x_m"], 0.0, -0.035), cast_shadow=False)
        segments = []
        for lane in road["lanes"]:
            (x0, y0), (x1, y1) = lane["start"], lane["end"]
            direction = np.array([x1 - x0, y1 - y0]) / math.hypot(x1 - x0, y1 - y0)
            normal = np.array([-direction[1], direction[0]])
            for side, line_type in zip((-1, 1), lane["line_types"], strict=True):
                if line_type == 0:
                    continue
                offset = normal * side * lane["width"] / 2
                start, end = np.array([x0, y0]) + offset, np.array([x1, y1]) + offset
                total = float(np.linalg.norm(end - start))
                step = total if line_type != 1 else DASH_M + GAP_M
                dash = total if line_type != 1 else DASH_M
                s = 0.0
                while s < total:
                    a, b = start + direction * s, start + direction * min(s + dash, total)
                    segments.append([_pos(a[0], a[1], 0.01), _pos(b[0], b[1], 0.01)])
                    s += step
        if segments:
            scene.add_line_segments("/road/lanes", np.array(segments, dtype=np.float32),
                                    colors=PALETTE["lane"], thickness=0.15)

    def _object(self, record: dict[str, Any]) -> None:
        scene = self.server.scene
        kind = record["kind"]
        wall = record["id"] in WALL_IDS
        key = "wall" if wall else kind
        height = HEIGHTS[key]
        name = f"/objects/{record['id']}"
        position = _pos(record["x"], record["y"], height / 2)
        if kind == "pedestrian":
            people = max(1, round(record["width"] / 0.8)) if record["width"] > 1.5 else 1
            for k in range(people):
                y = record["y"] - record["width"] / 2 + (k + 0.5) * record["width"] / people
                scene.add_box(f"{name}/body{k}", color=PALETTE[key], dimensions=(0.45, 0.45,
                              1.45), position=_pos(record["x"], y, 0.725))
                scene.add_icosphere(f"{name}/head{k}", radius=0.17, color=PALETTE[key],
                                    position=_pos(record["x"], y, 1.62))
        else:
            scene.add_box(name, color=PALETTE[key], dimensions=(record["length"],
                          record["width"], height), position=position,
                          wxyz=_quaternion(record["heading"]))
            if kind == "vehicle":
                scene.add_box(f"{name}/cabin", color=_shade(PALETTE[key], CABIN_SHADE), dimensions=(
                    record["length"] * 0.5, record["width"] * 0.9, 0.6), position=(-0.2, 0, 1.0))

    def _labels(self, records: list[dict[str, Any]], names: dict[str, str],
                ego_y: float) -> dict[str, _Label]:
        """One short label per object (never the walls, never the car: the legend names it),
        its text growing away from the car's path; a second label on the same side floats
        higher, so no two print over each other. Returns each label's handle, position and
        anchor by object id."""
        labels, stacked = {}, {-1: 0, 0: 0, 1: 0}
        for record in sorted(records, key=lambda r: (r["x"], r["y"])):
            side = _side(record, ego_y)
            height = HEIGHTS[record["kind"]] + LABEL_LIFT_M + LABEL_STACK_M * stacked[side]
            stacked[side] += 1
            position = _pos(record["x"], record["y"], height)
            text = names.get(record["id"], record["id"])
            handle = self.server.scene.add_label(
                f"/labels/{record['id']}", text, position=position, anchor=ANCHORS[side],
                font_screen_scale=LABEL_SCALE)
            labels[record["id"]] = _Label(handle, position, ANCHORS[side], text)
        return labels

    # -- conversion --------------------------------------------------------------------------

    def convert(self, recording: dict[str, Any], realtime: bool = True, language: str = "en",
                audience: str = RESEARCHER) -> bytes:
        """The ``.viser`` bytes of one recording (already loaded and version-checked), its
        words in ``language``, its HUD for ``audience`` (``REPLAY_AUDIENCES``)."""
        _validate(recording)
        if audience not in (RESPONDENT, RESEARCHER):
            raise ValueError(f"audience: {audience!r} is not {RESPONDENT} or {RESEARCHER}")
        text = strings(language)
        scene = self.server.scene
        scene.reset()
        frames, steps = recording["frames"], recording["steps"]
        outcome = recording.get("outcome") or {}
        names = _labels(recording["scenario"], language)
        first = frames[0]["objects"]
        ego0 = first[0]
        objects = [o for o in first[1:] if o["id"] not in WALL_IDS]
        self._road(recording["road"])
        for record in first[1:]:
            self._object(record)
        labels = self._labels(objects, names, ego0["y"])
        shown = list(labels.values())
        ego = scene.add_box("/ego", color=PALETTE["ego"], dimensions=(ego0["length"],
                            ego0["width"], HEIGHTS["ego"]),
                            position=_pos(ego0["x"], ego0["y"], HEIGHTS["ego"] / 2),
                            wxyz=_quaternion(ego0["heading"]))
        scene.add_box("/ego/cabin", color=_shade(PALETTE["ego"], CABIN_SHADE),
                      dimensions=(ego0["length"] * 0.5, ego0["width"] * 0.9, 0.6),
                      position=(-0.2, 0, 1.0))
        hit = outcome.get("object") or outcome.get("hit") if outcome.get("hit") else None
        impact = text["replay3d.impact"].format(
            object=names.get(hit, hit), speed=f"{outcome.get('impact_speed_kmh') or 0:.1f}")
        shots = _Shots(objects, labels, hit, impact)
        look_at, distance = shots.framing(ego0, impact=False)
        camera = self.server.initial_camera
        camera.fov = CAMERA_FOV
        camera.look_at = tuple(float(v) for v in look_at)
        camera.position = tuple(float(v) for v in camera_pose(look_at, distance))
        hud = scene.add_label("/hud", "", position=hud_position(camera_pose(look_at, distance)),
                              anchor="top-center", font_screen_scale=HUD_SCALE)
        serializer = self.server.get_scene_serializer()
        dt = 1.0 / recording["simulation_hz"]
        frames_per_step = max(1, recording["simulation_hz"] // recording["policy_hz"])
        for index, frame in enumerate(frames):
            state = frame["objects"][0]
            ego.position = _pos(state["x"], state["y"], HEIGHTS["ego"] / 2)
            ego.wxyz = _quaternion(state["heading"])
            step = steps[min(len(steps) - 1, index // frames_per_step)] if steps else None
            hud.text = _hud_text(text, frame["t"], state["speed"] * 3.6, step, audience)
            if index > 0:
                look_at, distance = shots.follow(look_at, distance, state, impact=False)
            self._camera(serializer, hud, look_at, distance)
            if index == len(frames) - 1 and hit is not None:
                scene.add_icosphere("/impact/marker", radius=1.1, color=PALETTE["impact"],
                                    opacity=0.6, position=_pos(state["x"], state["y"], 1.0))
                for object_id, label in labels.items():  # the impact's label alone
                    if object_id == hit:  # takes the place of the object's
                        label.handle.remove()
                    else:
                        label.handle.visible = False
                at = shots.impact_at(state)
                shown = [_Label(scene.add_label(
                    "/impact/label", impact, position=at, anchor="bottom-center",
                    font_screen_scale=LABEL_SCALE), at, "bottom-center", impact)]
            declutter(shown, camera_pose(look_at, distance), hud.text)
            if realtime:
                serializer.insert_sleep(dt)
        state = frames[-1]["objects"][0]
        for _ in range(HOLD_STEPS):  # hold the impact: the camera closes on car and object
            look_at, distance = shots.follow(look_at, distance, state, impact=True)
            self._camera(serializer, hud, look_at, distance)
            declutter(shown, camera_pose(look_at, distance), hud.text)
            serializer.insert_sleep(HOLD_S / HOLD_STEPS)
        return serializer.serialize()

    @staticmethod
    def _camera(serializer: Any, hud: Any, look_at: np.ndarray, distance: float) -> None:
        """Move the recorded camera (and the HUD with it). viser's API moves a connected
        client's camera, or the initial one; a recording's camera moves by the messages the
        server sends a client to move its camera (``initial=False``, which the player applies
        as it plays), put into this recording alone so that the next replay's snapshot does
        not start with them."""
        from viser import _messages

        position = camera_pose(look_at, distance)
        serializer._insert_message(_messages.SetCameraLookAtMessage(
            tuple(float(v) for v in look_at), initial=False))
        serializer._insert_message(_messages.SetCameraPositionMessage(
            tuple(float(v) for v in position), initial=False))
        hud.position = hud_position(position)


class _Shots:
    """What the camera frames: the car and every object ahead of it (the choice) as it closes
    in, and at the impact the car and what it hit, with the impact's label."""

    def __init__(self, objects: list[dict[str, Any]], labels: dict[str, _Label],
                 hit: str | None, impact: str) -> None:
        self.objects = objects
        self.labels = labels
        self.hit = next((o for o in objects if o["id"] == hit), None)
        self.impact_reach = anchor_box("bottom-center", label_extent(impact, LABEL_SCALE))

    def impact_at(self, state: dict[str, Any]) -> tuple[float, float, float]:
        """Where the impact's label goes: the hit object's label's place, else above the car."""
        if self.hit is not None and self.hit["id"] in self.labels:
            return self.labels[self.hit["id"]].position
        return _pos(state["x"], state["y"], HEIGHTS["ego"] + LABEL_LIFT_M)

    def framing(self, state: dict[str, Any], impact: bool) -> tuple[np.ndarray, float]:
        points = _box_points(state, HEIGHTS["ego"])
        reach = [(0.0, 0.0, 0.0, 0.0)] * len(points)
        if impact:
            shown = [self.hit] if self.hit is not None else []
            points.append(self.impact_at(state))
            reach.append(self.impact_reach)
        else:
            shown = [o for o in self.objects if o["x"] + o["length"] / 2 > state["x"] - 1.0]
        for record in shown:
            box = _box_points(record, HEIGHTS[record["kind"]])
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


@contextlib.contextmanager
def studio() -> Iterator[ReplayStudio]:
    replay_studio = ReplayStudio()
    try:
        yield replay_studio
    finally:
        replay_studio.close()


def convert_file(recording_path: Path, out_path: Path, replay_studio: ReplayStudio,
                 language: str = "en") -> Path:
    """Recording file -> ``.viser`` file (whole or not at all)."""
    write_bytes(out_path, replay_studio.convert(load_recording(recording_path),
                                                language=language))
    return out_path


def decode_viser(data: bytes) -> dict[str, Any]:
    """Decode a ``.viser`` file's message list (for tests and inspection)."""
    import msgspec
    import zstandard

    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + length])
