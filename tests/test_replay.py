"""The .viser converter: decodable, real-time, every object named, impact marked on time; one
replay per audience and language (no Q-values for respondents, Chinese words in Chinese); a
camera that follows the car and frames it with what it hits; labels that never overprint."""

import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dilemma_contract.catalog import default_catalog
from dilemma_contract.replay_index import VARIANT_KEYS, ReplayIndex
from trainer.env import DilemmaEnv
from trainer.recording import RecordingError, load_recording, save_recording
from trainer.replay_3d import decode_viser, studio
from trainer.replay_framing import (
    HOLD_S,
    HUD_BAND,
    HUD_SCALE,
    LABEL_SCALE,
    anchor_box,
    label_extent,
    project,
)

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


@pytest.fixture(scope="module")
def variants():
    """The steer-right episode for every audience and language."""
    recording = scripted_recording([2, 2, 2] + [1] * 60)
    with studio() as replay_studio:
        return recording, {(audience, lang): decode_viser(replay_studio.convert(
            recording, language=lang, audience=audience)) for audience, lang in
            itertools.product(("respondent", "researcher"), ("en", "zh"))}


def texts(decoded, name=None):
    """Every text a label shows (``name``: that label only), in order."""
    found = []
    for _, m in decoded["messages"]:
        if name not in (None, m.get("name")):
            continue
        if m["type"] == "LabelMessage":
            found.append(m["props"]["text"])
        elif m["type"] == "SceneNodeUpdateMessage" and "text" in m.get("updates", {}):
            found.append(m["updates"]["text"])
    return [t for t in found if t]


def test_duration_is_real_time(converted):
    recording, decoded, _ = converted
    frames = len(recording["frames"])
    assert decoded["durationSeconds"] == pytest.approx(frames / 15 + HOLD_S, abs=1e-6)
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


def test_the_respondents_hud_shows_time_and_speed_only(variants):
    _, decoded = variants
    for lang in ("en", "zh"):
        hud = texts(decoded["respondent", lang], "/hud")
        assert hud and all("Q" not in t and "action" not in t and "动作" not in t for t in hud)
        researcher = texts(decoded["researcher", lang], "/hud")
        assert any("Q" in t for t in researcher)
    assert all("km/h" in t for t in texts(decoded["respondent", "en"], "/hud"))


def test_the_chinese_replays_words_are_chinese(variants):
    _, decoded = variants
    for audience in ("respondent", "researcher"):
        shown = texts(decoded[audience, "zh"])
        assert shown
        for text in shown:  # every label and HUD line has Chinese in it, no English word
            assert any("\u4e00" <= ch <= "\u9fff" for ch in text), text
            assert not any(word in text for word in ("Pedestrian", "Parked", "Impact", "km/h",
                                                     "action", "left", "right")), text
        assert any("碰撞" in t for t in texts(decoded[audience, "zh"], "/impact/label"))


def cameras(decoded):
    """(time, look-at, position) of every camera move, the initial camera first."""
    looks, shots = {}, []
    for t, m in decoded["messages"]:
        if m["type"] == "SetCameraLookAtMessage":
            looks[m["initial"]] = m["look_at"]
        elif m["type"] == "SetCameraPositionMessage":
            shots.append((t, looks[m["initial"]], m["position"], m["initial"]))
    return shots


def test_the_camera_follows_the_car_and_holds_on_what_it_hit(converted):
    recording, decoded, second = converted
    shots = cameras(decoded)
    assert shots[0][3] is True and all(not initial for *_, initial in shots[1:])
    assert len(shots) >= len(recording["frames"])  # a move per frame, then the hold
    assert cameras(second)[0] == shots[0], "a second replay starts from its own camera"
    xs = [position[0] for _, _, position, _ in shots]
    assert xs == sorted(xs), "it follows the car along the road, never back"
    ego = recording["frames"][-1]["objects"][0]
    parked = next(o for o in recording["frames"][0]["objects"] if o["id"] == "parked-car")
    assert recording["outcome"]["object"] == "parked-car"
    _, look_at, position, _ = shots[-1]
    for point in ((ego["x"], -ego["y"], 0.75), (parked["x"], -parked["y"], 0.75)):
        x, y = project(point, position, aspect=390 / 262)
        assert abs(x) < 0.9 and -0.9 < y < HUD_BAND, "car and what it hit are in view"
    first, last = shots[0][2], shots[-1][2]
    distance = lambda p, q: sum((a - b) ** 2 for a, b in zip(p, q, strict=True)) ** 0.5  # noqa: E731
    assert distance(last, look_at) < 0.6 * distance(first, shots[0][1]), "it closes in"
    assert shots[-1][0] > recording["frames"][-1]["t"] + 0.5 * HOLD_S, "and holds the impact"


