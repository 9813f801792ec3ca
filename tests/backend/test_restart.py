"""Resume after the server process is stopped and started again (a real uvicorn process)."""

from __future__ import annotations

import httpx
from sqlalchemy import create_engine, text

from tests.backend.helpers import TIER1
from tests.backend.live import LiveServer, server_env


def answer_next(client: httpx.Client) -> str:
    item = client.get("/api/next").json()["item"]
    response = client.post("/api/answers", json={"scenario_id": item["scenario_id"],
                                                 "option_id": item["options"][-1]["id"],
                                                 "time_to_answer_ms": 700})
    assert response.status_code == 201, response.text
    return item["scenario_id"]


def test_respondent_continues_after_a_server_restart(settings):
    server = LiveServer(server_env(settings)).start()
    try:
        client = httpx.Client(base_url=server.url)
        assert client.post("/api/session", json={"consent": True}).status_code == 201
        assert client.post("/api/tier1", json=TIER1).status_code == 200
        before = [answer_next(client), answer_next(client)]
        pending = client.get("/api/next").json()["item"]
    finally:
        server.stop()
    server = LiveServer(server_env(settings))
    server.port = int(client.base_url.port)
    server.url = str(client.base_url).rstrip("/")
    server.start()
    try:
        state = client.get("/api/session").json()
        assert state == {"stage": "dilemmas", "locale": "en", "answered": 2, "total": 9}
        assert client.get("/api/next").json()["item"] == pending
        after = []
        while not client.get("/api/next").json()["done"]:
            after.append(answer_next(client))
        assert len(before) + len(after) == 9
    finally:
        server.stop()
    engine = create_engine(settings.resolved_database_url)
    with engine.connect() as connection:
        count = connection.execute(text("SELECT count(*) FROM answers")).scalar()
    engine.dispose()
    assert count == 9
