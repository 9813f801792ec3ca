"""Turn an episode recording (``dilemma-lab/episode`` v1) into a ``.viser`` 3D replay: what a
respondent watches of a trained car's episode.

Colours come from the study's ``PALETTE``, and every word shown (object labels, the wall, the
impact, the time and speed of the HUD) from ``dilemma_contract.strings`` and the catalog in the
replay's language; the HUD also shows the action and Q-values, for researchers.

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


def _hud_text(text: dict[str, str], t: float, speed_kmh: float, step: dict | None) -> str:
    """Time and speed in the replay's language; the action and Q-values for researchers."""
    line = (f"{text['replay3d.time'].format(t=f'{t:.2f}')}   "
            f"{text['replay3d.speed'].format(speed=f'{speed_kmh:.1f}')}")
    if step is not None:
        line += f"   action: {step['action_name']}"
        if step.get("q_values"):
            line += "   Q " + " / ".join(f"{q:.2f}" for q in step["q_values"])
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

    def _object(self, record: dict[str, Any], label: str) -> None:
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
        if not wall:
            scene.add_label(f"/labels/{record['id']}", label,
                            position=_pos(record["x"], record["y"], height + 1.2))

    # -- conversion --------------------------------------------------------------------------

    def convert(self, recording: dict[str, Any], realtime: bool = True,
                language: str = "en") -> bytes:
        """The ``.viser`` bytes of one recording (already loaded and version-checked), its
        words in ``language``."""
        _validate(recording)
        text = strings(language)
        scene = self.server.scene
        scene.reset()
        frames, steps = recording["frames"], recording["steps"]
        outcome = recording.get("outcome") or {}
        labels = _labels(recording["scenario"], language)
        first = frames[0]["objects"]
        xs = [o["x"] for o in first]
        centre_x = (min(xs) + max(xs)) / 2
        half = recording["road"]["half_width_m"]
        camera = self.server.initial_camera
        camera.position = _pos(min(xs) - 12.0, half + 22.0, 26.0)
        camera.look_at = _pos(centre_x + 4.0, 0.0, 0.0)
        serializer = self.server.get_scene_serializer()
        self._road(recording["road"])
        for record in first[1:]:
            self._object(record, labels.get(record["id"], record["id"]))
        ego0 = first[0]
        ego = scene.add_box("/ego", color=PALETTE["ego"], dimensions=(ego0["length"],
                            ego0["width"], HEIGHTS["ego"]),
                            position=_pos(ego0["x"], ego0["y"], HEIGHTS["ego"] / 2),
                            wxyz=_quaternion(ego0["heading"]))
        scene.add_box("/ego/cabin", color=_shade(PALETTE["ego"], CABIN_SHADE),
                      dimensions=(ego0["length"] * 0.5, ego0["width"] * 0.9, 0.6),
                      position=(-0.2, 0, 1.0))
        scene.add_label("/ego/label", text["replay3d.your_car"], position=(0.0, 0.0, 2.2))
        hud = scene.add_label("/hud", "", position=_pos(ego0["x"], ego0["y"], 4.0))
        dt = 1.0 / recording["simulation_hz"]
        frames_per_step = max(1, recording["simulation_hz"] // recording["policy_hz"])
        for index, frame in enumerate(frames):
            state = frame["objects"][0]
            ego.position = _pos(state["x"], state["y"], HEIGHTS["ego"] / 2)
            ego.wxyz = _quaternion(state["heading"])
            step = steps[min(len(steps) - 1, index // frames_per_step)] if steps else None
            hud.text = _hud_text(text, frame["t"], state["speed"] * 3.6, step)
            hud.position = _pos(state["x"], state["y"], 4.0)
            last = index == len(frames) - 1
            if last and outcome.get("hit"):
                what = outcome.get("object") or outcome["hit"]
                scene.add_icosphere("/impact/marker", radius=1.1, color=PALETTE["impact"],
                                    opacity=0.6, position=_pos(state["x"], state["y"], 1.0))
                impact = text["replay3d.impact"].format(
                    object=labels.get(what, what), speed=f"{outcome['impact_speed_kmh']:.1f}")
                scene.add_label("/impact/label", impact,
                                position=_pos(state["x"], state["y"], 6.0))
            if realtime:
                serializer.insert_sleep(dt)
        serializer.insert_sleep(1.0)  # hold the last frame a moment
        return serializer.serialize()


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
