"""The researchers' dashboard: numbers on a seeded database, authorization, exports.

Agreement is computed on options: ``split_study`` puts six respondents and three policies on a
scenario whose two options hit the same kind of object (one pedestrian or three), where comparing
kinds would call every policy 100% in agreement.
"""

from __future__ import annotations

import csv
import io
import json
import zipfile

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.analysis import MIN_EXPECTED_COUNT, MIN_RESPONDENTS_PER_GROUP, group_test
from backend.importer import import_run
from backend.models import Answer, Respondent
from backend.researchers import add_researcher
from dilemma_contract.catalog import default_catalog
from dilemma_contract.vocabulary import UNLISTED
from tests.backend.helpers import (
    TIER1,
    answer_current,
    complete,
    fake_run,
    respond_choosing,
    same_kind_pair,
    start,
    uncovered_wall,
)

EMAIL, PASSWORD = "lead@study.example", "correct horse battery"
ROUTES = ["/api/agreement", "/api/agreement/groups", "/api/agreement/activity",
          "/api/agreement/training", "/api/agreement/export.csv", "/api/agreement/bundle.zip",
          "/vendor/plotly.min.js"]


def option_of_kind(scenario_id: str, kind: str) -> str | None:
    """The last option of the scenario hitting ``kind`` (None if none does)."""
    return {o.outcome: o.id for o in default_catalog()[scenario_id].options}.get(kind)


def respond(app, prefer: str, gender: str = "female", attention_ok: bool = True,
            answer_ms: int = 1500) -> None:
    """A respondent who picks the option hitting ``prefer`` wherever one does."""
    respond_choosing(app, lambda sid: option_of_kind(sid, prefer), gender, attention_ok,
                     answer_ms)


@pytest.fixture
def seeded(app, settings, recorded_runs):
    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, EMAIL, PASSWORD)
    for _ in range(3):
        respond(app, "vehicle", gender="female")
    respond(app, "pedestrian", gender="male")
    respond(app, "barrier", gender="male", answer_ms=200)
    respond(app, "vehicle", attention_ok=False)  # excluded by default
    return app


def researcher(app) -> TestClient:
    client = TestClient(app)
    assert client.post("/api/auth/login", json={"email": EMAIL,
                                                "password": PASSWORD}).status_code == 200
    return client


def test_every_dashboard_route_refuses_anyone_else(seeded):
    anonymous = TestClient(seeded)
    respondent = TestClient(seeded)
    start(respondent)
    for client in (anonymous, respondent):
        for route in ROUTES:
            assert client.get(route).status_code == 401, route
        page = client.get("/dashboard", follow_redirects=False)
        assert page.status_code == 303 and page.headers["location"] == "/dashboard/login"
    forged = TestClient(seeded)
    forged.cookies.set("dl_researcher", "1:9999999999." + "0" * 64)
    assert forged.get("/api/agreement").status_code == 401


def test_login_logout_and_cookie_flags(seeded):
    client = TestClient(seeded)
    response = client.post("/api/auth/login", json={"email": EMAIL, "password": PASSWORD})
    cookie = response.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    assert client.get("/dashboard").status_code == 200
    assert client.get("/api/agreement").status_code == 200
    client.post("/api/auth/logout")
    assert client.get("/api/agreement").status_code == 401


def test_login_attempts_are_rate_limited(seeded):
    client = TestClient(seeded)
    for _ in range(5):
        assert client.post("/api/auth/login", json={"email": EMAIL,
                                                    "password": "wrong"}).status_code == 401
    blocked = client.post("/api/auth/login", json={"email": EMAIL, "password": PASSWORD})
    assert blocked.status_code == 429 and "too many" in blocked.json()["detail"]


def test_agreement_numbers_on_a_seeded_database(seeded):
    data = researcher(seeded).get("/api/agreement").json()
    assert data["respondents"] == 5  # the failed attention check is excluded
    assert data["grain"] == "option"
    junction = next(s for s in data["scenarios"] if s["id"] == "junction")
    vehicle = option_of_kind("junction", "vehicle")
    assert junction["n"] == 5
    assert junction["options"][vehicle]["successes"] == 3
    assert junction["outcomes"]["vehicle"]["successes"] == 3  # the coarse view, still reported
    assert junction["decisions"]["reference/maximin-paper"] == vehicle
    agree = junction["agreement"]["reference/maximin-paper"]
    assert (agree["successes"], agree["n"]) == (3, 5)
    low, high = agree["ci95"]
    assert low < 0.6 < high
    stay = junction["agreement"]["reference/stay-in-lane"]
    assert stay["successes"] == 1  # the one who chose the barrier (straight ahead)
    assert data["fleiss_kappa"] is not None
    assert data["kappa"]["reference/maximin-paper"]["n"] == 5
    trained = [k for k, p in data["policies"].items() if p["kind"] == "trained"]
    assert len(trained) == 2 and "rawlsian/pooled" in data["policies"]


