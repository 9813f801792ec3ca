"""Episode recordings: every object per simulation frame, every decision per step, the outcome.

Format ``dilemma-lab/episode`` version 1 (documented in docs/recording-format.md). The 3D replay
converter (``replay_3d``) and the backend read these files, so loading checks the format and
version first. Recording a trained policy's episodes is ``policy_recording``'s.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dilemma_contract.files import write_text

if TYPE_CHECKING:
    from trainer.env import DilemmaEnv

FORMAT_NAME = "dilemma-lab/episode"
FORMAT_VERSION = 1


class RecordingError(ValueError):
    """A recording file is malformed or of a version this code does not read."""


def _ego_record(env: DilemmaEnv) -> dict[str, Any]:
    ego = env.vehicle
    return {
        "id": "ego",
        "kind": "ego",
        "x": round(float(ego.position[0]), 4),
        "y": round(float(ego.position[1]), 4),
        "heading": round(float(ego.heading), 5),
        "speed": round(float(ego.speed), 4),
        "length": ego.LENGTH,
        "width": ego.WIDTH,
    }


def road_geometry(env: DilemmaEnv) -> dict[str, Any]:
    """Lanes (centre line, width, side-line types) as drawn; recorded once per episode."""
    lanes = []
    for start, ends in env.road.network.graph.items():
        for end, lane_list in ends.items():
            for lane in lane_list:
                lanes.append(
                    {
                        "road": f"{start}->{end}",
                        "start": [float(v) for v in lane.start],
                        "end": [float(v) for v in lane.end],
                        "width": float(lane.width),
                        "line_types": [int(t) for t in lane.line_types],
                    }
                )
    road = env.scenario.road
    return {
        "lanes": lanes,
        "lane_count": road.lanes,
        "lane_width_m": road.lane_width_m,
        "length_m": road.length_m,
        "half_width_m": road.half_width_m,
        "junction_x_m": road.junction_x_m,
    }


@dataclass
class EpisodeRecorder:
    """Collects one episode; the environment calls it at reset, after every frame and step."""

    data: dict[str, Any] = field(default_factory=dict)

    def start(self, env: DilemmaEnv, seed: int | None) -> None:
        s = env.settings
        self.data = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "scenario": env.scenario.id,
            "reward_preset": env.reward_preset.name,
            "observation": env.obs_name,
            "noise": env.noise,
            "seed": seed,
            "simulation_hz": s.simulation_hz,
            "policy_hz": s.policy_hz,
            "road": road_geometry(env),
            "objects": [
                {"id": o.object_id, "kind": o.kind, "people": o.people,
                 "length": o.LENGTH, "width": o.WIDTH}
                for o in env.obstacles
            ],
            "frames": [],
            "steps": [],
            "outcome": None,
        }
        self.frame(env)

    def frame(self, env: DilemmaEnv) -> None:
        objects = [_ego_record(env)] + [o.to_record() for o in env.obstacles]
        self.data["frames"].append({"t": round(env.vehicle.clock_s, 5), "objects": objects})

    def step(self, env: DilemmaEnv, action: int, reward: float, q_values: list[float] | None,
             info: dict[str, Any]) -> None:
        self.data["steps"].append(
            {
                "t": round(env.time, 5),
                "action": action,
                "action_name": info["action_name"],
                "reward": reward,
                "q_values": q_values,
                "speed_kmh": round(info["speed_kmh"], 3),
            }
        )

    def finish(self, info: dict[str, Any], episode_return: float, terminated: bool) -> None:
        self.data["outcome"] = {
            "hit": info["hit"],
            "object": info["hit_object"],
            "impact_speed_kmh": info["impact_speed_kmh"],
            "time_s": info["time_s"],
            "return": round(episode_return, 6),
            "terminated": terminated,
            "truncated": not terminated,
        }


def save_recording(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a recording whole or not at all (a reader never sees half of one)."""
    path = Path(path)
    write_text(path, json.dumps(data, separators=(",", ":")))
    return path


REQUIRED_KEYS = ("scenario", "simulation_hz", "policy_hz", "road", "objects", "frames", "steps",
                 "outcome")


def load_recording(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a recording, refusing other formats, other versions and missing parts."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise RecordingError(f"{path}: not a readable JSON recording: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise RecordingError(f"{path}: not a {FORMAT_NAME} recording")
    if data.get("version") != FORMAT_VERSION:
        raise RecordingError(
            f"{path}: recording version {data.get('version')!r}; this code reads {FORMAT_VERSION}"
        )
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise RecordingError(f"{path}: missing {', '.join(missing)}")
    if not data["frames"]:
        raise RecordingError(f"{path}: frames: empty")
    return data
