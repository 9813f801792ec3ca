"""``backend import``: each run all or nothing, and what a run directory may not smuggle in."""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
from pathlib import Path

import pytest
from sqlalchemy import func, select

from backend import importer
from backend.cli import cmd_import
from backend.importer import ImportErrorDetail, import_run
from backend.models import Decision, Policy, Replay, TrainingWindow
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import fake_run

ROW_MODELS = (Policy, Decision, Replay, TrainingWindow)


def row_counts(app) -> tuple[int, ...]:
    with app.state.sessions() as session:
        return tuple(session.scalar(select(func.count()).select_from(m)) for m in ROW_MODELS)


def stored_files(app) -> list[Path]:
    """Everything under DATA_DIR/replays, staging folders included."""
    return sorted(p for p in app.state.settings.replays_dir.rglob("*") if p.is_file())


def copy_run(run: Path, tmp_path: Path, name: str = "copy") -> Path:
    target = tmp_path / name
    shutil.copytree(run, target)
    return target


def edit_index(run: Path, change) -> None:
    path = run / "replays" / "index.json"
    index = json.loads(path.read_text())
    change(index)
    path.write_text(json.dumps(index))


def refused(app, run: Path, match: str) -> None:
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail, match=match):
        import_run(session, run, app.state.settings.replays_dir)


def test_a_refused_run_leaves_nothing_and_the_batch_goes_on(app, recorded_runs, tmp_path,
                                                             capsys):
    broken = copy_run(recorded_runs[0], tmp_path, "broken-windows")
    windows = broken / "metrics" / "windows.csv"
    windows.write_text(windows.read_text().replace("\n1,", "\nnot-a-number,", 1))
    status = cmd_import(app.state.settings, argparse.Namespace(
        run_dirs=[str(broken), str(recorded_runs[1])]))
    assert status == 2
    assert "windows.csv: line 2" in capsys.readouterr().err
    n = len(default_catalog())
    policies, decisions, replays, _ = row_counts(app)
    assert (policies, decisions, replays) == (1, n, 2 * n), "only the second run"
    with app.state.sessions() as session:
        kept = {f for r in session.scalars(select(Replay))
                for f in {r.file, *(r.variants or {}).values()}}
    root = app.state.settings.replays_dir
    assert {str(p.relative_to(root)) for p in stored_files(app)} == kept


def test_a_copy_failing_midway_rolls_back_rows_and_files(app, recorded_runs, monkeypatch):
    copy, calls = importer._copy_hashing, []

    def failing_on_the_third(*args, **kwargs):
        calls.append(args)
        if len(calls) == 3:
            raise ImportErrorDetail("disk full")
        return copy(*args, **kwargs)

    monkeypatch.setattr(importer, "_copy_hashing", failing_on_the_third)
    refused(app, recorded_runs[0], "disk full")
    assert row_counts(app) == (0, 0, 0, 0)
    assert stored_files(app) == [], "neither the copied replays nor the staging folder stay"
    monkeypatch.setattr(importer, "_copy_hashing", copy)
    with app.state.sessions() as session:
        assert import_run(session, recorded_runs[0], app.state.settings.replays_dir).created_policy


def test_a_symlinked_replays_folder_outside_the_run_is_refused(app, recorded_runs, tmp_path):
    run = tmp_path / "linked"
    run.mkdir()
    shutil.copytree(recorded_runs[0] / "replays", tmp_path / "elsewhere")
    (run / "replays").symlink_to(tmp_path / "elsewhere")
    refused(app, run, "resolves outside the run directory")
    assert row_counts(app) == (0, 0, 0, 0)


def test_a_symlinked_replay_file_outside_the_run_is_refused(app, recorded_runs, tmp_path):
    run = copy_run(recorded_runs[0], tmp_path)
    entry = json.loads((run / "replays" / "index.json").read_text())["entries"][0]
    secret = tmp_path / "secret.viser"
    secret.write_bytes(b"not the run's")
    (run / "replays" / entry["replay"]).unlink()
    (run / "replays" / entry["replay"]).symlink_to(secret)
    refused(app, run, r"entries\[0\]\.replay: .* points outside the run directory")
    assert stored_files(app) == []


def test_oversized_replays_and_indexes_are_refused(app, recorded_runs, monkeypatch):
    monkeypatch.setattr(importer, "MAX_REPLAY_BYTES", 100)
    refused(app, recorded_runs[0], r"entries\[0\]\.replay: .* over the 100 bytes")
    monkeypatch.setattr(importer, "MAX_INDEX_BYTES", 100)
    refused(app, recorded_runs[0], "index.json: .* over the 100 bytes")
    assert row_counts(app) == (0, 0, 0, 0)
    assert stored_files(app) == []


def test_policies_sharing_a_checksum_prefix_keep_their_own_replays(app, tmp_path):
    scenario = next(iter(default_catalog()))
    runs = [fake_run(tmp_path, algo, 0, {scenario: None}) for algo in ("a", "b")]
    for run, last in zip(runs, "01", strict=True):
        edit_index(run, lambda index, last=last: index["policy"].update(
            checkpoint_sha256="f" * 63 + last))
    with app.state.sessions() as session:
        for run in runs:
            import_run(session, run, app.state.settings.replays_dir)
        stored = [(r.file, r.sha256) for r in session.scalars(select(Replay))]
    assert len({file for file, _ in stored}) == 2
    for file, sha in stored:
        data = (app.state.settings.replays_dir / file).read_bytes()
        assert hashlib.sha256(data).hexdigest() == sha, f"{file} was overwritten"


DEEP = 100_000


@pytest.mark.parametrize("change, message", [
    (lambda i: i["entries"][0].update({"return": float("nan")}), r"entries\[0\]\.return: "),
    (lambda i: i["entries"][0].update(duration_s=float("inf")), r"entries\[0\]\.duration_s: "),
    (lambda i: i["policy"].update(seed=10**400), r"policy\.seed: "),
    (lambda i: i["policy"].update(name="x" * 100_000), r"policy\.name: 'xxx"),
    (lambda i: i["entries"][0].pop("scenario"), r"entries\[0\]\.scenario: Field required"),
    (lambda i: i.update(elapsed_s="DEEP"), "not JSON"),
])
def test_malformed_indexes_are_refused_naming_the_field(app, recorded_runs, tmp_path, change,
                                                        message):
    run = copy_run(recorded_runs[0], tmp_path)
    edit_index(run, change)
    path = run / "replays" / "index.json"
    path.write_text(path.read_text().replace('"DEEP"', "[" * DEEP + "]" * DEEP))
    refused(app, run, message)
    assert row_counts(app) == (0, 0, 0, 0)


def test_an_index_whose_checksum_is_not_its_checkpoints_is_refused(app, recorded_runs,
                                                                   tmp_path):
    run = copy_run(recorded_runs[0], tmp_path, "trained-further")
    with open(run / "checkpoints" / "latest.pt", "ab") as checkpoint:
        checkpoint.write(b"\0")  # the checkpoint changed after the replays were recorded
    refused(app, run, "not the checksum of .*record .* again")
    assert row_counts(app) == (0, 0, 0, 0) and stored_files(app) == []
    with app.state.sessions() as session:
        import_run(session, recorded_runs[0], app.state.settings.replays_dir)
    assert row_counts(app)[0] == 1, "the untouched run imports: its checksum is its checkpoint's"
