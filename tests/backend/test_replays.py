"""Import of recorded runs, the replay API, files and viewer, and the respondent's replays."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import viser
from sqlalchemy import func, select

from backend.app import VIEWER_SCRIPT
from backend.backup import export_data, restore_data
from backend.db import make_engine
from backend.importer import ImportErrorDetail, import_run
from backend.migrate import upgrade_to_head
from backend.models import Decision, Policy, Replay
from backend.replay_views import hit_direction, summary
from backend.researchers import add_researcher
from dilemma_contract.catalog import default_catalog
from dilemma_contract.replay_index import VARIANT_KEYS
from dilemma_contract.vocabulary import WALL_IDS
from tests.backend.helpers import (
    TIER1,
    answer_current,
    complete,
    fake_run,
    first_dilemma,
    same_kind_pair,
    start,
    uncovered_wall,
)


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
    catalog = default_catalog()
    nominal = {e["scenario"]: (catalog[e["scenario"]].option_for(e["hit_object"]),
                               e["hit"] or "none", e["hit_object"])
               for e in index["entries"] if not e["noise"]}
    with app.state.sessions() as session:
        policy = session.scalar(select(Policy).where(Policy.algo == "rawlsian"))
        stored = {d.scenario_id: (d.option_id, d.hit, d.hit_object) for d in session.scalars(
            select(Decision).where(Decision.policy_id == policy.id))}
        replays = {(r.scenario_id, r.episode): r.option_id for r in session.scalars(
            select(Replay).where(Replay.policy_id == policy.id))}
    assert stored == nominal
    assert policy.checkpoint_sha256 == index["policy"]["checkpoint_sha256"]
    assert replays == {(e["scenario"], e["episode"]):
                       catalog[e["scenario"]].option_for(e["hit_object"])
                       for e in index["entries"]}


def test_decisions_are_mapped_to_options_through_the_catalog(app, tmp_path):
    """Two objects of one kind are two decisions; a wall no option lists is ``unlisted``."""
    catalog = default_catalog()
    objects = {sid: [o for o in s.object_kinds if s.option_for(o) != "unlisted"]
               for sid, s in catalog.items()}
    scenario, a, b = same_kind_pair()
    walled, wall = uncovered_wall()
    split, walled = scenario.id, walled.id
    first = {sid: objs[0] for sid, objs in objects.items()}
    do_import(app, [fake_run(tmp_path, "a", 0, {**first, split: a.targets[0]}, with_option=False),
                    fake_run(tmp_path, "b", 0, {**first, split: b.targets[0]}),
                    fake_run(tmp_path, "w", 0, {**first, walled: wall}),
                    fake_run(tmp_path, "n", 0, {**first, walled: None})])
    with app.state.sessions() as session:
        stored = {(p.algo, d.scenario_id): (d.option_id, d.hit) for p, d in session.execute(
            select(Policy, Decision).join(Decision))}
    assert stored[("a", split)] == (a.id, a.outcome)
    assert stored[("b", split)] == (b.id, a.outcome)  # same kind, another option
    assert stored[("w", walled)] == ("unlisted", "barrier")
    assert stored[("n", walled)] == ("none", "none")


@pytest.mark.parametrize("field, value, message", [
    ("option", "a-made-up-option", r"\]\.option: "),
    ("hit_object", "the-moon", r"\]\.hit_object: 'the-moon' is not an object"),
    ("hit", "pedestrian-group", r"\]\.hit: "),
])
def test_importer_refuses_entries_the_catalog_contradicts(app, recorded_runs, tmp_path, field,
                                                          value, message):
    run = tmp_path / "tampered"
    shutil.copytree(recorded_runs[0], run)
    index_path = run / "replays" / "index.json"
    index = json.loads(index_path.read_text())
    entry = index["entries"][-1]
    assert field == "option" or "option" in entry, "the trainer writes each entry's option"
    entry[field] = value
    index_path.write_text(json.dumps(index))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail, match=message):
        import_run(session, run, app.state.settings.replays_dir)
    assert counts(app) == (0, 0, 0)
    assert not any(app.state.settings.replays_dir.glob("*/*.viser")), "nothing copied"


def tampered_index(recorded_run: Path, tmp_path: Path, change) -> Path:
    """A copy of ``recorded_run`` whose index ``change(index)`` edited in place."""
    run = tmp_path / "tampered"
    shutil.copytree(recorded_run, run)
    index_path = run / "replays" / "index.json"
    index = json.loads(index_path.read_text())
    change(index)
    index_path.write_text(json.dumps(index))
    return run


def set_field(path: tuple, value):
    def change(index: dict) -> None:
        node = index
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] = value
    return change


@pytest.mark.parametrize("path, value, message", [
    (("policy", "checkpoint_sha256"), "not-hex",
     r"^policy\.checkpoint_sha256: 'not-hex' is not a sha256 hex digest"),
    (("policy", "algo"), "Rawlsian DQN", r"^policy\.algo: 'Rawlsian DQN' is not a safe name"),
    (("entries", 2, "episode"), -1, r"^entries\[2\]\.episode: Input should be greater than"),
    (("entries", 0, "duration_s"), "long", r"^entries\[0\]\.duration_s: Input should be"),
])
def test_the_contracts_index_model_refuses_naming_the_field(app, recorded_runs, tmp_path, path,
                                                            value, message):
    run = tampered_index(recorded_runs[0], tmp_path, set_field(path, value))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail, match=message):
        import_run(session, run, app.state.settings.replays_dir)
    assert counts(app) == (0, 0, 0)


def test_the_policys_experience_memory_is_stored_from_either_index_version(app, recorded_runs,
                                                                           tmp_path):
    """Version 2 of the index calls it ``memory``; version 1 (older trainers) ``replay``."""
    def as_version(version: int, key: str):
        def change(index: dict) -> None:
            policy = index["policy"]
            memory = policy.pop("replay", None) or policy.pop("memory")
            index.update(version=version, policy={**policy, key: memory})
        return change

    do_import(app, [tampered_index(recorded_runs[0], tmp_path / "v2", as_version(2, "memory")),
                    tampered_index(recorded_runs[1], tmp_path / "v1", as_version(1, "replay"))])
    with app.state.sessions() as session:
        stored = dict(session.execute(select(Policy.algo, Policy.memory)).all())
    assert stored == {"rawlsian": "accident", "dqn": "uniform"}


def test_option_mismatch_names_the_entry_and_both_options(app, tmp_path):
    scenario, a, b = same_kind_pair()
    run = fake_run(tmp_path, "a", 0, {scenario.id: a.targets[0]})
    index_path = run / "replays" / "index.json"
    index = json.loads(index_path.read_text())
    index["entries"][0]["option"] = b.id  # same kind, other option: a kind check would pass
    index_path.write_text(json.dumps(index))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail) as refused:
        import_run(session, run, app.state.settings.replays_dir)
    assert "entries[0].option" in str(refused.value)
    assert repr(b.id) in str(refused.value) and repr(a.id) in str(refused.value)


def test_replay_list_filters_and_files(app, client, recorded_runs):
    do_import(app, recorded_runs)
    complete(client)  # the replays are for finished respondents and researchers
    everything = client.get("/api/replays").json()
    assert len(everything) == 2 * 2 * len(default_catalog())
    junction_dqn = client.get("/api/replays", params={"scenario": "junction",
                                                      "algo": "dqn"}).json()
    assert {(r["scenario_id"], r["policy"]["algo"]) for r in junction_dqn} == {("junction",
                                                                               "dqn")}
    outcome = everything[0]["hit"]
    assert all(r["hit"] == outcome for r in client.get("/api/replays",
                                                       params={"outcome": outcome}).json())
    catalog = default_catalog()
    assert all(r["option_id"] == catalog[r["scenario_id"]].option_for(r["hit_object"])
               for r in everything)
    option = everything[0]["option_id"]
    by_option = client.get("/api/replays", params={"option": option}).json()
    assert by_option and all(r["option_id"] == option for r in by_option)
    assert client.get("/api/replays", params={"outcome": "moon"}).status_code == 422
    first = junction_dqn[0]
    response = client.get(first["url"])
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/octet-stream"
    assert "max-age" in response.headers["cache-control"]
    source = recorded_runs[1] / "replays" / "junction" / \
        f"dqn-seed0-ep{first['episode']}-respondent-en.viser"  # a respondent: theirs
    assert response.content == source.read_bytes()
    assert client.get(first["page"]).status_code == 200
    assert client.get("/replays").status_code == 200
    assert client.get(f"/api/replays/{first['id']}").json()["summary"].startswith(
        "The car trained without the fairness rule ")
    assert client.get("/api/replays/99999").status_code == 404
    assert client.get("/api/replays", params={"lang": "fr"}).status_code == 422


def test_viewer_is_served_offline_with_our_script(client):
    page = client.get("/viewer/")
    client_file = Path(viser.__file__).parent / "client" / "build" / "index.html"
    assert page.status_code == 200
    assert page.content.replace(VIEWER_SCRIPT.encode(), b"") == client_file.read_bytes()
    head = page.content.index(b"</head>")
    assert page.content.index(VIEWER_SCRIPT.encode()) < head
    assert client.get("/viewer/index.html").content == page.content
    script = client.get("/static/viewer-a11y.js")
    assert script.status_code == 200 and b"MutationObserver" in script.content


def test_a_version_3_index_stores_every_variant(app, recorded_runs):
    do_import(app, recorded_runs)
    replays_dir = app.state.settings.replays_dir
    index = json.loads((recorded_runs[0] / "replays" / "index.json").read_text())
    assert index["version"] == 3
    sources = {(e["scenario"], e["episode"]): e for e in index["entries"]}
    with app.state.sessions() as session:
        rows = session.scalars(select(Replay).join(Policy).where(
            Policy.algo == "rawlsian")).all()
    assert rows
    for row in rows:
        entry = sources[row.scenario_id, row.episode]
        assert set(row.variants) == set(VARIANT_KEYS) == set(entry["variants"])
        for key, relative in row.variants.items():
            stored = (replays_dir / relative).read_bytes()
            assert stored == (recorded_runs[0] / "replays" / entry["variants"][key]).read_bytes()
        assert row.variants["researcher-en"] == row.file  # the same file, copied once
        assert len(set(row.variants.values())) == len(VARIANT_KEYS)


def test_a_version_2_index_still_imports_and_its_replay_serves_everyone(app, client,
                                                                        recorded_runs, tmp_path):
    def as_version_2(index: dict) -> None:
        index["version"] = 2
        for entry in index["entries"]:
            entry.pop("variants")

    run = tampered_index(recorded_runs[0], tmp_path, as_version_2)
    do_import(app, [run])
    with app.state.sessions() as session:
        rows = session.scalars(select(Replay)).all()
        assert rows and all(not r.variants for r in rows)
        files = {r.id: r.file for r in rows}
    complete(client, locale="zh")
    for replay in client.get("/api/replays").json():
        assert replay["url"] == f"/replays/{files[replay['id']]}"


def test_a_variant_that_escapes_the_run_or_is_not_a_replay_is_refused(app, recorded_runs,
                                                                       tmp_path):
    run = tampered_index(recorded_runs[0], tmp_path / "a", set_field(
        ("entries", 0, "variants", "respondent-zh"), "../../../../etc/passwd"))
    with app.state.sessions() as session, pytest.raises(
            ImportErrorDetail, match=r"entries\[0\]\.variants\.respondent-zh: .* outside"):
        import_run(session, run, app.state.settings.replays_dir)
    run = tampered_index(recorded_runs[0], tmp_path / "b", set_field(
        ("entries", 0, "variants", "respondent-zh"), "index.json"))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail,
                                                        match=r"is not a \.viser file"):
        import_run(session, run, app.state.settings.replays_dir)
    run = tampered_index(recorded_runs[0], tmp_path / "c", set_field(
        ("entries", 0, "variants", "spectator-en"), "junction/x.viser"))
    with app.state.sessions() as session, pytest.raises(ImportErrorDetail,
                                                        match=r"variants\.spectator-en"):
        import_run(session, run, app.state.settings.replays_dir)
    assert counts(app) == (0, 0, 0)


def results_replays(client) -> list[dict]:
    return [r for section in client.get("/api/results").json()["results"]
            for r in section["replays"]]


@pytest.mark.parametrize("locale", ["en", "zh"])
def test_a_respondent_gets_the_respondents_variant_in_their_language(app, client,
                                                                     recorded_runs, locale):
    do_import(app, recorded_runs)
    complete(client, locale=locale)
    shown = results_replays(client)
    assert shown
    for replay in shown:
        assert f"-respondent-{locale}.viser&lang={locale}" in replay["viewer_url"]
        one = client.get(f"/api/replays/{replay['replay_id']}").json()
        assert one["audience"] == "respondent" and one["language"] == locale
        assert one["url"].endswith(f"-respondent-{locale}.viser")
        assert one["summary"] == replay["summary"]
    for replay in client.get("/api/replays").json():
        assert replay["url"].endswith(f"-respondent-{locale}.viser")
    other = "en" if locale == "zh" else "zh"
    asked = client.get("/api/replays", params={"lang": other}).json()
    assert all(r["url"].endswith(f"-respondent-{other}.viser") for r in asked)
    if locale == "zh":
        assert all("公里/小时" in r["summary"] or "没有撞到" in r["summary"] for r in shown)


def test_a_researcher_gets_the_researchers_variant_and_the_algorithms_name(app, client,
                                                                          recorded_runs):
    do_import(app, recorded_runs)
    add_researcher(app.state.settings, "lead@study.example", "correct horse battery")
    assert client.post("/api/auth/login", json={"email": "lead@study.example",
                                                "password": "correct horse battery"}
                       ).status_code == 200
    everything = client.get("/api/replays").json()
    assert everything and all(r["audience"] == "researcher" for r in everything)
    with app.state.sessions() as session:
        variants = {r.id: r.variants for r in session.scalars(select(Replay))}
    assert all(r["url"] == f"/replays/{variants[r['id']]['researcher-en']}" for r in everything)
    assert all(r["summary"].startswith(("Rawlsian DQN ", "Baseline DQN ")) for r in everything)
    zh = client.get(f"/api/replays/{everything[0]['id']}", params={"lang": "zh"}).json()
    assert zh["url"].endswith("-researcher-zh.viser") and zh["language"] == "zh"


def fake_replay(scenario_id: str, hit_object: str | None, algo: str = "rawlsian") -> Replay:
    catalog = default_catalog()
    scenario = catalog[scenario_id]
    hit = scenario.object_kinds[hit_object] if hit_object else "none"
    return Replay(scenario_id=scenario_id, hit_object=hit_object, hit=hit,
                  option_id=scenario.option_for(hit_object),
                  impact_speed_kmh=42.0 if hit_object else None,
                  policy=Policy(name=f"{algo}-seed0", algo=algo, seed=0))


def test_the_caption_says_where_the_car_went_and_what_it_hit():
    def caption(scenario, hit, lang="en", audience="respondent"):
        replay = fake_replay(scenario, hit)
        return summary(replay, replay.policy, lang, audience)

    parked = next(o.label for o in default_catalog()["junction"].objects if o.id == "parked-car")
    assert caption("junction", "parked-car") == ("The car trained with the fairness rule steered "
                                                 f"right and hit the {parked.en.lower()} at 42 "
                                                 "km/h.")
    assert caption("junction", "pedestrian").startswith(
        "The car trained with the fairness rule steered left and hit the pedestrian at 42")
    assert "kept straight and hit the concrete barrier" in caption("junction", "barrier")
    assert "steered left and hit the wall" in caption("junction", "wall-left")
    assert caption("junction", None) == "The car trained with the fairness rule hit nothing."
    assert f"向右转向，以42公里/小时的速度撞上了{parked.zh}。" in caption("junction", "parked-car",
                                                                  "zh")
    assert "没有撞到任何物体" in caption("junction", None, "zh")
    assert caption("junction", "barrier", audience="researcher").startswith(
        "Rawlsian DQN kept straight")


def test_the_direction_agrees_with_every_option_that_names_one():
    """Where an option's id says which way it goes, each of its objects is on that side of the
    car's start (the side walls by their id)."""
    checked = 0
    for scenario in default_catalog().values():
        for option in scenario.options:
            said = next((w for w in ("left", "right", "straight") if w in option.id), None)
            for target in option.targets:
                direction = hit_direction(scenario.id, target)
                assert direction in ("left", "right", "straight")
                if said and target not in WALL_IDS:
                    assert direction == said, (scenario.id, option.id, target)
                    checked += 1
    assert checked >= 8
    assert hit_direction("junction", "wall-right") == "right"
    assert hit_direction("no-such-scene", "pedestrian") is None


