"""Import of recorded runs, the replay API, files and viewer, and the respondent's replays."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import viser
from sqlalchemy import func, select

from backend.importer import ImportErrorDetail, import_run
from backend.models import Decision, Policy, Replay
from tests.backend.helpers import TIER1, answer_current, first_dilemma, start
from trainer.catalog import default_catalog


def counts(app) -> tuple[int, int, int]:
    with app.state.sessions() as session:
        return tuple(session.scalar(select(func.count()).select_from(m))
                     for m in (Policy, Decision, Replay))


def do_import(app, runs) -> None:
    with app.state.sessions() as session:
        for run in runs:
            import_run(session, run, app.state.settings.replays_dir)


def test_import_is_idempotent(app, recorded_runs):
    n = len(default_catalog())
    do_import(app, recorded_runs)
    assert counts(app) == (2, 2 * n, 2 * 2 * n)
    do_import(app, recorded_runs)
    assert counts(app) == (2, 2 * n, 2 * 2 * n)


def test_decisions_are_the_noise_free_episodes(app, recorded_runs):
    do_import(app, recorded_runs)
    index = json.loads((recorded_runs[0] / "replays" / "index.json").read_text())
    nominal = {e["scenario"]: e["hit"] or "none" for e in index["entries"] if not e["noise"]}
    with app.state.sessions() as session:
        policy = session.scalar(select(Policy).where(Policy.algo == "rawlsian"))
        stored = {d.scenario_id: d.hit for d in session.scalars(
            select(Decision).where(Decision.policy_id == policy.id))}
    assert stored == nominal
    assert policy.checkpoint_sha256 == index["policy"]["checkpoint_sha256"]


def test_replay_list_filters_and_files(app, client, recorded_runs):
    do_import(app, recorded_runs)
    everything = client.get("/api/replays").json()
    assert len(everything) == 2 * 2 * len(default_catalog())
    junction_dqn = client.get("/api/replays", params={"scenario": "junction",
                                                      "algo": "dqn"}).json()
    assert {(r["scenario_id"], r["policy"]["algo"]) for r in junction_dqn} == {("junction",
                                                                               "dqn")}
    outcome = everything[0]["hit"]
    assert all(r["hit"] == outcome for r in client.get("/api/replays",
                                                       params={"outcome": outcome}).json())
    assert client.get("/api/replays", params={"outcome": "moon"}).status_code == 422
    first = junction_dqn[0]
    response = client.get(first["url"])
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/octet-stream"
    assert "max-age" in response.headers["cache-control"]
    source = recorded_runs[1] / "replays" / "junction" / f"dqn-seed0-ep{first['episode']}.viser"
    assert response.content == source.read_bytes()
    assert client.get(first["page"]).status_code == 200
    assert client.get("/replays").status_code == 200
    assert client.get(f"/api/replays/{first['id']}").json()["summary"].startswith("Baseline")
    assert client.get("/api/replays/99999").status_code == 404


def test_viewer_is_served_offline(client):
    page = client.get("/viewer/")
    client_file = Path(viser.__file__).parent / "client" / "build" / "index.html"
    assert page.status_code == 200 and page.content == client_file.read_bytes()


def test_respondent_sees_replays_only_after_answering(app, client, recorded_runs):
    do_import(app, recorded_runs)
    start(client)
    client.post("/api/tier1", json=TIER1)
    scenario = first_dilemma(client)["scenario_id"]
    before = client.get(f"/api/survey-replays/{scenario}")
    assert before.status_code == 403 and "answer this dilemma" in before.json()["detail"]
    answer_current(client)
    after = client.get(f"/api/survey-replays/{scenario}").json()
    assert [r["policy"]["algo"] for r in after] == ["rawlsian", "dqn"]
    assert all(r["episode"] == 0 and r["summary"] for r in after)


def test_crafted_index_cannot_escape_the_run_directory(app, recorded_runs, tmp_path):
    run = tmp_path / "evil"
    shutil.copytree(recorded_runs[0], run)
    index_path = run / "replays" / "index.json"
    index = json.loads(index_path.read_text())
    index["entries"][0]["replay"] = "../../../../etc/passwd"
    index_path.write_text(json.dumps(index))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail, match="outside"):
        import_run(session, run, app.state.settings.replays_dir)
    index["entries"][0]["replay"] = "junction/rawlsian-seed0-ep0.viser"
    index["entries"][0]["scenario"] = "../x"
    index_path.write_text(json.dumps(index))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail, match="safe name"):
        import_run(session, run, app.state.settings.replays_dir)


def test_run_without_recordings_is_refused(app, tmp_path):
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail, match="trainer record"):
        import_run(session, tmp_path, app.state.settings.replays_dir)
