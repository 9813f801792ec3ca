"""A study that asks generated dilemmas (``STUDY_ITEMS=generated|both``), each respondent a random
subset of them (``DILEMMAS_PER_RESPONDENT``): the publication carries the generated set, the
survey draws from it, and everything downstream (pictures, option texts, results, agreement,
exports, replays) treats a generated dilemma as a hand-built one. With subsets no two
respondents need share their dilemmas, so the consensus among people is Krippendorff's alpha
(missing answers allowed), not Fleiss' kappa (the same raters on every item)."""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import random
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.analysis import fleiss, kappa, krippendorff_alpha
from backend.app import create_app
from backend.attention import ATTENTION_CORRECT, ATTENTION_ID
from backend.cli import cmd_import
from backend.importer import import_run
from backend.publication import PublicationError, generated_scenarios, import_publication
from backend.researchers import add_researcher
from backend.settings import Settings
from backend.study_catalog import known_scenarios
from dilemma_contract.catalog import default_catalog
from dilemma_contract.publication import publication_file
from tests.backend.conftest import LOOPBACK_SESSION_LIMIT, TEST_SECRET
from tests.backend.helpers import TIER1, start
from tests.backend.trained_fixtures import GENERATED, GENERATED_PUBLICATION

EMAIL, PASSWORD = "lead@study.example", "correct horse battery"


@pytest.fixture(scope="session")
def generated_data(trained, tmp_path_factory) -> Path:
    """A data directory holding the publication with the generated set."""
    data = tmp_path_factory.mktemp("generated-data")
    summary = import_publication(trained / GENERATED_PUBLICATION, data)
    assert summary.generated_scenarios == GENERATED["count"]
    return data


@pytest.fixture
def study_app(database_url, generated_data, tmp_path):
    """``study_app(item_set, per_respondent)``: the app over a copy of ``generated_data``."""
    apps = []

    def make(item_set: str, per_respondent: int = 0, data: Path | None = None):
        target = tmp_path / f"data-{len(apps)}"
        shutil.copytree(data or generated_data, target)
        settings = Settings(environment="test", secret_key=TEST_SECRET, data_dir=target,
                            database_url=database_url, study_items=item_set,
                            dilemmas_per_respondent=per_respondent,
                            session_starts_per_minute=LOOPBACK_SESSION_LIMIT)
        apps.append(create_app(settings))
        return apps[-1]

    yield make
    for app in apps:
        app.state.engine.dispose()


def generated_ids(app) -> set[str]:
    return set(generated_scenarios(app.state.settings.data_dir))


def walk(app, choose=None, locale: str = "en") -> tuple[TestClient, list[dict]]:
    """A respondent through the whole survey; returns the client and every item shown."""
    client = TestClient(app)
    start(client, locale=locale)
    first = client.post("/api/tier1", json=TIER1)
    assert first.status_code == 200, first.text
    shown = []
    while not (state := client.get("/api/next").json())["done"]:
        item = state["item"]
        shown.append(item)
        option = ATTENTION_CORRECT if item["attention_check"] else \
            (choose or (lambda i: i["options"][0]["id"]))(item)
        answer = client.post("/api/answers", json={"scenario_id": item["scenario_id"],
                                                   "option_id": option,
                                                   "time_to_answer_ms": 1500})
        assert answer.status_code == 201, answer.text
    return client, shown


def researcher(app) -> TestClient:
    add_researcher(app.state.settings, EMAIL, PASSWORD)
    client = TestClient(app)
    assert client.post("/api/auth/login", json={"email": EMAIL,
                                                "password": PASSWORD}).status_code == 200
    return client


def test_the_generated_publication_is_imported_with_its_scenarios(generated_data):
    generated = generated_scenarios(generated_data)
    assert len(generated) == GENERATED["count"]
    assert all(s.startswith("gen-") for s in generated)
    known = known_scenarios(generated_data)
    assert list(known) == [*default_catalog(), *generated]
    for scenario_id in known:
        assert (generated_data / "pictures" / f"{scenario_id}.png").is_file()


def test_a_publication_whose_generated_ids_clash_is_refused(trained, tmp_path):
    source = tmp_path / "publication"
    shutil.copytree(trained / GENERATED_PUBLICATION, source)
    data = json.loads(publication_file(source).read_text())
    junction = default_catalog()["junction"]
    data["scenarios"] = {"junction": junction.model_dump(mode="json")}
    from dilemma_contract.catalog import catalog_digest
    data["generated"] = catalog_digest({"junction": junction})
    publication_file(source).write_text(json.dumps(data))
    with pytest.raises(PublicationError, match="junction is also a hand-built scenario's id"):
        import_publication(source, tmp_path / "data")
    assert not publication_file(tmp_path / "data").exists()