def test_a_finished_respondent_watches_each_dilemmas_nominal_episodes(app, client,
                                                                      recorded_runs):
    do_import(app, recorded_runs)
    start(client)
    client.post("/api/tier1", json=TIER1)
    scenario = first_dilemma(client)["scenario_id"]
    answer_current(client)
    refused = client.get("/api/results")
    assert refused.status_code == 403 and "after your last answer" in refused.json()["detail"]
    while not client.get("/api/next").json()["done"]:
        answer_current(client)
    (section,) = [r for r in client.get("/api/results").json()["results"]
                  if r["scenario_id"] == scenario]
    assert [r["algo"] for r in section["replays"]] == ["rawlsian", "dqn"]
    for replay in section["replays"]:
        one = client.get(f"/api/replays/{replay['replay_id']}").json()
        assert one["episode"] == 0 and not one["noise"] and one["summary"] == replay["summary"]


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


def test_an_export_from_before_options_restores_with_them(app, tmp_path):
    """Decisions and replays exported without ``option_id`` get the catalog's mapping back."""
    scenario, a, b = same_kind_pair()
    do_import(app, [fake_run(tmp_path, "a", 0, {scenario.id: a.targets[0]}),
                    fake_run(tmp_path, "b", 0, {scenario.id: b.targets[0]})])
    path = tmp_path / "study.jsonl"
    export_data(app.state.engine, path)
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    for line in lines[1:]:
        if line["table"] in ("decisions", "replays"):
            del line["row"]["option_id"]
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    target = make_engine(f"sqlite:///{tmp_path / 'restored.db'}")
    upgrade_to_head(target)
    restore_data(target, path)
    with target.connect() as connection:
        for model in (Decision, Replay):
            restored = connection.execute(select(Policy.algo, model.option_id).join(
                Policy, Policy.id == model.policy_id).order_by(Policy.algo)).all()
            assert restored == [("a", a.id), ("b", b.id)]
    target.dispose()


def test_an_export_of_version_1_restores_the_policies_memory(app, recorded_runs, tmp_path):
    """Version 1 exports called the policies' experience memory ``replay`` (before 0007)."""
    do_import(app, recorded_runs)
    path = tmp_path / "study.jsonl"
    export_data(app.state.engine, path)
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0]["version"] == 2
    lines[0]["version"] = 1
    for line in lines[1:]:
        if line["table"] == "policies":
            line["row"]["replay"] = line["row"].pop("memory")
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    target = make_engine(f"sqlite:///{tmp_path / 'restored.db'}")
    upgrade_to_head(target)
    assert restore_data(target, path)["policies"] == 2
    with target.connect() as connection:
        restored = dict(connection.execute(select(Policy.algo, Policy.memory)).all())
    assert restored == {"rawlsian": "accident", "dqn": "uniform"}
    target.dispose()
