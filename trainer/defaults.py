"""The default policies a new installation shows: for every catalog scenario a Rawlsian and a
baseline run, trained once and recorded. A finished run with the same budget is reused; an
unfinished one (interrupted, killed, or of another budget) is resumed when its latest
checkpoint can continue, else restarted in a cleared directory (``training.plan_run``)."""

from __future__ import annotations

from pathlib import Path

from dilemma_contract.catalog import default_catalog
from dilemma_contract.replay_index import INDEX_NAME, ReplayIndex
from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import ALGORITHMS
from trainer.checkpoints import file_sha256
from trainer.policy_recording import record_policy
from trainer.sweep import Job, pending_jobs, run_local, run_name

EVAL_EPISODES = 20


def default_config(algo: str, scenario: str, steps: int) -> TrainConfig:
    return TrainConfig(algo=algo, scenario=scenario, steps=steps, seed=0,
                       eval_episodes=EVAL_EPISODES)


def replays_current(run: Path) -> bool:
    """The run's replays were recorded from its present latest checkpoint, with every audience's
    and language's variant (a missing or unreadable index, or one recorded before variants, is
    recorded again)."""
    try:
        index = ReplayIndex.model_validate_json(
            (run / "replays" / INDEX_NAME).read_text(encoding="utf-8"))
    except (FileNotFoundError, ValueError):
        return False
    return index.policy.checkpoint_sha256 == file_sha256(RunDir(run).latest) and \
        all(entry.variants for entry in index.entries)


def ensure_default_policies(out: Path, steps: int, workers: int,
                            scenarios: list[str] | None = None) -> list[Path]:
    """Train what is not finished (every catalog scenario unless ``scenarios``), then record
    each run whose replays are missing or older than its checkpoint."""
    jobs, runs = [], []
    for scenario in scenarios or list(default_catalog()):
        for algo in ALGORITHMS:
            run = out / scenario / run_name(algo, 0)
            runs.append((scenario, run))
            jobs.append(Job(default_config(algo, scenario, steps), run))
    todo = pending_jobs(jobs)
    if todo:
        print(f"training {len(todo)} default policies ({steps} steps each, {workers} at a time)",
              flush=True)
        run_local(todo, workers)
    for scenario, run in runs:
        if not replays_current(run):
            record_policy(run, [scenario], 1, run / "replays")
    return [run for _, run in runs]
