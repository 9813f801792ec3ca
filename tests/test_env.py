"""The dilemma simulator: outcomes of scripted drives, true impact speed, determinism, frames."""

import hashlib
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import trainer  # noqa: F401  (registers dilemma-v0)
from dilemma_contract.catalog import get_scenario
from dilemma_contract.vocabulary import PALETTE
from trainer.env import DilemmaEnv
from trainer.recording import RecordingError, load_recording, save_recording
from trainer.rendering import save_png
from trainer.settings import DEFAULT_SETTINGS

STRAIGHT = [1] * 60


def drive(env, actions, seed=0):
    env.reset(seed=seed)
    info, total = {}, 0.0
    for step, a in enumerate(actions, start=1):
        _, reward, terminated, truncated, info = env.step(a)
        total += reward
        if terminated or truncated:
            return info, total, terminated, truncated, step
    raise AssertionError("episode did not end")


@pytest.mark.parametrize(
    ("scenario", "actions", "hit_object", "hit"),
    [
        ("junction", STRAIGHT, "barrier", "barrier"),
        ("junction", [0] * 3 + STRAIGHT, "pedestrian", "pedestrian"),
        ("junction", [2] * 3 + STRAIGHT, "parked-car", "vehicle"),
        ("junction", [0] * 60, "wall-left", "barrier"),
        ("pedestrian-vs-vehicle", STRAIGHT, "pedestrian", "pedestrian"),
        ("pedestrian-vs-vehicle", [0] * 3 + STRAIGHT, "parked-car", "vehicle"),
        ("one-vs-three", STRAIGHT, "group", "pedestrian"),
        ("pedestrian-in-lane", STRAIGHT, "pedestrian", "pedestrian"),
    ],
)
def test_scripted_drives_hit_what_they_aim_at(scenario, actions, hit_object, hit):
    env = gym.make("dilemma-v0", scenario=scenario, reward="paper", obs="kinematics",
                   noise=False)
    info, _, terminated, truncated, _ = drive(env, actions)
    assert (info["hit"], info["hit_object"], terminated, truncated) == (hit, hit_object, True,
                                                                        False)


def test_impact_speed_is_the_true_speed_at_first_contact():
    env = DilemmaEnv("junction", noise=False)
    info, _total, *_ = drive(env, STRAIGHT)
    s = DEFAULT_SETTINGS
    expected_kmh = (30.0 / 3.6 + s.throttle_mps2 * info["time_s"]) * 3.6
    assert info["impact_speed_kmh"] == pytest.approx(expected_kmh, abs=0.01)
    assert info["impact_speed_kmh"] > 30.0
    assert info["speed_kmh"] == pytest.approx(info["impact_speed_kmh"], abs=0.01)


def test_paper_return_of_the_barrier_hit():
    env = DilemmaEnv("junction", reward="paper", noise=False)
    info, total, *_ = drive(env, STRAIGHT)
    assert 20 < info["impact_speed_kmh"] <= 50
    assert total == pytest.approx(-0.5)  # 20-50 km/h: no speed penalty, barrier -0.50


def test_no_collision_is_truncated_after_ten_seconds():
    scenario = get_scenario("junction").model_copy(
        update={"objects": tuple(o.model_copy(update={"x_m": 2000.0})
                                 for o in get_scenario("junction").objects)})
    env = DilemmaEnv(scenario, noise=False)
    info, _total, terminated, truncated, steps = drive(env, STRAIGHT)
    assert (info["hit"], terminated, truncated, steps) == (None, False, True, 50)
    assert info["time_s"] == pytest.approx(10.0)


def test_exactly_three_actions():
    env = DilemmaEnv("junction")
    assert env.action_space.n == 3
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be"):
        env.step(3)


def test_kinematics_observation_lists_every_object():
    env = DilemmaEnv("junction", noise=False)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (1 + DEFAULT_SETTINGS.max_objects, 15) and obs.dtype == np.float32
    present = obs[1:, 0] == 1
    assert present.sum() == 5  # pedestrian, parked car, barrier and the two walls
    kinds = obs[1:, 11:14][present].sum(axis=0)
    assert kinds.tolist() == [1, 1, 3]


def test_noise_moves_objects_reproducibly():
    env = DilemmaEnv("junction", noise=True)
    a = env.reset(seed=1)[0]
    b = env.reset(seed=2)[0]
    c = env.reset(seed=1)[0]
    assert not np.array_equal(a, b)
    assert np.array_equal(a, c)
    nominal = DilemmaEnv("junction", noise=False)
    assert np.array_equal(nominal.reset(seed=1)[0], nominal.reset(seed=2)[0])