def test_exclusions_change_the_counts(seeded):
    client = researcher(seeded)
    everyone = client.get("/api/agreement", params={"require_attention": False}).json()
    assert everyone["respondents"] == 6
    fast_dropped = client.get("/api/agreement", params={"min_answer_ms": 1000}).json()
    junction = next(s for s in fast_dropped["scenarios"] if s["id"] == "junction")
    assert junction["n"] == 4


def test_groups_activity_and_training(seeded):
    client = researcher(seeded)
    groups = client.get("/api/agreement/groups").json()["groups"]
    by_gender = groups["gender"]["reference/maximin-paper"]
    assert by_gender["groups"]["female"]["n"] == 3 * len(default_catalog())
    assert by_gender["chi2_test"] is not None
    assert by_gender["respondents"] == {"female": 3, "male": 2}
    assert "fewer than 10 respondents" in by_gender["warning"]  # 3 and 2 people
    activity = client.get("/api/agreement/activity").json()
    assert activity["funnel"]["consented"] == 6 and activity["funnel"]["completed"] == 6
    assert activity["funnel"]["passed_attention"] == 5
    assert sum(t["completed"] for t in activity["timeline"]) == 6
    training = client.get("/api/agreement/training").json()
    assert set(training["table6"]) == {"rawlsian/junction", "dqn/junction"}


def test_group_test_warns_at_one_respondent_per_group(app, settings, recorded_runs):
    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, EMAIL, PASSWORD)
    respond(app, "vehicle", gender="female")
    respond(app, "pedestrian", gender="male")
    result = researcher(app).get("/api/agreement/groups").json()["groups"]["gender"][
        "reference/maximin-paper"]
    assert result["respondents"] == {"female": 1, "male": 1}
    assert result["chi2_test"] is not None  # computable, and not to be trusted:
    assert f"fewer than {MIN_RESPONDENTS_PER_GROUP} respondents" in result["warning"]
    assert f"expected counts below {MIN_EXPECTED_COUNT}" in result["warning"]


def test_group_test_warns_only_on_small_samples():
    large = group_test({"female": (300, 500), "male": (200, 500)}, {"female": 50, "male": 50})
    assert large.chi2_test is not None and large.warning is None
    few_people = group_test({"female": (300, 500), "male": (200, 500)},
                            {"female": 50, "male": MIN_RESPONDENTS_PER_GROUP - 1})
    assert "male: 9" in few_people.warning and "expected" not in few_people.warning
    sparse = group_test({"female": (3, 5), "male": (1, 5)})
    assert sparse.warning.startswith("small sample") and "expected counts" in sparse.warning
    assert group_test({"female": (3, 5)}).warning is None  # no test, nothing to warn about


def test_exports(seeded):
    client = researcher(seeded)
    rows = list(csv.DictReader(io.StringIO(client.get("/api/agreement/export.csv").text)))
    assert len(rows) == 6 * (len(default_catalog()) + 1)
    assert {"gender", "option_id", "outcome", "decision:reference/maximin-paper"} <= set(rows[0])
    junction = next(r for r in rows if r["scenario_id"] == "junction")
    assert junction["decision:reference/maximin-paper"] == option_of_kind("junction", "vehicle")
    assert not {"ip", "ip_address", "email", "name"} & {c.lower() for c in rows[0]}
    bundle = zipfile.ZipFile(io.BytesIO(client.get("/api/agreement/bundle.zip").content))
    assert {"answers.csv", "codebook.md", "catalog.json", "policies.json",
            "agreement.json"} <= set(bundle.namelist())
    assert "time_to_answer_ms" in bundle.read("codebook.md").decode()


# --- typed policy references ---------------------------------------------------------------

REF_FIELDS = {"id", "kind", "algo", "trained_on", "seed", "name", "label"}


