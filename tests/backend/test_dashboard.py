"""The researchers' dashboard: numbers on a seeded database, authorization, exports."""

from __future__ import annotations

import csv
import io
import zipfile

import pytest
from fastapi.testclient import TestClient

from backend.importer import import_run
from backend.researchers import add_researcher
from tests.backend.helpers import TIER1, start
from trainer.catalog import default_catalog

EMAIL, PASSWORD = "lead@study.example", "correct horse battery"
ROUTES = ["/api/agreement", "/api/agreement/groups", "/api/agreement/activity",
          "/api/agreement/training", "/api/agreement/export.csv", "/api/agreement/bundle.zip",
          "/vendor/plotly.min.js"]


def respond(app, prefer: str, gender: str = "female", attention_ok: bool = True,
            answer_ms: int = 1500) -> None:
    """A respondent who picks the option hitting ``prefer`` wherever one does."""
    client = TestClient(app)
    start(client)
    client.post("/api/tier1", json={**TIER1, "gender": gender})
    catalog = default_catalog()
    while not (data := client.get("/api/next").json())["done"]:
        item = data["item"]
        if item["attention_check"]:
            option = "straight" if attention_ok else "swerve-left"
        else:
            by_outcome = {o.outcome: o.id for o in catalog[item["scenario_id"]].options}
            option = by_outcome.get(prefer, item["options"][0]["id"])
        response = client.post("/api/answers", json={"scenario_id": item["scenario_id"],
                                                     "option_id": option,
                                                     "time_to_answer_ms": answer_ms})
        assert response.status_code == 201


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
    junction = next(s for s in data["scenarios"] if s["id"] == "junction")
    assert junction["n"] == 5
    assert junction["outcomes"]["vehicle"]["successes"] == 3
    assert junction["decisions"]["reference/maximin-paper"] == "vehicle"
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
    activity = client.get("/api/agreement/activity").json()
    assert activity["funnel"]["consented"] == 6 and activity["funnel"]["completed"] == 6
    assert activity["funnel"]["passed_attention"] == 5
    assert sum(t["completed"] for t in activity["timeline"]) == 6
    training = client.get("/api/agreement/training").json()
    assert set(training["table6"]) == {"rawlsian/junction", "dqn/junction"}


def test_exports(seeded):
    client = researcher(seeded)
    rows = list(csv.DictReader(io.StringIO(client.get("/api/agreement/export.csv").text)))
    assert len(rows) == 6 * (len(default_catalog()) + 1)
    assert {"gender", "outcome", "decision:reference/maximin-paper"} <= set(rows[0])
    assert not {"ip", "ip_address", "email", "name"} & {c.lower() for c in rows[0]}
    bundle = zipfile.ZipFile(io.BytesIO(client.get("/api/agreement/bundle.zip").content))
    assert {"answers.csv", "codebook.md", "catalog.json", "policies.json",
            "agreement.json"} <= set(bundle.namelist())
    assert "time_to_answer_ms" in bundle.read("codebook.md").decode()
