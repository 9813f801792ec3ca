"""The default policies a new installation shows: for every catalog scenario a Rawlsian and a
baseline run, trained once (reused when already finished with the same budget) and recorded."""

from __future__ import annotations

import json
from pathlib import Path

from trainer.agents.config import ALGORITHMS, TrainConfig
from trainer.catalog import default_catalog
from trainer.record import INDEX_NAME, record_policy
from trainer.rundir import RunDir
from trainer.sweep import run_local, run_name

EVAL_EPISODES = 20


def _finished(run: Path, steps: int) -> bool:
    status = RunDir(run).status
    if not status.exists():
        return False
    data = json.loads(status.read_text())
    return data.get("status") == "finished" and data.get("step") == steps


def ensure_default_policies(out: Path, steps: int, workers: int) -> list[Path]:
    jobs, runs = [], []
    for scenario in default_catalog():
        for algo in ALGORITHMS:
            run = out / scenario / run_name(algo, 0)
            runs.append((scenario, run))
            if not _finished(run, steps):
                config = TrainConfig(algo=algo, scenario=scenario, steps=steps, seed=0,
                                     eval_episodes=EVAL_EPISODES)
                jobs.append((config.to_dict(), str(run)))
    if jobs:
        print(f"training {len(jobs)} default policies ({steps} steps each, {workers} at a time)")
        run_local(jobs, workers)
    for scenario, run in runs:
        if not (run / "replays" / INDEX_NAME).exists():
            record_policy(run, [scenario], 1, run / "replays")
    return [run for _, run in runs]