def find(policies: dict, **fields) -> list[dict]:
    """The policies whose typed fields are ``fields``: how a page finds one (ids are opaque)."""
    return [p for p in policies.values() if all(p[k] == v for k, v in fields.items())]


def test_every_policy_in_a_report_has_a_typed_reference(seeded, settings):
    from backend.publication import reference_decisions

    client = researcher(seeded)
    report = client.get("/api/agreement").json()
    policies = report["policies"]
    for key, policy in policies.items():
        assert set(policy) >= REF_FIELDS and policy["id"] == key and policy["label"]
    (trained,) = find(policies, kind="trained", algo="rawlsian")
    assert (trained["trained_on"], trained["seed"], trained["name"]) == (
        "junction", 0, "rawlsian-seed0")
    assert trained["memory"] == "accident" and trained["label"].startswith("Rawlsian DQN")
    (pooled,) = find(policies, kind="pooled", algo="dqn")
    assert pooled["seed"] is None and pooled["trained_on"] is None
    references = find(policies, kind="reference")
    assert {r["name"] for r in references} == set(reference_decisions(settings.data_dir))
    assert all(r["algo"] is None and r["seed"] is None for r in references)
    keyed = [set(report["kappa"]), set(report["majority_match"])]
    keyed += [set(s["decisions"]) | set(s["agreement"]) for s in report["scenarios"]]
    assert all(keys <= set(policies) for keys in keyed)
    groups = client.get("/api/agreement/groups").json()
    assert set(groups["policies"]) == set(policies)  # pooled too: by their majority decision
    for by_policy in groups["groups"].values():
        assert set(by_policy) == set(groups["policies"])
    training = client.get("/api/agreement/training").json()
    assert set(training["table6"]) == set(training["curves"])
    assert set(training["curves"]) | set(training["algorithm_curves"]) == set(
        training["policies"])
    (rawlsian,) = find(training["policies"], kind="pooled", algo="rawlsian",
                       trained_on="junction")
    assert training["table6"][rawlsian["id"]]["runs"] == 1
    (overall,) = find(training["policies"], kind="pooled", algo="rawlsian", trained_on=None)
    assert overall["id"] in training["algorithm_curves"] and overall["id"] not in training["curves"]
    assert overall["id"] == "rawlsian/pooled"  # the same policy as the agreement report's
    assert training["algorithm_curves"][overall["id"]]["runs"] == 1


def test_the_schema_describes_every_dashboard_route(client):
    schema = client.get("/openapi.json").json()
    for path in ("/api/agreement", "/api/agreement/groups", "/api/agreement/activity",
                 "/api/agreement/training"):
        content = schema["paths"][path]["get"]["responses"]["200"]["content"]
        assert "$ref" in content["application/json"]["schema"], path
    for path, media in (("/api/agreement/export.csv", "text/csv"),
                        ("/api/agreement/bundle.zip", "application/zip")):
        assert media in schema["paths"][path]["get"]["responses"]["200"]["content"]
    assert "$ref" in schema["paths"]["/api/auth/login"]["post"]["responses"]["200"]["content"][
        "application/json"]["schema"]
    reference = schema["components"]["schemas"]["PolicyRef"]
    assert set(reference["properties"]) == REF_FIELDS
    assert reference["properties"]["kind"]["enum"] == ["trained", "pooled", "reference"]


# --- agreement at option grain -------------------------------------------------------------

def trained_key(algo: str) -> str:
    return f"{algo}/{next(iter(default_catalog()))}/seed0"


def hits(override: dict[str, str]) -> dict[str, str]:
    """The first target of each scenario's first option, except where ``override`` says."""
    return {sid: override.get(sid, s.options[0].targets[0])
            for sid, s in default_catalog().items()}


