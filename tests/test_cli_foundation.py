"""The real ``trainer`` console script: scenarios, rewards and oracle, text and JSON."""

import json
import subprocess
import sys
from pathlib import Path

TRAINER = str(Path(sys.executable).with_name("trainer"))


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([TRAINER, *args], capture_output=True, text=True, timeout=120)


def test_scenarios_json_lists_ids_titles_and_options():
    out = run("scenarios", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert len(data) >= 8
    junction = next(s for s in data if s["id"] == "junction")
    assert junction["title"]["en"] and junction["options"][0]["outcome"]


def test_rewards_text_marks_non_monotonic_rows():
    out = run("rewards", "--preset", "paper")
    assert out.returncode == 0
    assert "-1.0500" in out.stdout and "not monotonic" in out.stdout


def test_rewards_physics_json_compares_with_paper():
    data = json.loads(run("rewards", "--preset", "physics", "--json").stdout)
    assert data["comparison_with_paper"]["same_ranking_per_band"] == [True, True, True]
    assert data["non_monotonic"] == []


def test_oracle_json():
    out = run("oracle", "--scenario", "junction", "--preset", "paper", "--json")
    data = json.loads(out.stdout)
    assert {"hit", "impact_speed_kmh", "return", "actions"} <= set(data)
    assert data["hit"] == "vehicle"


def test_unknown_scenario_is_a_clear_error():
    out = run("oracle", "--scenario", "moon")
    assert out.returncode == 2 and "unknown scenario 'moon'" in out.stderr


def test_picture_writes_png(tmp_path):
    out = run("picture", "--scenario", "junction", "--out", str(tmp_path))
    assert out.returncode == 0
    assert (tmp_path / "junction.png").read_bytes()[:4] == b"\x89PNG"