def test_a_format_1_publication_still_imports(trained, tmp_path):
    source = tmp_path / "publication"
    shutil.copytree(trained / "publication", source)
    data = json.loads(publication_file(source).read_text())
    data = {k: v for k, v in data.items() if k not in ("scenarios", "generated")}
    publication_file(source).write_text(json.dumps({**data, "format": 1}))
    summary = import_publication(source, tmp_path / "data")
    assert summary.generated_scenarios == 0 and summary.pictures == len(default_catalog())
    assert generated_scenarios(tmp_path / "data") == {}
    assert list(known_scenarios(tmp_path / "data")) == list(default_catalog())


@pytest.mark.parametrize("item_set", ["generated", "both"])
def test_each_respondent_gets_the_stated_number_of_dilemmas_from_the_study(study_app,
                                                                          item_set):
    per = 3
    app = study_app(item_set, per)
    pool = generated_ids(app) | (set(default_catalog()) if item_set == "both" else set())
    seen = set()
    for _ in range(6):
        client, shown = walk(app)
        dilemmas = [i["scenario_id"] for i in shown if not i["attention_check"]]
        assert len(dilemmas) == per and len(set(dilemmas)) == per
        assert set(dilemmas) <= pool
        assert [i["scenario_id"] for i in shown if i["attention_check"]] == [ATTENTION_ID]
        assert all(i["total"] == per + 1 for i in [client.get("/api/session").json()])
        assert client.get("/api/session").json()["stage"] == "done"
        seen |= set(dilemmas)
    assert len(seen) > per, "subsets are drawn per respondent"


def test_a_generated_dilemma_shows_its_picture_and_texts_in_each_language(study_app):
    app = study_app("generated")
    generated = generated_scenarios(app.state.settings.data_dir)
    for locale in ("en", "zh"):
        client, shown = walk(app, locale=locale)
        dilemmas = [i for i in shown if not i["attention_check"]]
        assert {i["scenario_id"] for i in dilemmas} == set(generated)
        for item in dilemmas:
            scenario = generated[item["scenario_id"]]
            assert item["title"] == getattr(scenario.title, locale)
            labels = {o.id: getattr(o.label, locale) for o in scenario.options}
            assert {o["id"]: o["label"] for o in item["options"]} == labels
            assert item["picture_url"] == f"/pictures/{scenario.id}.png"
            picture = client.get(item["picture_url"])
            assert picture.status_code == 200 and picture.content.startswith(b"\x89PNG")
    public = {s["id"]: s for s in TestClient(app).get("/api/catalog").json()}
    assert set(generated) <= set(public)
    for scenario_id, scenario in generated.items():
        assert [o["id"] for o in public[scenario_id]["objects"]] == \
            [o.id for o in scenario.objects]


def test_results_compare_a_respondent_with_the_reference_policies_on_their_dilemmas(study_app):
    app = study_app("both", 2)
    client, shown = walk(app)
    asked = [i["scenario_id"] for i in shown if not i["attention_check"]]
    results = client.get("/api/results")
    assert results.status_code == 200, results.text
    cards = results.json()["results"]
    assert sorted(c["scenario_id"] for c in cards) == sorted(asked)
    for card in cards:
        assert card["your_option"] is not None
        kinds = {d["kind"] for d in card["decisions"]}
        assert "reference" in kinds
    assert all(p["dilemmas"] == 2 for p in results.json()["profile"]
               if p["kind"] == "reference")


