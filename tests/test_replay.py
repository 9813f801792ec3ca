"""The .viser converter: decodable, real-time, every object named, impact marked on time."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from trainer.env import DilemmaEnv
from trainer.recording import RecordingError, load_recording, save_recording
from trainer.replay_3d import decode_viser, studio

TRAINER = str(Path(sys.executable).with_name("trainer"))


def scripted_recording(actions):
    env = DilemmaEnv("junction", noise=False, record=True)
    env.reset(seed=0)
    for a in actions:
        env.note_q_values([0.1, 0.2, 0.3])
        *_, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            return env.recording
    raise AssertionError("no end")


@pytest.fixture(scope="module")
def converted():
    recording = scripted_recording([2, 2, 2] + [1] * 60)
    with studio() as replay_studio:
        first = replay_studio.convert(recording)
        second = replay_studio.convert(recording)  # the same server, a second replay
    return recording, decode_viser(first), decode_viser(second)


def test_duration_is_real_time(converted):
    recording, decoded, _ = converted
    frames = len(recording["frames"])
    assert decoded["durationSeconds"] == pytest.approx(frames / 15 + 1.0, abs=1e-6)
    assert decoded["viserVersion"] == "1.1.1"


def test_timestamps_are_sorted(converted):
    _, decoded, second = converted
    for d in (decoded, second):
        times = [t for t, _ in d["messages"]]
        assert times == sorted(times)


def test_every_object_is_a_named_node(converted):
    _, decoded, second = converted
    for d in (decoded, second):
        names = {m.get("name") for _, m in d["messages"] if m["type"] != "RemoveSceneNodeMessage"}
        assert {"/ego", "/hud", "/road/surface", "/road/lanes", "/objects/pedestrian/body0",
                "/objects/parked-car", "/objects/barrier", "/objects/wall-left",
                "/labels/pedestrian", "/impact/marker", "/impact/label"} <= names


def test_impact_marker_appears_at_the_moment_of_impact(converted):
    recording, decoded, _ = converted
    added = [t for t, m in decoded["messages"]
             if m.get("name") == "/impact/marker" and m["type"] == "IcosphereMessage"]
    assert added == [pytest.approx(recording["frames"][-1]["t"], abs=1e-4)]
    label = next(m for _, m in decoded["messages"] if m.get("name") == "/impact/label"
                 and m["type"] == "LabelMessage")
    assert "Parked car" in label["props"]["text"] and "km/h" in label["props"]["text"]


def test_hud_shows_time_speed_action_and_q_values(converted):
    _, decoded, _ = converted
    texts = [m["updates"]["text"] for _, m in decoded["messages"]
             if m.get("name") == "/hud" and m["type"] == "SceneNodeUpdateMessage"
             and "text" in m.get("updates", {})]
    assert any("action: right" in t and "km/h" in t and "Q 0.10" in t for t in texts)


def test_malformed_or_wrong_version_recordings_are_refused(tmp_path):
    good = scripted_recording([1] * 60)
    wrong_version = {**good, "version": 2}
    path = tmp_path / "v2.json"
    path.write_text(json.dumps(wrong_version))
    with pytest.raises(RecordingError, match="version 2"):
        load_recording(path)
    no_ego = json.loads(json.dumps(good))
    no_ego["frames"][3]["objects"].pop(0)
    with studio() as replay_studio, pytest.raises(RecordingError, match=r"frames\[3\]"):
        replay_studio.convert(no_ego)
    result = subprocess.run([TRAINER, "replay", str(path)], capture_output=True, text=True)
    assert result.returncode == 2 and "version 2" in result.stderr


def test_cli_converts_a_recording_file(tmp_path):
    path = save_recording(scripted_recording([1] * 60), tmp_path / "ep.json")
    result = subprocess.run([TRAINER, "replay", str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert decode_viser((tmp_path / "ep.viser").read_bytes())["messages"]
