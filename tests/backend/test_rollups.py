"""The running totals (backend.rollups) equal a recount of every stored answer after a random
load with faults — respondents answering at once, failures mid-transaction, duplicates and
withdrawals — and the dashboard's numbers from them equal the scan's."""

from __future__ import annotations

import random
import threading

import pytest
from fastapi.testclient import TestClient

from backend import rollups
from backend.async_statements import AsyncStatements
from backend.attention import ATTENTION_CORRECT, ATTENTION_ID
from backend.dashboard_queries import agreement_report, group_report
from backend.dashboard_schemas import Exclusions
from backend.dashboard_tallies import RollupTallies, ScanTallies
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import TIER1, respond_choosing

THREADS = 4
RESPONDENTS_PER_THREAD = 6
FAULT_RATE = 0.15
"""Share of completions and withdrawals that fail at their last statement, and of
PostgreSQL's one-statement requests that lose their connection (then retried)."""
GENDERS = ("female", "male", "other")


class Fault(ConnectionResetError):
    """The database went away mid-transaction."""


def flaky(original, rng: random.Random, lock: threading.Lock):
    def call(*args, **kwargs):
        with lock:
            fail = rng.random() < FAULT_RATE
        if fail:
            raise Fault("the database went away mid-transaction")
        return original(*args, **kwargs)
    return call


def flaky_statements(rng: random.Random, lock: threading.Lock):
    """PostgreSQL's one-statement answers (the last one finishing the survey and adding it to
    the totals): the connection drops before the statement is sent, or after it committed
    and before its reply came back."""
    original = AsyncStatements.fetchone

    async def fetchone(self, statement, params):
        with lock:
            roll = rng.random()
        if roll < FAULT_RATE / 2:
            raise Fault("the database went away before the statement")
        row = await original(self, statement, params)
        if roll < FAULT_RATE:
            raise Fault("the database went away before the reply")
        return row
    return fetchone


def retried(request):
    """Send until the request is not hit by an injected fault (the browser retries too)."""
    while True:
        try:
            return request()
        except Fault:
            continue


def respondent_walk(app, rng: random.Random) -> None:
    """One respondent: random tier-1 answers and choices, some answers sent twice, some
    respondents leave midway, some withdraw after finishing."""
    client = TestClient(app)
    assert retried(lambda: client.post("/api/session", json={"consent": True})
                   ).status_code == 201
    profile = {**TIER1, "gender": rng.choice(GENDERS), "driving_licence": rng.random() < 0.5}
    if rng.random() < 0.5:  # an optional question answered: one group more to count them in
        profile["country"] = rng.choice(("DE", "CN"))
    assert retried(lambda: client.post("/api/tier1", json=profile)).status_code == 200
    leaves_after = rng.randrange(12) if rng.random() < 0.2 else None
    answered = 0
    while not (data := client.get("/api/next").json())["done"]:
        if answered == leaves_after:
            return
        item = data["item"]
        option = rng.choice(item["options"])["id"]
        if item["attention_check"] and rng.random() < 0.7:
            option = ATTENTION_CORRECT
        body = {"scenario_id": item["scenario_id"], "option_id": option,
                "time_to_answer_ms": rng.randint(300, 9000)}
        for _ in range(2 if rng.random() < 0.2 else 1):
            response = retried(lambda b=body: client.post("/api/answers", json=b))
            assert response.status_code in (200, 201), response.text
        answered += 1
    if rng.random() < 0.3:
        assert retried(lambda: client.post("/api/session/withdraw")).status_code == 200


