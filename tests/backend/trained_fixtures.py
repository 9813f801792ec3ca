"""What the service's tests read from the trainer, built once by the trainer's own commands:
its publication (pictures, reference decisions), a second publication that also carries a small
generated set (``GENERATED``) and two tiny recorded runs.

The service's tests run where no trainer is installed: ``make test`` builds these with the
trainer first (``python -m tests.backend.trained_fixtures DIR``) and hands the folder over in
``DILEMMA_TEST_FIXTURES``. Without it, the tests build them here (the trainer must be installed).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from dilemma_contract.replay_index import INDEX_VERSION

FIXTURES_VARIABLE = "DILEMMA_TEST_FIXTURES"
ALGORITHMS = ("rawlsian", "dqn")
GENERATED = {"family": "default", "count": 4, "seed": 7}
"""The generated set of the second publication (a few seconds to generate and publish)."""
GENERATED_PUBLICATION = "publication-generated"
TINY_TRAIN = ["--steps", "300", "--learning-starts", "100", "--batch-size", "16",
              "--buffer-size", "300", "--eval-episodes", "2", "--hidden", "32", "32"]


def trainer_command() -> str:
    trainer = shutil.which("trainer", path=str(Path(sys.executable).parent)) or \
        shutil.which("trainer")
    if trainer is None:
        raise RuntimeError(f"no trainer installed here and {FIXTURES_VARIABLE} is not set; "
                           "build the fixtures with `python -m tests.backend.trained_fixtures "
                           f"DIR` where the trainer is, then set {FIXTURES_VARIABLE}=DIR")
    return trainer


def build(root: Path) -> Path:
    """Publish and train + record the two runs under ``root`` (nothing rebuilt that exists; a
    run recorded with an older replay index is recorded again, not retrained)."""
    trainer = trainer_command()
    root.mkdir(parents=True, exist_ok=True)
    if not (root / "publication" / "publication.json").exists():
        subprocess.run([trainer, "publish", "--out", str(root / "publication")], check=True,
                       capture_output=True)
    if not (root / GENERATED_PUBLICATION / "publication.json").exists():
        generated = root / "generated"
        if not (generated / "index.json").exists():
            subprocess.run([trainer, "generate", "--quiet", "--out", str(generated),
                            *(f"--{k}={v}" for k, v in GENERATED.items())], check=True,
                           capture_output=True)
        subprocess.run([trainer, "publish", "--out", str(root / GENERATED_PUBLICATION),
                        "--generated", str(generated)], check=True, capture_output=True)
    for algo in ALGORITHMS:
        out = root / "runs" / algo
        if recorded_version(out) >= INDEX_VERSION:
            continue
        if not (out / "checkpoints").is_dir():
            subprocess.run([trainer, "train", "--algo", algo, "--out", str(out), *TINY_TRAIN],
                           check=True, capture_output=True)
        subprocess.run([trainer, "record", str(out), "--all", "--episodes", "2"], check=True,
                       capture_output=True)
    return root


def recorded_version(run: Path) -> int:
    """The version of ``run``'s replay index; 0 when it has none."""
    try:
        return int(json.loads((run / "replays" / "index.json").read_text())["version"])
    except (FileNotFoundError, ValueError, KeyError, TypeError):
        return 0


def fixtures(scratch: Path) -> Path:
    """The built fixtures: those handed over in the environment, else built in ``scratch``."""
    given = os.environ.get(FIXTURES_VARIABLE)
    return Path(given) if given else build(scratch)


if __name__ == "__main__":
    print(build(Path(sys.argv[1])))
