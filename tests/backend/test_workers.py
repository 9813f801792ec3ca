"""Several workers share nothing but the database: a respondent's session, the login rate
limit and the dashboard's numbers are the same whichever worker answers."""

from __future__ import annotations

import httpx
import pytest

from backend.researchers import add_researcher
from tests.backend.helpers import TIER1
from tests.backend.live import LiveServer, server_env

EMAIL, PASSWORD = "w@study.example", "workers-password-1"


@pytest.fixture
def database_url(tmp_path):
    from tests.backend.conftest import postgres_schema

    yield from postgres_schema()


def fresh(server) -> httpx.Client:
    # a new connection per request lets the kernel hand each to any worker
    return httpx.Client(base_url=server.url, headers={"Connection": "close"})


def test_state_is_shared_across_four_workers(settings):
    add_researcher(settings, EMAIL, PASSWORD)
    # on the plain asyncio loop: every other live-server test runs on uvloop (the default)
    server = LiveServer({**server_env(settings), "EVENT_LOOP": "asyncio"}, workers=4).start()
    try:
        client = fresh(server)
        client.post("/api/session", json={"consent": True})
        client.post("/api/tier1", json=TIER1)
        answered = 0
        data = client.get("/api/next").json()
        while not data["done"]:
            item = data["item"]
            response = client.post("/api/answers", json={
                "scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
                "time_to_answer_ms": 800})
            assert response.status_code == 201
            answered += 1
            assert client.get("/api/session").json()["answered"] == answered
            data = client.get("/api/next").json()
        for _ in range(5):
            assert fresh(server).post("/api/auth/login", json={
                "email": EMAIL, "password": "nope"}).status_code == 401
        blocked = fresh(server).post("/api/auth/login", json={"email": EMAIL,
                                                             "password": PASSWORD})
        assert blocked.status_code == 429
    finally:
        server.stop()


def test_a_worker_takes_its_switch_interval_from_the_settings(settings, monkeypatch):
    """A dashboard's queries in a worker's thread pool hold the interpreter for at most this
    long before the event loop serving answers gets it back."""
    import gc
    import sys

    from backend import main
    from backend.settings import get_settings

    for name, value in {**server_env(settings), "SWITCH_INTERVAL_MS": "2.5"}.items():
        monkeypatch.setenv(name, value)
    get_settings.cache_clear()
    default = sys.getswitchinterval()
    try:
        app = main.app_factory()
        assert sys.getswitchinterval() == pytest.approx(0.0025)
        app.state.engine.dispose()
    finally:
        sys.setswitchinterval(default)
        gc.unfreeze()
        get_settings.cache_clear()


def test_the_switch_interval_is_refused_outside_its_bounds(settings):
    from pydantic import ValidationError

    from backend.settings import Settings

    with pytest.raises(ValidationError, match="switch_interval_ms"):
        Settings(**{**settings.model_dump(), "switch_interval_ms": 0})
