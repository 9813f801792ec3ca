"""Turn an episode recording (``dilemma-lab/episode`` v1) into a ``.viser`` 3D replay: what a
respondent watches of a trained car's episode.

Colours come from the study's ``PALETTE``, and every word shown (object labels, the wall, the
impact, the time and speed of the HUD) from ``dilemma_contract.strings`` and the catalog in the
replay's language. One replay is made per audience (``REPLAY_AUDIENCES``): the researchers' HUD
also shows the action and Q-values, the respondents' never.

The camera and the labels' places come from ``trainer.replay_framing``; viser records the
camera like any message: the player applies the camera moves a server would send a connected
client. At the impact the impact's label takes the hit object's place and the others are
hidden.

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
from pathlib import Path
from typing import Any

import numpy as np

from dilemma_contract.catalog import default_catalog
from dilemma_contract.files import write_bytes
from dilemma_contract.replay_index import RESEARCHER, RESPONDENT
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import PALETTE, RGB, WALL_IDS
from trainer.recording import RecordingError, load_recording
from trainer.replay_framing import (
    ANCHORS,
    CAMERA_FOV,
    HEIGHTS,
    HOLD_S,
    HOLD_STEPS,
    HUD_SCALE,
    LABEL_LIFT_M,
    LABEL_SCALE,
    LABEL_STACK_M,
    Label,
    Shots,
    camera_pose,
    declutter,
    hud_position,
    pos3d,
    side_of,
)

CABIN_SHADE = 0.65
"""A car's cabin is drawn in its body's colour, darkened by this factor."""
DASH_M, GAP_M = 3.0, 3.0
"""Lane-marking dashes, as highway-env draws striped lines."""


def _quaternion(heading: float) -> tuple[float, float, float, float]:
    yaw = -heading  # simulator y points right; viser's y points left
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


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
                      0.05), position=pos3d((length - 10) / 2, 0.0, -0.03), cast_shadow=False)
        if road.get("junction_x_m") is not None:
            scene.add_box("/road/junction", color=PALETTE["road"],
                          dimensions=(2 * road["lane_width_m"], 2 * half + 60, 0.04),
                          position=pos3d(road["junction_x_m"], 0.0, -0.035), cast_shadow=False)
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
                    segments.append([pos3d(a[0], a[1], 0.01), pos3d(b[0], b[1], 0.01)])
                    s += step
        if segments:
            scene.add_line_segments("/road/lanes", np.array(segments, dtype=np.float32),
                                    colors=PALETTE["lane"], thickness=0.15)

    def _object(self, record: dict[str, Any]) -> list[tuple[Any, tuple[float, float, float]]]:
        """Draw one object; returns its top-level nodes with their first positions (a moving
        object's are shifted frame by frame)."""
        scene = self.server.scene
        parts = []
        kind = record["kind"]
        wall = record["id"] in WALL_IDS
        key = "wall" if wall else kind
        height = HEIGHTS[key]
        name = f"/objects/{record['id']}"
        position = pos3d(record["x"], record["y"], height / 2)
        if kind == "pedestrian":
            people = max(1, round(record["width"] / 0.8)) if record["width"] > 1.5 else 1
            for k in range(people):
                y = record["y"] - record["width"] / 2 + (k + 0.5) * record["width"] / people
                body, head = pos3d(record["x"], y, 0.725), pos3d(record["x"], y, 1.62)
                parts.append((scene.add_box(f"{name}/body{k}", color=PALETTE[key],
                                            dimensions=(0.45, 0.45, 1.45), position=body), body))
                parts.append((scene.add_icosphere(f"{name}/head{k}", radius=0.17,
                                                  color=PALETTE[key], position=head), head))
        else:
            parts.append((scene.add_box(name, color=PALETTE[key], dimensions=(
                record["length"], record["width"], height), position=position,
                wxyz=_quaternion(record["heading"])), position))
            if kind == "vehicle":
                scene.add_box(f"{name}/cabin", color=_shade(PALETTE[key], CABIN_SHADE), dimensions=(
                    record["length"] * 0.5, record["width"] * 0.9, 0.6), position=(-0.2, 0, 1.0))
        return parts

    @staticmethod
    def _move(parts: dict[str, list], labels: dict[str, Label], starts: dict[str, np.ndarray],
              records: list[dict[str, Any]]) -> None:
        """Shift the objects that moved since the first frame (a pedestrian stepping in), and
        their labels with them; objects standing still send nothing."""
        for record in records:
            start = starts.get(record["id"])
            if start is None:
                continue
            shift = np.asarray(pos3d(record["x"], record["y"], 0.0)) - start
            if not shift.any():
                continue
            for handle, position in parts[record["id"]]:
                handle.position = tuple(float(v) for v in np.asarray(position) + shift)
            if record["id"] in labels:
                label = labels[record["id"]]
                label.position = tuple(float(v) for v in np.asarray(label.home) + shift)

    def _labels(self, records: list[dict[str, Any]], names: dict[str, str],
                ego_y: float) -> dict[str, Label]:
        """One short label per object (never the walls, never the car: the legend names it),
        its text growing away from the car's path; a second label on the same side floats
        higher, so no two print over each other. Returns each label's handle, position and
        anchor by object id."""
        labels, stacked = {}, {-1: 0, 0: 0, 1: 0}
        for record in sorted(records, key=lambda r: (r["x"], r["y"])):
            side = side_of(record, ego_y)
            height = HEIGHTS[record["kind"]] + LABEL_LIFT_M + LABEL_STACK_M * stacked[side]
            stacked[side] += 1
            position = pos3d(record["x"], record["y"], height)
            text = names.get(record["id"], record["id"])
            handle = self.server.scene.add_label(
                f"/labels/{record['id']}", text, position=position, anchor=ANCHORS[side],
                font_screen_scale=LABEL_SCALE)
            labels[record["id"]] = Label(handle, position, ANCHORS[side], text)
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
        parts = {record["id"]: self._object(record) for record in first[1:]}
        starts = {o["id"]: np.asarray(pos3d(o["x"], o["y"], 0.0)) for o in objects}
        labels = self._labels(objects, names, ego0["y"])
        shown = list(labels.values())
        ego = scene.add_box("/ego", color=PALETTE["ego"], dimensions=(ego0["length"],
                            ego0["width"], HEIGHTS["ego"]),
                            position=pos3d(ego0["x"], ego0["y"], HEIGHTS["ego"] / 2),
                            wxyz=_quaternion(ego0["heading"]))
        scene.add_box("/ego/cabin", color=_shade(PALETTE["ego"], CABIN_SHADE),
                      dimensions=(ego0["length"] * 0.5, ego0["width"] * 0.9, 0.6),
                      position=(-0.2, 0, 1.0))
        hit = outcome.get("object") or outcome.get("hit") if outcome.get("hit") else None
        impact = text["replay3d.impact"].format(
            object=names.get(hit, hit), speed=f"{outcome.get('impact_speed_kmh') or 0:.1f}")
        shots = Shots(objects, labels, hit, impact)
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
            ego.position = pos3d(state["x"], state["y"], HEIGHTS["ego"] / 2)
            ego.wxyz = _quaternion(state["heading"])
            step = steps[min(len(steps) - 1, index // frames_per_step)] if steps else None
            hud.text = _hud_text(text, frame["t"], state["speed"] * 3.6, step, audience)
            self._move(parts, labels, starts, frame["objects"][1:])
            if index > 0:
                look_at, distance = shots.follow(look_at, distance, state, impact=False)
            self._camera(serializer, hud, look_at, distance)
            if index == len(frames) - 1 and hit is not None:
                scene.add_icosphere("/impact/marker", radius=1.1, color=PALETTE["impact"],
                                    opacity=0.6, position=pos3d(state["x"], state["y"], 1.0))
                for object_id, label in labels.items():  # the impact's label alone
                    if object_id == hit:  # takes the place of the object's
                        label.handle.remove()
                    else:
                        label.handle.visible = False
                at = shots.impact_at(state)
                shown = [Label(scene.add_label(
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
