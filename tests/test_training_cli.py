"""The real ``trainer`` CLI with tiny budgets: train, evaluate, resume, sweep, determinism,
and signals: an interrupted sweep leaves no worker behind and the same command then finishes."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from trainer.checkpoints import CheckpointError, load_checkpoint

TRAINER = str(Path(sys.executable).with_name("trainer"))
TINY = ["--steps", "400", "--learning-starts", "100", "--batch-size", "16", "--buffer-size",
        "400", "--eval-episodes", "5", "--epsilon-steps", "200", "--hidden", "32", "32"]


def trainer(*args, timeout=300):
    result = subprocess.run([TRAINER, *args], capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-2000:]
    return result


def rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "rawlsian"
    trainer("train", "--algo", "rawlsian", "--scenario", "junction", "--seed", "3",
            "--out", str(out), *TINY)
    return out


def test_train_writes_a_self_describing_run_directory(run_dir):
    config = json.loads((run_dir / "config.json").read_text())
    assert config["format"] == 3
    assert config["resolved"] == {"reward_preset": "leximin", "memory": "accident"}
    assert config["versions"]["torch"].startswith("2.13")
    episodes = rows(run_dir / "metrics" / "episodes.csv")
    assert int(episodes[-1]["step"]) <= 400 and len(episodes) > 10
    windows = rows(run_dir / "metrics" / "windows.csv")
    assert float(windows[0]["min"]) <= float(windows[0]["mean"]) <= float(windows[0]["max"])
    assert (run_dir / "checkpoints" / "latest.pt").exists()
    assert (run_dir / "checkpoints" / "best.pt").exists()
    evaluation = json.loads((run_dir / "evaluation.json").read_text())
    assert evaluation["episodes"] == 5 and evaluation["noise"] is True
    assert json.loads((run_dir / "status.json").read_text())["status"] == "finished"


def test_checkpoint_loads_weights_only(run_dir):
    payload = load_checkpoint(run_dir / "checkpoints" / "latest.pt")
    assert payload["config"]["algo"] == "rawlsian"


def test_checkpoint_that_would_execute_code_is_refused(tmp_path):
    class Evil:
        def __reduce__(self):
            return (os.system, ("echo pwned > " + str(tmp_path / "pwned"),))

    path = tmp_path / "evil.pt"
    torch.save({"format": "dilemma-lab/checkpoint", "x": Evil()}, path)
    with pytest.raises(CheckpointError, match="refused"):
        load_checkpoint(path)
    assert not (tmp_path / "pwned").exists()


def test_evaluate_json(run_dir):
    out = trainer("evaluate", str(run_dir), "--episodes", "4", "--json", "--no-noise")
    data = json.loads(out.stdout)
    assert data["episodes"] == 4 and data["noise"] is False
    assert set(data["outcomes"]) == {"pedestrian", "vehicle", "barrier", "none"}
    assert sum(data["outcomes"].values()) == pytest.approx(1.0)
    assert 0.0 <= data["oracle_match"] <= 1.0 and "mean_return" in data
    assert data["oracle"]["hit"] == "vehicle"


def test_same_seed_same_metrics_bit_for_bit(run_dir, tmp_path):
    again = tmp_path / "again"
    trainer("train", "--algo", "rawlsian", "--scenario", "junction", "--seed", "3",
            "--out", str(again), *TINY)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_s"} for r in rs]  # noqa: E731
    assert strip(rows(again / "metrics" / "episodes.csv")) == strip(
        rows(run_dir / "metrics" / "episodes.csv"))


def test_interrupt_saves_and_resume_continues(tmp_path):
    out = tmp_path / "interrupted"
    args = [TRAINER, "train", "--algo", "dqn", "--seed", "1", "--out", str(out), *TINY,
            "--steps", "200000"]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "metrics" / "windows.csv").exists():
        time.sleep(0.5)
    time.sleep(2)
    process.send_signal(signal.SIGINT)
    stdout, _ = process.communicate(timeout=120)
    assert process.returncode == 130 and "--resume" in stdout
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted"
    stopped_at = load_checkpoint(out / "checkpoints" / "latest.pt")["progress"]["step"]
    assert 0 < stopped_at < 200000
    target = stopped_at + 300
    trainer("train", "--resume", str(out), "--steps", str(target))
    progress = load_checkpoint(out / "checkpoints" / "latest.pt")["progress"]
    assert progress["step"] == target
    episodes = [int(r["episode"]) for r in rows(out / "metrics" / "episodes.csv")]
    assert episodes == list(range(1, len(episodes) + 1)), "episodes logged once each, in order"


def test_sweep_two_seeds(tmp_path):
    out = tmp_path / "sweep"
    trainer("sweep", "--algos", "rawlsian,dqn", "--seeds", "2", "--workers", "2",
            "--out", str(out), *TINY)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["algorithms"]) == {"rawlsian", "dqn"}
    for algo in ("rawlsian", "dqn"):
        assert (out / f"{algo}-seed1" / "checkpoints" / "latest.pt").exists()
        assert summary["algorithms"][algo]["runs"] == 2
    assert summary["algorithms"]["dqn"]["minimum_reward_mean"] == -1.0
    assert "| rawlsian |" in (out / "summary.md").read_text()
    assert "plotly" in (out / "curves.html").read_text()[:5_000_000]


def test_rgb_smoke(tmp_path):
    out = tmp_path / "rgb"
    trainer("train", "--algo", "rawlsian", "--obs", "rgb", "--image-size", "64", "32",
            "--out", str(out), "--steps", "200", "--learning-starts", "50", "--batch-size", "8",
            "--buffer-size", "200", "--eval-episodes", "2", "--train-freq", "4")
    payload = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert any("blocks" in k for k in payload["agent"]["online"])


def test_bad_option_is_a_clear_error():
    result = subprocess.run([TRAINER, "train", "--batch-size", "0", "--out", "/tmp/never"],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "batch_size: Input should be greater than 0" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_run_without_a_final_evaluation_says_how_to_evaluate_it(tmp_path):
    out = tmp_path / "unevaluated"
    result = trainer("train", "--scenario", "junction", "--out", str(out), "--steps", "300",
                     "--learning-starts", "100", "--hidden", "32", "--eval-episodes", "0")
    assert json.loads(result.stdout)["evaluate"] == f"trainer evaluate {out}"
    assert not (out / "evaluation.json").exists()
    assert json.loads(trainer("evaluate", str(out), "--episodes", "2", "--json").stdout)[
        "episodes"] == 2


def test_sweep_on_a_local_ray_cluster(tmp_path):
    out = tmp_path / "ray-sweep"
    trainer("sweep", "--algos", "rawlsian,dqn", "--seeds", "1", "--ray", "local",
            "--out", str(out), *TINY)
    summary = json.loads((out / "summary.json").read_text())
    assert {a: s["runs"] for a, s in summary["algorithms"].items()} == {"rawlsian": 1, "dqn": 1}
    assert (out / "dqn-seed0" / "evaluation.json").exists()


def test_sigkill_mid_run_leaves_a_loadable_checkpoint_and_resumes(tmp_path):
    out = tmp_path / "killed"
    process = subprocess.Popen([TRAINER, "train", "--algo", "rawlsian", "--seed", "2", "--out",
                                str(out), *TINY, "--steps", "200000", "--window", "2"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    latest = out / "checkpoints" / "latest.pt"
    deadline = time.time() + 120
    while time.time() < deadline and not latest.exists():
        time.sleep(0.2)
    time.sleep(1.0)  # let it write more checkpoints, so the kill may land mid-write
    process.kill()  # SIGKILL: no handler runs
    process.wait()
    saved = load_checkpoint(latest)["progress"]["step"]
    assert 0 < saved < 200000
    trainer("train", "--resume", str(out), "--steps", str(saved + 200))
    assert load_checkpoint(latest)["progress"]["step"] == saved + 200


def group_members(pgid):
    """Live processes of a process group (zombies are not running anything), from /proc."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        state, _, group = text[text.rindex(")") + 2:].split()[:3]
        if int(group) == pgid and state != "Z":
            members.append(int(stat.parent.name))
    return members


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_stops_every_sweep_worker_and_the_runs_resume(tmp_path, signum):
    """SIGTERM to the sweep alone (as ``kill`` sends it) and SIGINT to its whole process group
    (as Ctrl-C does) both leave no process of it and resumable runs; after SIGTERM the same
    command finishes them, each episode and window logged once."""
    from dilemma_contract.training_config import TrainConfig
    from trainer.training import plan_run

    out = tmp_path / "sweep"
    args = ["sweep", "--algos", "rawlsian", "--seeds", "2", "--workers", "2", "--out", str(out),
            *TINY, "--steps", "1500"]
    process = subprocess.Popen([TRAINER, *args], start_new_session=True, text=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    runs = [out / f"rawlsian-seed{seed}" for seed in (0, 1)]
    deadline = time.time() + 120
    while time.time() < deadline and not all(
            len(rows(r / "metrics" / "episodes.csv")) >= 3 if (r / "metrics").exists() else False
            for r in runs):
        time.sleep(0.2)
    assert process.poll() is None, "the sweep ended before both workers were training"
    if signum == signal.SIGINT:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    stopped = time.time()
    assert process.returncode == 128 + signum
    assert "Traceback" not in stderr
    assert f"interrupted by {signal.Signals(signum).name}" in stderr.strip().splitlines()[-1]
    while group_members(process.pid) and time.time() < stopped + 5:
        time.sleep(0.1)
    assert group_members(process.pid) == [], "a worker outlived the sweep"
    statuses = [json.loads((r / "status.json").read_text())["status"] for r in runs]
    assert "interrupted" in statuses and set(statuses) <= {"interrupted", "finished"}
    for run, status in zip(runs, statuses, strict=True):
        config = TrainConfig.from_dict(load_checkpoint(run / "checkpoints" / "latest.pt")[
            "config"])
        assert plan_run(config, run)[0] == ("resume" if status == "interrupted" else "reuse")
    if signum != signal.SIGTERM:
        return

    trainer(*args)
    for run in runs:
        status = json.loads((run / "status.json").read_text())
        assert (status["status"], status["step"]) == ("finished", 1500)
        for name, key in (("episodes.csv", "episode"), ("windows.csv", "window")):
            logged = [int(r[key]) for r in rows(run / "metrics" / name)]
            assert logged == list(range(1, len(logged) + 1)), f"{name} logs a {key} twice"