def test_running_totals_equal_a_recount_after_a_random_load_with_faults(app, monkeypatch):
    rng, lock = random.Random(7), threading.Lock()
    monkeypatch.setattr(rollups, "apply", flaky(rollups.apply, rng, lock))
    monkeypatch.setattr(AsyncStatements, "fetchone", flaky_statements(rng, lock))
    seeds = [rng.randrange(1 << 30) for _ in range(THREADS)]
    errors: list[BaseException] = []

    def worker(seed: int) -> None:
        walker = random.Random(seed)
        try:
            for _ in range(RESPONDENTS_PER_THREAD):
                respondent_walk(app, walker)
        except BaseException as exc:  # reported below, with the thread's failure
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(s,)) for s in seeds]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors, errors
    with app.state.engine.connect() as connection:
        truth, _ = rollups.recount(connection, ATTENTION_ID)
        stored = rollups.stored_totals(connection)
        finished = rollups.people(connection, require_attention=False)[""]
    assert stored == truth
    assert 0 < finished < THREADS * RESPONDENTS_PER_THREAD, "some finished, some withdrew/left"


@pytest.mark.parametrize("require_attention", [True, False])
@pytest.mark.parametrize("grain", ["option", "kind"])
def test_the_dashboard_from_running_totals_equals_the_scan(app, require_attention, grain):
    rng, catalog = random.Random(3), default_catalog()
    for i in range(12):  # every fourth fails the attention check
        respond_choosing(app, lambda sid: rng.choice(catalog[sid].options).id,
                         gender=GENDERS[i % 3], attention_ok=i % 4 != 0)
    client = TestClient(app)  # an unfinished survey: the scan under require_complete=False only
    client.post("/api/session", json={"consent": True})
    client.post("/api/tier1", json=TIER1)
    ex = Exclusions(require_complete=True, require_attention=require_attention)
    with app.state.sessions() as session:
        policies: dict = {}
        fast = agreement_report(session, ex, app.state.settings.data_dir, policies, grain)
        grouped = group_report(session, ex, app.state.settings.data_dir, policies, grain)
        scanned, totals = ({"choices": t.choice_counts(), "respondents": t.respondents(),
                            "patterns": t.patterns(catalog, grain),
                            "answered": t.patterns(catalog, grain, complete=False),
                            "groups": {c: (t.group_counts(c, grain), t.group_respondents(c))
                                       for c in rollups.GROUP_COLUMNS}}
                           for t in (ScanTallies(session, ex), RollupTallies(session, ex)))
        scan = ScanTallies(session, ex)
        joined = [scan._joined_patterns(catalog, grain, complete) for complete in (True, False)]
    assert fast.source == grouped.source == "rollups"
    assert totals == scanned
    assert joined == [scanned["patterns"], scanned["answered"]], \
        "a study too large for one integer code counts the same patterns"
    assert fast.respondents == (9 if require_attention else 12)
    assert fast.respondents_with_full_pattern == fast.respondents


def test_time_thresholds_and_unfinished_surveys_are_counted_by_scanning(app):
    respond_choosing(app, lambda sid: None, answer_ms=800)
    with app.state.sessions() as session:
        data_dir = app.state.settings.data_dir
        default = agreement_report(session, Exclusions(), data_dir, {})
        slow_only = agreement_report(session, Exclusions(min_answer_ms=1000), data_dir, {})
        everyone = agreement_report(session, Exclusions(require_complete=False), data_dir, {})
    assert (default.source, slow_only.source, everyone.source) == ("rollups", "scan", "scan")
    assert default.respondents == 1 and sum(s.n for s in default.scenarios) > 0
    assert sum(s.n for s in slow_only.scenarios) == 0, "every answer took 800 ms"


def test_withdrawing_a_finished_survey_takes_it_out_of_the_totals(app):
    client = TestClient(app)
    respond_choosing(app, lambda sid: None)
    assert client.post("/api/session", json={"consent": True}).status_code == 201
    client.post("/api/tier1", json=TIER1)
    while not (data := client.get("/api/next").json())["done"]:
        item = data["item"]
        client.post("/api/answers", json={"scenario_id": item["scenario_id"],
                                          "option_id": item["options"][0]["id"],
                                          "time_to_answer_ms": 900})
    with app.state.engine.connect() as connection:
        assert rollups.people(connection, False)[""] == 2
    assert client.post("/api/session/withdraw").status_code == 200
    with app.state.engine.connect() as connection:
        assert rollups.people(connection, False)[""] == 1
        assert rollups.stored_totals(connection) == rollups.recount(connection, ATTENTION_ID)[0]
