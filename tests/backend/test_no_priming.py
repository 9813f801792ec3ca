"""The survey does not prime: no policy decision, replay or other respondent's choice reaches a
respondent before every answer of theirs is stored; after the last one, all of them do, and the
answers are locked. On SQLite and PostgreSQL, with recorded policies in the database.

Every GET route the app serves is checked, found by walking the routers of ``backend.api`` and
the app's mounts, so a route added later is checked too: it must either carry nothing of the
policies or of other respondents (``OWN_FLOW``) or refuse a respondent mid-survey.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from urllib.parse import parse_qs, urlsplit

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from starlette.routing import Mount

import backend.api
from backend.app import create_app
from backend.importer import import_run
from backend.models import Answer, Replay
from backend.researchers import add_researcher
from backend.vocabulary import algorithm_label, algorithm_plain_name
from dilemma_contract.catalog import default_catalog
from dilemma_contract.vocabulary import ALGORITHMS, LANGUAGES
from tests.backend.helpers import TIER1, answer_current, complete, start

OWN_FLOW = {"/", "/healthz", "/readyz", "/api/session", "/api/next", "/api/catalog",
            "/api/vocabulary", "/api/session/link", "/api/study", "/dashboard/login",
            "/openapi.json", "/docs",
            "/docs/oauth2-redirect", "/redoc", "/static/{file}", "/static/i18n/{file}",
            "/pictures/{file}",
            "/viewer/", "/viewer/index.html", "/viewer/{file}"}
"""The respondent's own flow, the schema, the shared vocabulary (names and colours, not what any
policy did) and static assets: nothing a policy did or others chose. Every other GET must
refuse a respondent who has not given every answer."""
FOR_THE_FINISHED = {"/api/results", "/api/replays", "/api/replays/{replay_id}",
                    "/api/survey-replays/{scenario_id}", "/replays", "/replay/{replay_id}",
                    "/replays/{file}"}
"""What the policies did and others chose: refused mid-survey, answered after the last answer
(the rest, the researchers' dashboard, refuses respondents throughout)."""
BODY_CHECKED = ("/api/session", "/api/next", "/api/catalog", "/api/session/link", "/api/study")
LEAK_MARKERS = ("/replays/", "viewer", *(name(algo, lang) for algo in ALGORITHMS
                                         for lang in LANGUAGES
                                         for name in (algorithm_label, algorithm_plain_name)))
"""Text that only a policy's replay or decision would put into a response."""
EMAIL, PASSWORD = "lead@study.example", "correct horse battery"


@pytest.fixture
def replays_app(app, recorded_runs):
    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, app.state.settings.replays_dir)
    return app


def get_routes(app) -> set[str]:
    """Every GET path template of the app: its routers' routes, its mounts and its docs."""
    paths = set()
    for module in pkgutil.iter_modules(backend.api.__path__):
        router = getattr(importlib.import_module(f"backend.api.{module.name}"), "router", None)
        for route in router.routes if router else ():
            if "GET" in (getattr(route, "methods", None) or ()):
                paths.add(route.path)
    for route in app.routes:
        if isinstance(route, Mount):
            paths.add(f"{route.path}/{{file}}")
        elif "GET" in (getattr(route, "methods", None) or ()):
            paths.add(route.path)
    return paths


def urls(app, template: str) -> list[str]:
    """The template filled with real values: a recorded replay, every catalog scenario."""
    with app.state.sessions() as session:
        replay = session.scalars(select(Replay).order_by(Replay.id)).first()
    values = {"replay_id": [str(replay.id)], "file": [replay.file],
              "scenario_id": list(default_catalog())}
    names = re.findall(r"{(\w+)}", template)
    unknown = [n for n in names if n not in values]
    assert not unknown, f"{template}: give the check a real value for {unknown}"
    filled = [template]
    for name in names:
        filled = [url.replace(f"{{{name}}}", value) for url in filled for value in values[name]]
    return filled


def refusals(client: TestClient, app, gated: set[str], step: str) -> list[str]:
    """Each gated URL that answered this client instead of refusing it, or refused it without
    saying why."""
    leaks = []
    for template in sorted(gated):
        for url in urls(app, template):
            response = client.get(url, follow_redirects=False)
            if response.status_code not in (303, 401, 403):
                leaks.append(f"{step}: GET {url} answered {response.status_code}")
            elif response.status_code != 303 and not response.json().get("detail"):
                leaks.append(f"{step}: GET {url} refused without saying why")
    for path in BODY_CHECKED:
        text = client.get(path).text
        leaks += [f"{step}: GET {path} mentions {m!r}" for m in LEAK_MARKERS if m in text]
    return leaks


def test_no_route_shows_a_respondent_the_policies_or_others_before_their_last_answer(
        replays_app):
    app = replays_app
    routes = get_routes(app)
    assert FOR_THE_FINISHED & routes >= {"/api/results", "/api/replays", "/replays/{file}"}
    gated = routes - OWN_FLOW
    client = TestClient(app)
    leaks = refusals(client, app, gated, "no session")
    start(client)
    leaks += refusals(client, app, gated, "after consent")
    assert client.post("/api/tier1", json=TIER1).status_code == 200
    leaks += refusals(client, app, gated, "after tier 1")
    answered = 0
    while True:
        reply = answer_current(client)["response"]
        answered += 1
        if reply["done"]:
            break
        assert reply["replays"] == []
        leaks += [f"answer {answered}: its reply mentions {m!r}" for m in LEAK_MARKERS
                  if m in str(reply)]
        leaks += refusals(client, app, gated, f"after answer {answered}")
    assert answered == len(default_catalog()) + 1
    assert leaks == [], "\n".join(leaks)
    for template in sorted(FOR_THE_FINISHED & routes):
        for url in urls(app, template):
            assert client.get(url).status_code == 200, url
    dashboard = gated - FOR_THE_FINISHED
    assert refusals(client, app, dashboard, "finished") == []


