"""Faults under load, on PostgreSQL: the server SIGKILLed and restarted, its master alone
SIGKILLed (the workers die with it) and restarted, the database's connections terminated. Every
answer a client saw acknowledged is stored exactly once; clients that saw errors resubmit and
still end up with one copy. Bounded to loopback, a few seconds."""

from __future__ import annotations

import threading
import time

import httpx
import psycopg
import pytest
from sqlalchemy import create_engine, text

from tests.backend.conftest import POSTGRES_DSN
from tests.backend.helpers import TIER1
from tests.backend.live import LiveServer, server_env

pytestmark = pytest.mark.serial  # its clients retry within a few seconds of a kill

RESPONDENTS = 12
SURVEYS_EACH = 3
DEADLINE_S = 120.0
APPLICATION_NAME = "dilemma-fault-test"


@pytest.fixture
def database_url(tmp_path):
    from tests.backend.conftest import postgres_schema

    for url in postgres_schema():
        yield url + f"&application_name={APPLICATION_NAME}"


class Tally:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.sent = self.errors = 0
        self.acked: set[tuple[str, str]] = set()


def call(client: httpx.Client, tally: Tally, method: str, path: str, deadline: float,
         body: dict | None = None) -> httpx.Response:
    """Send until the server gives a definite (non-5xx) answer; retries are what a browser's
    user does on an error page."""
    while time.monotonic() < deadline:
        with tally.lock:
            tally.sent += 1
        try:
            response = client.request(method, path, json=body, timeout=5)
            if response.status_code < 500:
                return response
        except httpx.HTTPError:
            pass
        with tally.lock:
            tally.errors += 1
        time.sleep(0.2)
    raise TimeoutError(path)


def respondent(base: str, tally: Tally, deadline: float) -> None:
    for _ in range(SURVEYS_EACH):
        with httpx.Client(base_url=base) as client:
            call(client, tally, "POST", "/api/session", deadline, {"consent": True})
            rid = client.cookies.get("dl_respondent").split(".")[0]
            call(client, tally, "POST", "/api/tier1", deadline, TIER1)
            data = call(client, tally, "GET", "/api/next", deadline).json()
            while not data["done"]:
                item = data["item"]
                body = {"scenario_id": item["scenario_id"],
                        "option_id": item["options"][0]["id"], "time_to_answer_ms": 900}
                response = call(client, tally, "POST", "/api/answers", deadline, body)
                assert response.status_code in (200, 201), response.text
                with tally.lock:
                    tally.acked.add((rid, item["scenario_id"]))
                data = response.json()["next"]
                time.sleep(0.02)


def wait_for_answers(tally: Tally, count: float, deadline: float) -> None:
    """Return once ``count`` answers are acknowledged (or the deadline passes)."""
    while time.monotonic() < deadline:
        with tally.lock:
            if len(tally.acked) >= count:
                return
        time.sleep(0.005)


def terminate_app_connections() -> int:
    with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
        rows = conn.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                            "WHERE application_name = %s", (APPLICATION_NAME,)).fetchall()
    return len(rows)


def test_no_acknowledged_answer_is_lost_or_duplicated(settings, capsys):
    server = LiveServer(server_env(settings), workers=2).start()
    tally = Tally()
    deadline = time.monotonic() + DEADLINE_S
    threads = [threading.Thread(target=respondent, args=(server.url, tally, deadline))
               for _ in range(RESPONDENTS)]
    for thread in threads:
        thread.start()
    total = RESPONDENTS * SURVEYS_EACH * 9
    try:
        # Faults strike at points of progress, not of time: a fast machine must not finish the
        # load before them.
        wait_for_answers(tally, total * 0.15, deadline)
        server.kill()  # SIGKILL mid-load, master and workers
        server = server.restarted().start()
        wait_for_answers(tally, total * 0.3, deadline)
        assert server.kill_master(), "the workers outlived their master"  # SIGKILL the master
        server = server.restarted().start()
        wait_for_answers(tally, total * 0.45, deadline)
        terminated = terminate_app_connections()  # the database drops every connection
        wait_for_answers(tally, total * 0.7, deadline)
        terminated += terminate_app_connections()
        for thread in threads:
            thread.join(timeout=DEADLINE_S)
    finally:
        server.stop()
    engine = create_engine(settings.resolved_database_url)
    with engine.connect() as connection:
        stored = connection.execute(text("SELECT respondent_id, scenario_id FROM answers")).all()
    engine.dispose()
    stored_pairs = [tuple(r) for r in stored]
    lost = tally.acked - set(stored_pairs)
    duplicated = len(stored_pairs) - len(set(stored_pairs))
    with capsys.disabled():
        print(f"\nfault test: requests sent {tally.sent}, errors seen {tally.errors}, answers "
              f"acknowledged {len(tally.acked)}, stored {len(stored_pairs)}, lost {len(lost)}, "
              f"duplicated {duplicated}; connections terminated {terminated}")
    assert all(not t.is_alive() for t in threads)
    assert len(tally.acked) == RESPONDENTS * SURVEYS_EACH * 9
    assert tally.errors > 0, "the faults must actually have hit requests"
    assert lost == set() and duplicated == 0
