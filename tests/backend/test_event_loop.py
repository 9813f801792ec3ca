"""Blocking work stays off the event loop: while the dashboard's heaviest query (``/api/agreement``
on a large study) runs again and again, a respondent's requests are still answered at once.

On a real server (one worker), on SQLite and PostgreSQL. Were the dashboard's routes ``async
def`` running their SQL on the event loop, each survey request would wait for the report in
progress (hundreds of milliseconds).
"""

from __future__ import annotations

import random
import statistics
import threading
import time

import httpx
import pytest
from sqlalchemy import Engine, insert

from backend.db import make_engine
from backend.models import Answer, Respondent, utcnow
from backend.researchers import add_researcher
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import TIER1
from tests.backend.live import serve_with_runs

pytestmark = pytest.mark.serial  # it times the survey's answers while reports load the cores

EMAIL, PASSWORD = "loop@study.example", "event-loop-password"
SURVEY_WITHIN_S = 0.1
"""How fast a survey request must be answered while the dashboard computes."""
HEAVY_S = 0.3
"""How long one heavy report must take for the test to mean something."""
HEADROOM = 1.3
"""The study grows until a warm report takes this much longer than ``HEAVY_S``: reports run
while the test measures must still take ``HEAVY_S`` (the median of them is checked)."""
HEAVY_REPORT = "/api/agreement?min_answer_ms=1"
"""A time threshold: counted by scanning every answer, the one view of the agreement that grows
with the study (the default one reads the running totals)."""
RESPONDENTS_STEP = 20_000
MAX_RESPONDENTS = 260_000
DASHBOARD_CLIENTS = 2
SAMPLES = 15


def load_study(engine: Engine, respondents: int, first: int) -> None:
    """``respondents`` finished respondents (attention check passed) answering every catalog
    scenario at random, inserted in bulk."""
    catalog = default_catalog()
    rng = random.Random(first)
    now = utcnow()
    people, answers = [], []
    for number in range(first, first + respondents):
        respondent_id = f"{number:032x}"
        people.append({"id": respondent_id, "created_at": now, "consent_at": now,
                       "locale": "en", "gender": rng.choice(("female", "male")),
                       "driving_licence": rng.random() < 0.7, "would_own": "unsure",
                       "tier1_at": now, "item_order": list(catalog), "option_orders": {},
                       "attention_passed": True, "completed_at": now})
        for position, scenario in enumerate(catalog.values()):
            option = rng.choice(scenario.options)
            answers.append({"respondent_id": respondent_id, "scenario_id": scenario.id,
                            "option_id": option.id, "outcome": option.outcome,
                            "position": position, "time_to_answer_ms": rng.randint(800, 20_000),
                            "created_at": now})
    with engine.begin() as connection:
        connection.execute(insert(Respondent), people)
        connection.execute(insert(Answer), answers)


def timed(client: httpx.Client, path: str) -> float:
    started = time.perf_counter()
    response = client.get(path)
    elapsed = time.perf_counter() - started
    assert response.status_code == 200, f"GET {path}: {response.status_code} {response.text}"
    return elapsed


def heavy_study(engine: Engine, researcher: httpx.Client) -> float:
    """Grow the study until a warm /api/agreement takes ``HEAVY_S * HEADROOM``; returns how
    long it took."""
    loaded = 0
    while True:
        load_study(engine, RESPONDENTS_STEP, first=loaded)
        loaded += RESPONDENTS_STEP
        timed(researcher, HEAVY_REPORT)  # the first after a load reads cold pages
        took = timed(researcher, HEAVY_REPORT)
        if took >= HEAVY_S * HEADROOM:
            return took
        assert loaded < MAX_RESPONDENTS, f"{HEAVY_REPORT} takes {took:.3f} s on {loaded} people"


class Dashboards:
    """Researchers' clients asking for /api/agreement again and again, until stopped."""

    def __init__(self, url: str, cookies: httpx.Cookies, clients: int) -> None:
        self.url, self.cookies = url, cookies
        self.took: list[float] = []
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._keep_asking) for _ in range(clients)]

    def _keep_asking(self) -> None:
        with httpx.Client(base_url=self.url, cookies=self.cookies, timeout=60) as client:
            while not self._stop.is_set():
                self.took.append(timed(client, HEAVY_REPORT))

    def __enter__(self) -> Dashboards:
        for thread in self._threads:
            thread.start()
        time.sleep(HEAVY_S)  # every client is inside a report
        return self

    def __exit__(self, *_) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=60)


def test_the_survey_answers_while_the_dashboard_computes(settings):
    add_researcher(settings, EMAIL, PASSWORD)  # migrates the database
    engine = make_engine(settings.resolved_database_url)
    server = serve_with_runs(settings, []).start()
    waits: dict[str, list[float]] = {"/healthz": [], "/api/next": []}
    try:
        researcher = httpx.Client(base_url=server.url, timeout=60)
        assert researcher.post("/api/auth/login", json={"email": EMAIL, "password": PASSWORD}
                               ).status_code == 200
        heavy_study(engine, researcher)
        respondent = httpx.Client(base_url=server.url, timeout=10)
        assert respondent.post("/api/session", json={"consent": True}).status_code == 201
        assert respondent.post("/api/tier1", json=TIER1).status_code == 200
        with Dashboards(server.url, researcher.cookies, DASHBOARD_CLIENTS) as dashboards:
            for _ in range(SAMPLES):
                for path, seen in waits.items():
                    seen.append(timed(respondent, path))
                time.sleep(0.02)
    finally:
        server.stop()
        engine.dispose()
    reports = statistics.median(dashboards.took)
    assert len(dashboards.took) >= DASHBOARD_CLIENTS and reports >= HEAVY_S
    for path, seen in waits.items():
        slow = [f"{s * 1000:.0f} ms" for s in seen if s > SURVEY_WITHIN_S]
        assert len(slow) <= 1, (f"GET {path} waited for the dashboard: {slow} of {len(seen)} "
                                f"over {SURVEY_WITHIN_S * 1000:.0f} ms (reports took "
                                f"{reports:.2f} s)")