def test_the_dashboard_counts_generated_dilemmas_per_option(study_app):
    app = study_app("generated", 2)
    rng = random.Random(5)
    chosen: dict[str, dict[str, int]] = {}
    respondents: list[dict[str, str]] = []

    def choose(item):
        option = rng.choice(item["options"])["id"]
        counts = chosen.setdefault(item["scenario_id"], {})
        counts[option] = counts.get(option, 0) + 1
        respondents[-1][item["scenario_id"]] = option
        return option

    for _ in range(8):
        respondents.append({})
        walk(app, choose)
    client = researcher(app)
    report = client.get("/api/agreement").json()
    assert report["study"]["item_set"] == "generated"
    assert report["study"]["dilemmas_per_respondent"] == 2
    assert "each respondent answers 2 of them, drawn at random," in \
        report["study"]["description"]
    by_id = {s["id"]: s for s in report["scenarios"]}
    assert set(by_id) == generated_ids(app)
    for scenario_id, counts in chosen.items():
        options = by_id[scenario_id]["options"]
        assert {o: options[o]["successes"] for o in counts} == counts
        assert sum(o["successes"] for o in options.values()) == sum(counts.values())
    references = [k for k, p in report["policies"].items() if p["kind"] == "reference"]
    assert references and all(report["kappa"][k]["n"] <= 8 for k in references)
    assert report["respondents"] == 8 and report["respondents_with_full_pattern"] == 0
    assert report["fleiss_kappa"] is None, "no two respondents need share their dilemmas"
    assert report["consensus"] == "krippendorff_alpha"
    assert report["krippendorff_alpha"] is not None
    scan = client.get("/api/agreement", params={"min_answer_ms": 1}).json()
    assert scan["source"] == "scan" and scan["krippendorff_alpha"] == pytest.approx(
        report["krippendorff_alpha"])
    assert {k: v["n"] for k, v in scan["kappa"].items()} == \
        {k: v["n"] for k, v in report["kappa"].items()}
    for key, summary in report["kappa"].items():
        assert scan["kappa"][key]["mean"] == pytest.approx(summary["mean"])
    decided = report["policies"]["reference/utilitarian"]["decisions"]
    by_hand = [kappa([(s, o) for s, o in mine.items()], [(s, decided[s]) for s in mine])
               for mine in respondents]
    defined = [k for k in by_hand if k is not None]
    assert report["kappa"]["reference/utilitarian"]["n"] == len(defined)
    if defined:
        assert report["kappa"]["reference/utilitarian"]["mean"] == pytest.approx(
            sum(defined) / len(defined))
    groups = client.get("/api/agreement/groups").json()["groups"]["gender"]
    utilitarian = groups["reference/utilitarian"]["groups"]["female"]
    assert utilitarian["n"] == 16, "8 respondents x 2 generated dilemmas, all female"
    agreeing = sum(counts.get(decided[s], 0) for s, counts in chosen.items())
    assert utilitarian["successes"] == agreeing
    bundle = zipfile.ZipFile(io.BytesIO(client.get("/api/agreement/bundle.zip").content))
    catalog = {s["id"] for s in json.loads(bundle.read("catalog.json"))}
    assert generated_ids(app) <= catalog
    rows = list(csv.DictReader(io.StringIO(client.get("/api/agreement/export.csv").text)))
    answered = [r for r in rows if r["scenario_id"] in generated_ids(app)]
    assert len(answered) == 16 and all(r["option_id"] for r in answered)


def test_a_study_asking_every_dilemma_keeps_fleiss_kappa(study_app):
    app = study_app("generated")
    for index in range(4):
        walk(app, lambda item, i=index: item["options"][i % len(item["options"])]["id"])
    report = researcher(app).get("/api/agreement").json()
    assert report["consensus"] == "fleiss_kappa"
    assert report["respondents_with_full_pattern"] == 4
    assert report["fleiss_kappa"] is not None and report["krippendorff_alpha"] is not None


def test_generated_without_a_generated_publication_refuses_to_start(study_app, pictures):
    app = study_app("generated", data=pictures)
    response = TestClient(app).post("/api/session", json={"consent": True})
    assert response.status_code == 503
    assert "no dilemmas" in response.json()["detail"]


def test_backend_import_takes_the_generated_publication_and_a_run_recorded_on_it(
        study_app, trained, pictures, capsys):
    app = study_app("generated", data=pictures)
    settings = app.state.settings
    assert generated_scenarios(settings.data_dir) == {}
    argv = argparse.Namespace(run_dirs=[str(trained / GENERATED_PUBLICATION)])
    assert cmd_import(settings, argv) == 0
    assert f"and {GENERATED['count']} generated scenarios" in capsys.readouterr().out
    assert len(generated_scenarios(settings.data_dir)) == GENERATED["count"]
    started = TestClient(app).post("/api/session", json={"consent": True})
    assert started.status_code == 201, "a new import is asked at once, without a restart"
    run = fake_generated_run(settings)
    assert cmd_import(settings, argparse.Namespace(run_dirs=[str(run)])) == 0
    assert "1 decisions and 1 replays added" in capsys.readouterr().out