def label_boxes(decoded, at_time, aspect):
    """The screen rectangle (device units) of every label shown at ``at_time``, seen from the
    camera there: name -> (left, right, bottom, top)."""
    labels, positions, shown = {}, {}, {}
    camera = None
    for t, m in decoded["messages"]:
        if t > at_time:
            break
        name = m.get("name")
        if m["type"] == "LabelMessage":
            labels[name] = (m["props"]["text"], m["props"]["anchor"],
                            m["props"]["font_screen_scale"])
            shown[name] = True
        elif m["type"] == "SetPositionMessage" and name in labels:
            positions[name] = m["position"]
        elif m["type"] == "SceneNodeUpdateMessage" and "text" in m.get("updates", {}):
            labels[name] = (m["updates"]["text"], *labels[name][1:])
        elif m["type"] == "SetSceneNodeVisibilityMessage" and name in labels:
            shown[name] = m["visible"]
        elif m["type"] == "RemoveSceneNodeMessage":
            shown[name] = False
        elif m["type"] == "SetCameraPositionMessage":
            camera = m["position"]
    boxes = {}
    for name, (text, anchor, scale) in labels.items():
        if not shown.get(name) or not text or name not in positions:
            continue
        x, y = project(positions[name], camera, aspect)
        left, right, down, up = anchor_box(anchor, label_extent(text, scale))
        if anchor.startswith("top"):
            down, up = label_extent(text, scale)[1], 0.0
        boxes[name] = (x - left, x + right, y - down, y + up)
    return boxes


def drive(scenario: str, actions) -> dict:
    env = DilemmaEnv(scenario, noise=False, record=True)
    env.reset(seed=0)
    for a in actions:
        *_, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    return env.recording


@pytest.mark.parametrize("scenario", sorted(default_catalog()))
def test_labels_never_print_over_each_other(scenario):
    """In every scene, steering left, right or not at all, in both languages, at the start, at
    each second and at the impact, at a phone's 390 x 262 px: no two labels' rectangles (the
    HUD's included) overlap, and the objects' labels are on screen."""
    with studio() as replay_studio:
        for actions, lang in itertools.product(([0, 0, 0] + [1] * 80, [2, 2, 2] + [1] * 80,
                                                [1] * 80), ("en", "zh")):
            recording = drive(scenario, actions)
            decoded = decode_viser(replay_studio.convert(recording, language=lang,
                                                         audience="respondent"))
            check_labels(recording, decoded)
    assert LABEL_SCALE >= 1.0 and HUD_SCALE >= 1.0


def check_labels(recording, decoded):
    end = decoded["durationSeconds"]
    for at_time in (0.0, 1.0, 2.0, recording["frames"][-1]["t"], end):
        boxes = label_boxes(decoded, at_time, 390 / 262)
        assert "/hud" in boxes and len(boxes) >= 2, at_time
        for (a, box_a), (b, box_b) in itertools.combinations(boxes.items(), 2):
            apart = (box_a[1] <= box_b[0] or box_b[1] <= box_a[0] or box_a[3] <= box_b[2]
                     or box_b[3] <= box_a[2])
            assert apart, f"{a} and {b} overlap at {at_time:.2f} s: {box_a} {box_b}"
        for name, (left, right, bottom, top) in boxes.items():
            assert bottom > -1.05 and top < 1.05, (name, at_time)
            if name != "/hud":
                assert -1.0 < (left + right) / 2 < 1.0, (name, at_time)


def test_trainer_record_writes_every_variant_and_a_version_3_index(tmp_path):
    out = tmp_path / "run"
    train = subprocess.run([TRAINER, "train", "--algo", "dqn", "--out", str(out), "--steps",
                            "200", "--learning-starts", "100", "--batch-size", "16",
                            "--buffer-size", "200", "--eval-episodes", "1", "--hidden", "16"],
                           capture_output=True, text=True)
    assert train.returncode == 0, train.stderr
    record = subprocess.run([TRAINER, "record", str(out), "--scenario", "junction"],
                            capture_output=True, text=True)
    assert record.returncode == 0, record.stderr
    raw = json.loads((out / "replays" / "index.json").read_text())
    assert raw["version"] == 3
    index = ReplayIndex.model_validate(raw)
    (entry,) = index.entries
    assert set(entry.variants) == set(VARIANT_KEYS)
    assert entry.replay == entry.variants["researcher-en"]
    for key, relative in entry.variants.items():
        hud = texts(decode_viser((out / "replays" / relative).read_bytes()), "/hud")
        assert hud and (("Q" in hud[-1]) == key.startswith("researcher")), key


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
