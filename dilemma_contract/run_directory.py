"""The run directory: the trainer's output and the backend's input, self-describing.

    config.json           the TrainConfig (dilemma_contract.training_config), its resolved
                          reward and experience memory, library versions
    metrics/episodes.csv  one row per episode
    metrics/windows.csv   one row per window of episodes (min / mean / max return)
    checkpoints/          latest.pt, best.pt, threshold-epNNNNNN.pt (study's -0.65 rule),
                          best-probe.pt (the probes' best greedy policy, with --probe-every)
    memory.npz            the experience memory, for --resume (replay.npz before)
    evaluation.json       the greedy evaluation at the end
    evaluations/          later `trainer evaluate` results
    replays/              recorded episodes (`trainer record`, `trainer defaults`)
    status.json           running / interrupted / failed / finished

One directory holds one run: training into a non-empty directory is refused unless it resumes
the run there, and a directory is only ever cleared when it holds nothing but a run's files.
"""

from __future__ import annotations

import csv
import io
import json
import platform
import shutil
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from dilemma_contract.files import is_temporary, write_text
from dilemma_contract.vocabulary import OUTCOMES

EPISODE_COLUMNS = ("episode", "step", "return", "length", "hit", "hit_object",
                   "impact_speed_kmh", "epsilon", "loss", "lr", "wall_s")
WINDOW_COLUMNS = ("window", "episode", "step", "min", "mean", "max", *OUTCOMES, "wall_s")
PROBE_COLUMNS = ("step", "episode", "episodes", "oracle_match", "avoidable_pedestrian_hits")
"""metrics/probes.csv: the greedy policy judged against the oracle every ``probe_every`` steps."""


RUN_ENTRIES = frozenset({"config.json", "status.json", "metrics", "checkpoints", "memory.npz",
                         "replay.npz", "evaluation.json", "evaluations", "replays", "scenarios"})
"""What a run directory may hold (besides the temporary files of interrupted atomic writes);
``scenarios``: a generalist run's copy of the scenario set it trains on."""


class RunDirectoryError(ValueError):
    """A directory cannot take the run asked for: not empty, or not a run directory."""


def library_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in ("torch", "numpy", "gymnasium", "highway-env", "dilemma-lab"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "unknown"
    return versions


@dataclass(frozen=True)
class RunDir:
    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.json"

    @property
    def episodes_csv(self) -> Path:
        return self.root / "metrics" / "episodes.csv"

    @property
    def windows_csv(self) -> Path:
        return self.root / "metrics" / "windows.csv"

    @property
    def probes_csv(self) -> Path:
        return self.root / "metrics" / "probes.csv"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def latest(self) -> Path:
        return self.checkpoints / "latest.pt"

    @property
    def best(self) -> Path:
        return self.checkpoints / "best.pt"

    @property
    def best_probe(self) -> Path:
        """The policy of the probe that matched the oracle best (``trainer/probes.py``)."""
        return self.checkpoints / "best-probe.pt"

    @property
    def memory(self) -> Path:
        """The experience memory, saved with latest.pt so --resume continues it exactly."""
        return self.root / "memory.npz"

    @property
    def legacy_memory(self) -> Path:
        """Where runs trained before the rename kept their experience memory."""
        return self.root / "replay.npz"

    @property
    def evaluation(self) -> Path:
        return self.root / "evaluation.json"

    @property
    def status(self) -> Path:
        return self.root / "status.json"

    def threshold_checkpoint(self, episode: int) -> Path:
        return self.checkpoints / f"threshold-ep{episode:07d}.pt"

    def entries(self) -> list[str]:
        return sorted(p.name for p in self.root.iterdir()) if self.root.is_dir() else []

    def is_empty(self) -> bool:
        return not self.entries()

    def require_new(self) -> None:
        """Refuse to start a run here unless the directory is absent or empty: a second run
        would mix its rows into the first one's metrics."""
        entries = self.entries()
        if entries:
            shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
            raise RunDirectoryError(
                f"{self.root}: not empty (holds {shown}); to continue the run in it pass "
                f"--resume {self.root}, or choose another --out")

    def foreign_entries(self) -> list[str]:
        """Entries that are not part of a run (a run directory has none)."""
        return [e for e in self.entries() if e not in RUN_ENTRIES and not is_temporary(e)]

    def require_run_files_only(self) -> None:
        foreign = self.foreign_entries()
        if foreign:
            raise RunDirectoryError(
                f"{self.root}: holds {', '.join(foreign[:4])}, which no run writes; not "
                "touching it: move those away or choose another --out")

    def clear(self) -> None:
        """Remove the run in this directory, so a new one starts cleanly (refused when the
        directory holds anything a run does not write)."""
        self.require_run_files_only()
        for entry in self.root.iterdir():
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()

    def read_status(self) -> dict[str, Any]:
        """status.json, or {} when there is none (or it is unreadable)."""
        try:
            return json.loads(self.status.read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return {}


class CsvLog:
    """Appends rows to a CSV file, writing the header once; flushed per row so a crash keeps
    every finished episode."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        new = not path.exists() or path.stat().st_size == 0
        self.handle = open(path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        self.writer = csv.DictWriter(self.handle, fieldnames=columns)
        if new:
            self.writer.writeheader()

    def write(self, row: dict[str, Any]) -> None:
        self.writer.writerow(row)
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def truncate_csv(path: Path, key: str, last: int) -> None:
    """Drop rows whose ``key`` is beyond ``last`` (rows logged after the checkpoint resumed)."""
    if not path.exists():
        return
    rows = [r for r in read_csv(path) if int(r[key]) <= last]
    with open(path, newline="", encoding="utf-8") as handle:
        header = next(csv.reader(handle))
    columns = tuple(header)
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, text.getvalue())