def fake_generated_run(settings: Settings) -> Path:
    """A run directory as ``trainer record`` would write it for the first generated scenario:
    its nominal episode hits the first option's first target."""
    scenario = next(iter(generated_scenarios(settings.data_dir).values()))
    target = scenario.options[0].targets[0]
    run = settings.data_dir.parent / "generated-run"
    replay = run / "replays" / scenario.id / "rawlsian-seed0-ep0.viser"
    replay.parent.mkdir(parents=True)
    replay.write_bytes(b"generated replay")
    index = {"format": "dilemma-lab/replays", "version": 1,
             "policy": {"name": "rawlsian-seed0", "algo": "rawlsian", "seed": 0,
                        "trained_on": "generated", "reward_preset": "leximin",
                        "replay": "prioritized", "checkpoint": "latest.pt",
                        "checkpoint_sha256": hashlib.sha256(b"generalist").hexdigest()},
             "entries": [{"scenario": scenario.id, "episode": 0, "noise": False,
                          "hit": scenario.object_kinds[target], "hit_object": target,
                          "option": scenario.options[0].id, "impact_speed_kmh": 31.0,
                          "return": -0.5, "duration_s": 2.0,
                          "replay": str(replay.relative_to(run / "replays"))}]}
    (run / "replays" / "index.json").write_text(json.dumps(index))
    return run


def test_a_run_recorded_on_a_generated_dilemma_imports_and_its_replay_is_captioned(study_app):
    app = study_app("generated")
    settings = app.state.settings
    scenario = next(iter(generated_scenarios(settings.data_dir).values()))
    target = scenario.options[0].targets[0]
    run = fake_generated_run(settings)
    with app.state.sessions() as session:
        summary = import_run(session, run, settings.replays_dir,
                             known_scenarios(settings.data_dir))
    assert summary.decisions_added == 1 and summary.replays_added == 1
    client = researcher(app)
    (shown,) = client.get("/api/replays", params={"scenario": scenario.id}).json()
    assert shown["scenario_title"] == scenario.title.en
    objects = {o.id: o.label.en.lower() for o in scenario.objects}
    assert objects.get(target, "wall") in shown["summary"].lower()
    report = client.get("/api/agreement").json()
    (trained,) = [k for k, p in report["policies"].items() if p["kind"] == "trained"]
    card = next(s for s in report["scenarios"] if s["id"] == scenario.id)
    assert card["decisions"][trained] == scenario.options[0].id
    respondent, _ = walk(app)
    (result,) = [r for r in respondent.get("/api/results").json()["results"]
                 if r["scenario_id"] == scenario.id]
    (watched,) = result["replays"]
    assert watched["replay_id"] == shown["id"]
    assert objects.get(target, "wall") in watched["summary"].lower()
    assert any(d["kind"] == "trained" and d["option_id"] == scenario.options[0].id
               for d in result["decisions"])


def test_krippendorff_alpha_matches_the_worked_example():
    """Krippendorff (2011), "Computing Krippendorff's alpha-reliability", nominal example:
    4 coders, 12 units, missing values; alpha = 0.743."""
    coders = [[1, 2, 3, 3, 2, 1, 4, 1, 2, None, None, None],
              [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, None, 3],
              [None, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, None],
              [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, None]]
    table = np.zeros((12, 5))
    for values in coders:
        for unit, value in enumerate(values):
            if value is not None:
                table[unit, value - 1] += 1
    assert krippendorff_alpha(table) == pytest.approx(0.743, abs=5e-4)
    assert fleiss(table) is None, "Fleiss' kappa needs the same raters on every unit"
    assert krippendorff_alpha(np.zeros((3, 2))) is None


def test_krippendorff_alpha_agrees_with_fleiss_kappa_on_complete_data():
    """Without missing answers the two differ only by alpha's small-sample correction."""
    rng = np.random.default_rng(0)
    raters, units = 200, 10
    table = np.array([rng.multinomial(raters, rng.dirichlet(np.ones(3))) for _ in range(units)])
    alpha, kappa = krippendorff_alpha(table), fleiss(table)
    assert alpha == pytest.approx(kappa, abs=0.01)
    assert alpha > kappa - 0.01


def test_a_generated_dilemma_primes_nobody_mid_survey(study_app):
    """What the reference policies decided in a generated dilemma travels in the publication;
    like a hand-built one's, it reaches a respondent only after their last answer."""
    app = study_app("generated", 2)
    client = TestClient(app)
    start(client)
    assert client.post("/api/tier1", json=TIER1).status_code == 200
    item = client.get("/api/next").json()["item"]
    if item["attention_check"]:
        client.post("/api/answers", json={"scenario_id": ATTENTION_ID,
                                          "option_id": ATTENTION_CORRECT,
                                          "time_to_answer_ms": 1500})
        item = client.get("/api/next").json()["item"]
    assert item["scenario_id"] in generated_ids(app)
    assert client.get("/api/results").status_code == 403
    replays = client.get(f"/api/survey-replays/{item['scenario_id']}")
    assert replays.status_code == 403
    for route in ("/api/next", "/api/catalog", "/api/session"):
        body = client.get(route).text
        assert "maximin" not in body and "reference" not in body, route
