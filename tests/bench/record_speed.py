"""Recording every catalog scenario for two policies (greedy episode, JSON recording and .viser
replay each): wall time in one process and as two CLI commands, against the 30 s floor.

    .venv/bin/python tests/bench/record_speed.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

TRAINER = str(Path(sys.executable).with_name("trainer"))
TINY = ["--steps", "300", "--learning-starts", "100", "--batch-size", "16", "--buffer-size",
        "300", "--eval-episodes", "1"]
FLOOR_S = 30.0


def main() -> None:
    from dilemma_contract.catalog import default_catalog
    from trainer.policy_recording import record_policy

    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for algo in ("rawlsian", "dqn"):
            run = Path(tmp) / algo
            subprocess.run([TRAINER, "train", "--algo", algo, "--out", str(run), *TINY],
                           check=True, capture_output=True)
            runs.append(run)
        scenarios = list(default_catalog())
        started = time.perf_counter()
        total = 0
        for run in runs:
            total += len(record_policy(run, scenarios, 1, run / "replays").entries)
        in_process = time.perf_counter() - started
        started = time.perf_counter()
        for run in runs:
            subprocess.run([TRAINER, "record", str(run), "--all", "--out",
                            str(run / "replays-cli")], check=True, capture_output=True)
        cli = time.perf_counter() - started
    print(f"{total} replays ({len(scenarios)} scenarios x 2 policies): {in_process:.2f} s in one "
          f"process; {cli:.2f} s as two `trainer record --all` commands (with start-up)")
    print(f"floor {FLOOR_S:.0f} s: " + (f"met, {FLOOR_S / cli:.1f}x under it" if cli < FLOOR_S
                                        else f"NOT met, {cli / FLOOR_S:.1f}x over it"))


if __name__ == "__main__":
    main()