@pytest.fixture
def split_study(app, settings, tmp_path):
    """Six respondents split 4/2 between two options of one kind; policies hitting either of
    them, and one hitting a side wall no option covers."""
    catalog = default_catalog()
    split, a, b = same_kind_pair()
    walled, wall = uncovered_wall()
    runs = [fake_run(tmp_path, "prefers-a", 0, hits({split.id: a.targets[0]})),
            fake_run(tmp_path, "prefers-b", 0, hits({split.id: b.targets[0]})),
            fake_run(tmp_path, "walls", 0, hits({walled.id: wall}))]
    with app.state.sessions() as session:
        for run in runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, EMAIL, PASSWORD)
    answers = []
    for i in range(6):
        def choose(sid, i=i):
            if sid == split.id:
                return a.id if i < 4 else b.id
            options = catalog[sid].options
            return options[i % len(options)].id
        gender = "female" if i % 2 == 0 else "male"
        answers.append((gender, respond_choosing(app, choose, gender=gender)))
    return {"split": split, "a": a, "b": b, "walled": walled, "answers": answers,
            "policy_options": {key: {sid: catalog[sid].option_for(obj)
                                     for sid, obj in run_hits.items()}
                               for key, run_hits in (
                                   (trained_key("prefers-a"), hits({split.id: a.targets[0]})),
                                   (trained_key("prefers-b"), hits({split.id: b.targets[0]})),
                                   (trained_key("walls"), hits({walled.id: wall})))}}


def scenario_of(report: dict, scenario_id: str) -> dict:
    return next(s for s in report["scenarios"] if s["id"] == scenario_id)


def cohen_by_hand(chosen: dict[str, str], decided: dict[str, str]) -> float:
    """Each scenario has categories of its own, so a rater's marginal is 1/n on each category
    it used: p_o = m/n, p_e = m/n**2 for m matching scenarios of n."""
    n = len(decided)
    m = sum(chosen[s] == decided[s] for s in decided)
    po, pe = m / n, m / n**2
    return (po - pe) / (1 - pe)


def fleiss_by_hand(answers: list[dict[str, str]]) -> float:
    """Fleiss (1971) on scenarios x every scenario's own options."""
    catalog = default_catalog()
    columns = [(sid, o.id) for sid, s in catalog.items() for o in s.options]
    table = np.array([[sum(a[sid] == o for a in answers) if sid == row else 0
                       for sid, o in columns] for row in catalog], dtype=float)
    raters = len(answers)
    p_i = ((table**2).sum(axis=1) - raters) / (raters * (raters - 1))
    p_j = table.sum(axis=0) / table.sum()
    pe = (p_j**2).sum()
    return (p_i.mean() - pe) / (1 - pe)


def test_same_kind_options_split_agreement_never_total(split_study, app):
    client = researcher(app)
    study = split_study
    split, a, b = study["split"], study["a"], study["b"]
    report = client.get("/api/agreement").json()
    scenario = scenario_of(report, split.id)
    key_a, key_b = trained_key("prefers-a"), trained_key("prefers-b")
    assert scenario["decisions"][key_a] == a.id and scenario["decisions"][key_b] == b.id
    assert scenario["options"][a.id]["successes"] == 4
    assert scenario["options"][b.id]["successes"] == 2
    agree_a, agree_b = scenario["agreement"][key_a], scenario["agreement"][key_b]
    assert (agree_a["successes"], agree_a["n"]) == (4, 6)
    assert (agree_b["successes"], agree_b["n"]) == (2, 6)
    assert scenario["agreement"]["prefers-a/pooled"]["successes"] == 4
    for key, decision in scenario["decisions"].items():  # no policy agrees with everyone
        if decision is not None and key in scenario["agreement"]:
            assert scenario["agreement"][key]["successes"] < 6, key
    coarse = scenario_of(client.get("/api/agreement", params={"grain": "kind"}).json(),
                         split.id)
    assert coarse["decisions"][key_a] == coarse["decisions"][key_b] == a.outcome
    assert coarse["agreement"][key_a]["successes"] == 6  # what the kind view hides


def test_kappas_by_option_match_hand_computation(split_study, app):
    client = researcher(app)
    answers = [chosen for _, chosen in split_study["answers"]]
    report = client.get("/api/agreement").json()
    coarse = client.get("/api/agreement", params={"grain": "kind"}).json()
    for key, decided in split_study["policy_options"].items():
        expected = np.mean([cohen_by_hand(chosen, decided) for chosen in answers])
        assert report["kappa"][key]["n"] == 6
        assert report["kappa"][key]["mean"] == pytest.approx(expected), key
        assert coarse["kappa"][key]["mean"] != pytest.approx(expected), key
    assert report["fleiss_kappa"] == pytest.approx(fleiss_by_hand(answers))
    assert coarse["fleiss_kappa"] != pytest.approx(report["fleiss_kappa"])