def test_the_last_answer_opens_every_dilemmas_replays_beside_the_respondents_choice(
        replays_app):
    client = TestClient(replays_app)
    start(client)
    client.post("/api/tier1", json=TIER1)
    answers = []
    while not client.get("/api/next").json()["done"]:
        refused = client.get("/api/results")
        assert refused.status_code == 403
        assert refused.json()["detail"] == (f"results: shown after your last answer "
                                            f"({len(answers)} of 9 answered)")
        answers.append(answer_current(client))
    results = client.get("/api/results").json()["results"]
    assert [r["scenario_id"] for r in results] == list(default_catalog())
    chosen = {a["item"]["scenario_id"]: a["option"] for a in answers}
    for section in results:
        assert section["title"] and section["your_option"] == chosen[section["scenario_id"]]
        assert section["your_label"]
        assert [r["algo"] for r in section["replays"]] == ["rawlsian", "dqn"]
        assert [r["policy"] for r in section["replays"]] == [
            algorithm_plain_name(algo, "en") for algo in ("rawlsian", "dqn")]
        for replay in section["replays"]:
            assert replay["summary"].endswith(".") and " hit " in replay["summary"]
            one = client.get(f"/api/replays/{replay['replay_id']}").json()
            assert one["scenario_id"] == section["scenario_id"] and one["episode"] == 0
            assert not one["noise"] and replay["viewer_url"] == one["viewer_url"]
            file = parse_qs(urlsplit(replay["viewer_url"]).query)["playbackPath"][0]
            assert client.get(file).status_code == 200


def test_answers_are_locked_once_the_last_is_stored(replays_app):
    client = TestClient(replays_app)
    answers = complete(client)
    last = answers[-1]
    other = next(o["id"] for o in last["item"]["options"] if o["id"] != last["option"])
    body = {"scenario_id": last["item"]["scenario_id"], "time_to_answer_ms": 900}
    changed = client.post("/api/answers", json={**body, "option_id": other})
    assert changed.status_code == 409
    assert "complete and its answers are locked" in changed.json()["detail"]
    again = client.post("/api/answers", json={**body, "option_id": last["option"]})
    assert again.status_code == 200 and again.json()["duplicate"] is True  # a retry is no change
    tier1 = client.post("/api/tier1", json={**TIER1, "gender": "male"})
    assert tier1.status_code == 409 and "locked" in tier1.json()["detail"]
    with replays_app.state.sessions() as session:
        stored = session.scalar(select(Answer.option_id).where(
            Answer.scenario_id == last["item"]["scenario_id"]))
    assert stored == last["option"]


def test_researchers_keep_the_replays_while_respondents_mid_survey_do_not(replays_app):
    app = replays_app
    add_researcher(app.state.settings, EMAIL, PASSWORD)
    researcher = TestClient(app)
    assert researcher.post("/api/auth/login", json={"email": EMAIL,
                                                    "password": PASSWORD}).status_code == 200
    respondent = TestClient(app)
    start(respondent)
    for template in ("/replays", "/replay/{replay_id}", "/api/replays",
                     "/api/replays/{replay_id}", "/replays/{file}"):
        (url,) = urls(app, template)
        assert researcher.get(url).status_code == 200, url
        refused = respondent.get(url)
        assert refused.status_code == 403, url
        assert refused.json()["detail"] == ("replays: what the policies did is shown after "
                                            "your last answer (0 of 9 answered)")
        anonymous = TestClient(app).get(url)
        assert anonymous.status_code == 403 and "/dashboard/login" in anonymous.json()["detail"]


@pytest.fixture
def primes_app(settings):
    application = create_app(settings.model_copy(update={"replays_after": "each"}))
    yield application
    application.state.engine.dispose()


def test_replays_after_each_answer_is_a_setting_and_results_still_wait(primes_app,
                                                                       recorded_runs):
    """REPLAYS_AFTER=each (it primes): a dilemma's replays come with its answer; what others
    chose still waits for the last answer."""
    with primes_app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, primes_app.state.settings.replays_dir)
    client = TestClient(primes_app)
    start(client)
    client.post("/api/tier1", json=TIER1)
    while True:
        answered = answer_current(client)
        reply = answered["response"]
        if answered["item"]["attention_check"]:
            assert reply["replays"] == []
        else:
            assert [r["algo"] for r in reply["replays"]] == ["rawlsian", "dqn"]
        if reply["done"]:
            break
        assert client.get("/api/results").status_code == 403
        scenario = answered["item"]["scenario_id"]
        if not answered["item"]["attention_check"]:  # the watch step, asked again (a reload)
            again = client.get(f"/api/survey-replays/{scenario}")
            assert again.status_code == 200 and again.json() == reply["replays"]
        upcoming = client.get("/api/next").json()["item"]
        if not upcoming["attention_check"]:
            ahead = client.get(f"/api/survey-replays/{upcoming['scenario_id']}")
            assert ahead.status_code == 403, "a dilemma not answered yet shows no replay"
    assert client.get("/api/results").status_code == 200
