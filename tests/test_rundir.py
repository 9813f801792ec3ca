"""One directory holds one run: a second training is refused, an unfinished run is resumed or
restarted cleanly, a finished one reused; metrics never hold a row twice."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dilemma_contract.run_directory import RunDir, RunDirectoryError
from dilemma_contract.training_config import TrainConfig
from tests.test_random_streams import stop_at
from trainer.checkpoints import load_checkpoint
from trainer.defaults import default_config, ensure_default_policies
from trainer.training import Trainer, ensure_run, plan_run, train_run

TRAINER = str(Path(sys.executable).with_name("trainer"))
TINY = TrainConfig(algo="dqn", scenario="junction", steps=300, learning_starts=100,
                   batch_size=16, buffer_size=300, epsilon_steps=200, hidden=(32, 32),
                   eval_episodes=3)


def tiny(**changes) -> TrainConfig:
    return TINY.with_changes(**changes)


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def column(path: Path, key: str) -> list[int]:
    with open(path, newline="") as handle:
        return [int(row[key]) for row in csv.DictReader(handle)]


def assert_logged_once_each(run: Path) -> None:
    """episodes.csv and windows.csv count 1, 2, 3, ...: no row repeated, none missing."""
    for name, key in (("episodes.csv", "episode"), ("windows.csv", "window")):
        values = column(run / "metrics" / name, key)
        assert values == list(range(1, len(values) + 1)), f"{run.name}/{name}: {values}"


def interrupted(config: TrainConfig, run: Path, at_step: int) -> None:
    """A run stopped as Ctrl-C stops it, at the end of the episode under way at ``at_step``."""
    trainer = Trainer(config, run, show_progress=False)
    stop_at(trainer, at_step)
    assert trainer.train().status == "interrupted"


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("rundir") / "finished"
    train_run(TINY, run, show_progress=False)
    return run


def test_training_again_into_a_used_directory_is_refused_and_changes_nothing(finished):
    before = snapshot(finished)
    result = subprocess.run([TRAINER, "train", "--algo", "dqn", "--steps", "300", "--out",
                             str(finished)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    message = result.stderr.strip()
    assert str(finished) in message and "--resume" in message and "--out" in message
    assert len(message.splitlines()) == 1
    with pytest.raises(RunDirectoryError, match="not empty"):
        train_run(TINY, finished, show_progress=False)
    assert snapshot(finished) == before


def test_an_empty_directory_is_a_new_run(tmp_path):
    assert plan_run(TINY, tmp_path / "absent") == ("start", "new run")
    assert plan_run(TINY, tmp_path)[0] == "start"


def test_resume_continues_the_run(tmp_path):
    run = tmp_path / "run"
    interrupted(TINY, run, 150)
    status = RunDir(run).read_status()
    assert status["status"] == "interrupted" and 150 <= status["step"] < 300
    Trainer(tiny(steps=400), run, resume=True, show_progress=False).train()
    status = RunDir(run).read_status()
    assert (status["status"], status["step"]) == ("finished", 400)
    assert json.loads(RunDir(run).config.read_text())["steps"] == 400
    assert_logged_once_each(run)


def test_resume_refuses_another_configuration(tmp_path):
    run = tmp_path / "run"
    interrupted(TINY, run, 150)
    with pytest.raises(ValueError, match=r"configuration differs.*hidden"):
        Trainer(tiny(hidden=(16,)), run, resume=True, show_progress=False)
    result = subprocess.run([TRAINER, "train", "--resume", str(run), "--lr", "0.1"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and "--lr" in result.stderr


def test_plan_reuses_evaluates_resumes_or_restarts(finished, tmp_path):
    assert plan_run(TINY, finished) == ("reuse", "finished")
    assert plan_run(tiny(eval_episodes=4), finished)[0] == "evaluate"
    assert plan_run(tiny(steps=500), finished)[0] == "resume"  # a longer budget continues
    action, reason = plan_run(tiny(steps=200), finished)
    assert action == "restart" and "more than the 200" in reason
    action, reason = plan_run(tiny(gamma=0.9), finished)
    assert action == "restart" and "gamma" in reason
    action, reason = plan_run(tiny(algo="rawlsian"), finished)
    assert action == "restart" and "algo" in reason and "resolved" in reason
    broken = tmp_path / "no-checkpoint"
    (broken / "metrics").mkdir(parents=True)
    (broken / "metrics" / "episodes.csv").write_text("episode\n1\n")
    assert plan_run(TINY, broken)[0] == "restart"


def test_a_run_trained_without_an_evaluation_is_reused_without_one(tmp_path):
    config = tiny(eval_episodes=0)
    first = ensure_run(config, tmp_path / "run", show_progress=False)
    assert first.action == "start" and first.result.evaluation is None
    assert not RunDir(tmp_path / "run").evaluation.exists()
    again = ensure_run(config, tmp_path / "run", show_progress=False)
    assert (again.action, again.result.evaluation) == ("reuse", None)
    evaluated = ensure_run(tiny(eval_episodes=2), tmp_path / "run", show_progress=False)
    assert evaluated.action == "evaluate" and evaluated.result.evaluation.episodes == 2


def test_a_directory_with_files_no_run_writes_is_never_cleared(tmp_path):
    (tmp_path / "metrics").mkdir()
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(RunDirectoryError, match=r"notes\.txt"):
        plan_run(TINY, tmp_path)
    with pytest.raises(RunDirectoryError, match=r"notes\.txt"):
        RunDir(tmp_path).clear()
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_ensure_run_restarts_a_run_it_cannot_resume_in_a_cleared_directory(tmp_path):
    run = tmp_path / "run"
    interrupted(tiny(hidden=(16,)), run, 150)
    (run / "evaluations").mkdir()
    ensured = ensure_run(TINY, run, show_progress=False)
    assert ensured.action == "restart" and ensured.result.status == "finished"
    assert not (run / "evaluations").exists()
    assert load_checkpoint(RunDir(run).latest)["config"]["hidden"] == (32, 32)
    assert_logged_once_each(run)


def test_defaults_finish_half_finished_runs_without_duplicate_rows(tmp_path):
    """The rawlsian run was interrupted; the baseline's was killed after logging an episode
    past its last checkpoint. Both are resumed, and a second call reuses them untouched."""
    steps = 1200
    rawlsian = tmp_path / "junction" / "rawlsian-seed0"
    interrupted(default_config("rawlsian", "junction", steps), rawlsian, 600)
    baseline = tmp_path / "junction" / "dqn-seed0"
    interrupted(default_config("dqn", "junction", steps), baseline, 300)
    logged = len(column(baseline / "metrics" / "episodes.csv", "episode"))
    with open(baseline / "metrics" / "episodes.csv", "a") as handle:
        handle.write(f"{logged + 1},999,-1,7,barrier,wall-left,30,0.5,,0.0005,9\n")
    RunDir(baseline).status.write_text('{"status": "running", "step": 999}')
    assert [plan_run(default_config(a, "junction", steps), r)[0]
            for a, r in (("rawlsian", rawlsian), ("dqn", baseline))] == ["resume", "resume"]

    runs = ensure_default_policies(tmp_path, steps, workers=2, scenarios=["junction"])
    assert sorted(runs) == sorted([rawlsian, baseline])
    for run in runs:
        assert RunDir(run).read_status()["status"] == "finished"
        assert RunDir(run).read_status()["step"] == steps
        assert_logged_once_each(run)
        assert (run / "replays" / "index.json").exists()

    before = {run: snapshot(run) for run in runs}
    ensure_default_policies(tmp_path, steps, workers=2, scenarios=["junction"])
    assert {run: snapshot(run) for run in runs} == before