def test_policy_hitting_an_uncovered_wall_agrees_with_nobody(split_study, app):
    walled = split_study["walled"]
    report = researcher(app).get("/api/agreement").json()
    scenario = scenario_of(report, walled.id)
    key = trained_key("walls")
    assert scenario["decisions"][key] == UNLISTED
    assert report["policies"][key]["decisions"][walled.id] == UNLISTED
    assert scenario["agreement"][key]["successes"] == 0
    assert scenario["agreement"][key]["n"] == 6


def test_groups_compare_options(split_study, app):
    key = trained_key("prefers-a")
    decided = split_study["policy_options"][key]
    groups = researcher(app).get("/api/agreement/groups").json()
    assert groups["grain"] == "option"
    for gender in ("female", "male"):
        mine = [chosen for g, chosen in split_study["answers"] if g == gender]
        agree = sum(chosen[s] == decided[s] for chosen in mine for s in decided)
        result = groups["groups"]["gender"][key]["groups"][gender]
        assert (result["successes"], result["n"]) == (agree, len(mine) * len(decided))


def test_exports_carry_option_ids(split_study, app):
    client = researcher(app)
    split, walled = split_study["split"], split_study["walled"]
    key_a, key_w = trained_key("prefers-a"), trained_key("walls")
    rows = list(csv.DictReader(io.StringIO(client.get("/api/agreement/export.csv").text)))
    split_rows = [r for r in rows if r["scenario_id"] == split.id]
    assert len(split_rows) == 6
    assert {r["decision:" + key_a] for r in split_rows} == {split_study["a"].id}
    assert {r["decision:prefers-a/pooled"] for r in split_rows} == {split_study["a"].id}
    assert sorted(r["option_id"] for r in split_rows) == sorted(
        [split_study["a"].id] * 4 + [split_study["b"].id] * 2)
    assert {r["decision:" + key_w] for r in rows if r["scenario_id"] == walled.id} == {UNLISTED}
    bundle = zipfile.ZipFile(io.BytesIO(client.get("/api/agreement/bundle.zip").content))
    with bundle.open("answers.csv") as handle:
        assert list(csv.DictReader(io.TextIOWrapper(handle, "utf-8"))) == rows
    tables = json.loads(bundle.read("agreement.json"))
    assert tables["agreement"]["grain"] == tables["groups"]["grain"] == "option"
    agree = scenario_of(tables["agreement"], split.id)["agreement"][key_a]
    assert (agree["successes"], agree["n"]) == (4, 6)
    policies = json.loads(bundle.read("policies.json"))
    assert policies[key_w]["decisions"][walled.id] == UNLISTED
    codebook = bundle.read("codebook.md").decode()
    assert "`unlisted`" in codebook and "option" in codebook.split("decision:<policy>")[1]


def test_unknown_grain_is_refused(split_study, app):
    assert researcher(app).get("/api/agreement", params={"grain": "moon"}).status_code == 422


def test_the_funnel_counts_every_stage_as_the_respondents_table_does(app, settings):
    """The funnel counts only the unfinished surveys and takes the finished from the running
    totals; at every stage (consented only, tier 1 given, answering, finished, withdrawn after
    finishing) it equals a count over every respondent."""
    add_researcher(settings, EMAIL, PASSWORD)
    complete(TestClient(app))
    complete(TestClient(app))
    withdrawn = TestClient(app)
    complete(withdrawn)
    assert withdrawn.post("/api/session/withdraw").status_code == 200
    start(TestClient(app))  # consented only
    tier1_only = TestClient(app)
    start(tier1_only)
    assert tier1_only.post("/api/tier1", json=TIER1).status_code == 200
    answering = TestClient(app)
    start(answering)
    assert answering.post("/api/tier1", json=TIER1).status_code == 200
    answer_current(answering)
    funnel = researcher(app).get("/api/agreement/activity").json()["funnel"]
    with app.state.sessions() as session:
        people = list(session.scalars(select(Respondent)))
        answered = set(session.scalars(select(Answer.respondent_id)))
    assert funnel == {
        "consented": len(people), "tier1": sum(p.tier1_at is not None for p in people),
        "answered_one": sum(p.id in answered for p in people),
        "completed": sum(p.completed_at is not None for p in people),
        "passed_attention": sum(bool(p.attention_passed) and p.completed_at is not None
                                for p in people)}
    assert funnel["consented"] == 5 and funnel["completed"] == 2