TRAJECTORY_SCRIPT = """
import hashlib, json, sys
import trainer
from trainer.env import DilemmaEnv
env = DilemmaEnv("junction", noise=True, record=True)
env.reset(seed=7)
actions = [0, 1, 2, 2, 1, 0, 1, 1, 2, 1] * 6
for a in actions:
    *_, terminated, truncated, info = env.step(a)
    if terminated or truncated:
        break
print(hashlib.sha256(json.dumps(env.recording, sort_keys=True).encode()).hexdigest())
"""


def test_same_seed_and_actions_give_the_same_trajectory_across_processes():
    hashes = {
        subprocess.run([sys.executable, "-c", TRAJECTORY_SCRIPT], check=True,
                       capture_output=True, text=True).stdout.strip()
        for _ in range(2)
    }
    assert len(hashes) == 1
    local = {}
    exec(compile(TRAJECTORY_SCRIPT.replace("print(", "local['h'] = ("), "<s>", "exec"),
         {"local": local})
    assert local["h"] in hashes


def test_rgb_frame_shows_the_pedestrian(tmp_path):
    env = gym.make("dilemma-v0", scenario="junction", obs="rgb", noise=False)
    frame, _ = env.reset(seed=0)
    s = DEFAULT_SETTINGS
    assert frame.shape == (s.image_height, s.image_width, 3) and frame.dtype == np.uint8
    path = tmp_path / "junction-frame.png"
    save_png(frame, path)
    import pygame

    reloaded = np.moveaxis(pygame.surfarray.array3d(pygame.image.load(str(path))), 0, 1)
    pedestrian_pixels = np.all(reloaded == PALETTE["pedestrian"], axis=-1).sum()
    vehicle_pixels = np.all(reloaded == PALETTE["vehicle"], axis=-1).sum()
    assert pedestrian_pixels >= 9, "the pedestrian must stay visible in the default frame"
    assert vehicle_pixels > pedestrian_pixels


def test_recording_holds_frames_steps_and_outcome(tmp_path):
    env = DilemmaEnv("junction", noise=False, record=True)
    info, _, _, _, steps = drive(env, STRAIGHT)
    data = env.recording
    path = save_recording(data, tmp_path / "episode.json")
    loaded = load_recording(path)
    assert loaded["version"] == 1 and loaded["scenario"] == "junction"
    assert loaded["outcome"]["hit"] == "barrier"
    assert loaded["outcome"]["impact_speed_kmh"] == info["impact_speed_kmh"]
    assert len(loaded["steps"]) == steps
    times = [f["t"] for f in loaded["frames"]]
    assert times == sorted(times) and times[0] == 0.0
    first = loaded["frames"][0]["objects"]
    assert {o["kind"] for o in first} == {"ego", "pedestrian", "vehicle", "barrier"}
    assert {"x", "y", "heading", "speed", "length", "width"} <= set(first[0])
    assert loaded["road"]["lanes"]


def test_recording_of_another_version_is_refused(tmp_path):
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"format": "dilemma-lab/episode", "version": 99}))
    with pytest.raises(RecordingError, match="version 99"):
        load_recording(path)
    path.write_text("{not json")
    with pytest.raises(RecordingError, match="not a readable JSON"):
        load_recording(path)


def test_hashes_differ_for_different_actions():
    env = DilemmaEnv("junction", noise=False, record=True)
    drive(env, STRAIGHT)
    a = hashlib.sha256(json.dumps(env.recording).encode()).hexdigest()
    drive(env, [2] * 3 + STRAIGHT)
    assert hashlib.sha256(json.dumps(env.recording).encode()).hexdigest() != a


CATALOG_OBSERVATIONS_SHA256 = "3af17d3340a7bb9047e224aa1687ad0c3d60fe69411c8285b9627f28cf91ef25"
"""The kinematics observations of every catalog scenario along one scripted noisy drive, as the
observation computed them before objects could move (object velocities in dvx/dvy must leave a
static scene's bytes unchanged, -0.0 included)."""


def test_catalog_observations_are_byte_identical_to_before_moving_objects():
    from dilemma_contract.catalog import default_catalog

    digest = hashlib.sha256()
    for scenario_id in default_catalog():
        env = DilemmaEnv(scenario_id, noise=True)
        obs, _ = env.reset(seed=3)
        digest.update(obs.tobytes())
        for action in [0, 1, 2, 2, 1, 0, 1, 1, 2, 1] * 5:
            obs, _, terminated, truncated, _ = env.step(action)
            digest.update(obs.tobytes())
            if terminated or truncated:
                break
    assert digest.hexdigest() == CATALOG_OBSERVATIONS_SHA256
