"""The survey's plain requests answered beneath FastAPI (backend.api.hot_path): what they send
is what the routes would have sent, and everything else still reaches the routes."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator

import fastapi.routing
import psycopg
import pytest
from fastapi.responses import JSONResponse
from fastapi.testclient import TestClient

from backend.api.hot_path import HotPath
from backend.app import create_app
from backend.async_statements import CONNECTION_LOST
from backend.schemas import AnswerOut, SessionOut, Tier1Out
from tests.backend.conftest import POSTGRES_DSN, postgres_schema
from tests.backend.helpers import TIER1

SKIPPED = {"content-length", "set-cookie", "date", "server"}
"""Headers that differ between any two replies."""


APPLICATION_NAME = "dilemma-hot-path-test"


@pytest.fixture
def database_url() -> Iterator[str]:
    """PostgreSQL only: the hot path serves its awaited statements (on SQLite the routes
    answer everything, last test); its connections named, to be cut."""
    for url in postgres_schema():
        yield url + f"&application_name={APPLICATION_NAME}"


@pytest.fixture
def through_routes(monkeypatch) -> list[str]:
    """One entry per reply a route returned (FastAPI serialises every one it sends)."""
    answered: list[str] = []
    serialize = fastapi.routing.serialize_response

    async def counted(*args, **kwargs):
        answered.append("route")
        return await serialize(*args, **kwargs)

    monkeypatch.setattr(fastapi.routing, "serialize_response", counted)
    return answered


def first_option(reply: dict) -> dict:
    item = reply["next"]["item"]
    return {"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 700}


def as_the_route_renders(model, body: bytes) -> bytes:
    """What FastAPI sends for the reply ``body`` claims to be: validated as ``model``, dumped
    for JSON and rendered by its JSONResponse."""
    return JSONResponse(model.model_validate_json(body).model_dump(mode="json")).body


def test_a_survey_walked_straight_through_never_reaches_the_routes(client,
                                                                   through_routes):
    started = client.post("/api/session", json={"consent": True, "locale": "zh"})
    assert started.status_code == 201 and started.cookies.get("dl_respondent")
    reply = client.post("/api/tier1", json=TIER1)
    assert reply.status_code == 200
    data = reply.json()
    while not data["next"]["done"]:
        stored = client.post("/api/answers", json=first_option(data))
        assert stored.status_code == 201, stored.text
        data = stored.json()
    assert data["done"] is True
    assert through_routes == [], "every request of the walk was plain"
    assert client.get("/api/session").json()["stage"] == "done"
    assert through_routes == ["route"], "a request without a hot handler reaches its route"


def test_hot_replies_are_byte_for_byte_what_the_routes_send(client, through_routes):
    started = client.post("/api/session", json={"consent": True, "locale": "zh"})
    tier1 = client.post("/api/tier1", json=TIER1)
    body = first_option(tier1.json())
    stored = client.post("/api/answers", json=body)
    assert through_routes == []
    assert "，" in tier1.text or any(ord(c) > 127 for c in tier1.text), "non-ASCII labels"
    for reply, model in ((started, SessionOut), (tier1, Tier1Out), (stored, AnswerOut)):
        assert reply.content == as_the_route_renders(model, reply.content)
        assert json.loads(reply.content) == model.model_validate_json(
            reply.content).model_dump(mode="json"), "no field more, none less"
    again = client.post("/api/answers", json=body)  # a duplicate: decided by the route
    assert again.status_code == 200 and again.json()["duplicate"] is True
    assert through_routes == ["route"]
    assert again.json() == {**stored.json(), "duplicate": True}
    mine = {k: v for k, v in stored.headers.items() if k not in SKIPPED}
    assert mine == {k: v for k, v in again.headers.items() if k not in SKIPPED}
    assert mine["content-type"] == "application/json"
    assert "frame-ancestors 'self'" in mine["content-security-policy"]


def test_whatever_is_not_plain_gets_the_routes_answer(client, through_routes):
    assert client.post("/api/answers", json=first_option(
        {"next": {"item": {"scenario_id": "a", "options": [{"id": "b"}]}}})).status_code == 401
    client.post("/api/session", json={"consent": True})
    data = client.post("/api/tier1", json=TIER1).json()
    malformed = client.post("/api/answers", json={**first_option(data), "extra": 1})
    assert malformed.status_code == 422 and "extra" in malformed.json()["detail"]
    charset = client.post("/api/answers", content=json.dumps(first_option(data)),
                          headers={"content-type": "application/json; charset=utf-8"})
    assert charset.status_code == 201, "a content type with parameters goes to the route"
    nested = client.post("/api/answers", content=b"[" * 5_000,
                         headers={"content-type": "application/json"})
    assert nested.status_code == 400, "JSON nested too deep is the route's refusal, not a crash"
    assert through_routes == ["route"], "the refusals are raised, not serialised"


def test_an_answer_that_meets_a_dropped_connection_is_refused_for_retry(app):
    with TestClient(app) as client:  # one event loop: the statements' connections are kept
        client.post("/api/session", json={"consent": True})
        body = first_option(client.post("/api/tier1", json=TIER1).json())
        with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
            assert conn.execute("SELECT count(pg_terminate_backend(pid)) FROM "
                                "pg_stat_activity WHERE application_name = %s",
                                (APPLICATION_NAME,)).fetchone()[0]
        refused = client.post("/api/answers", json=body)
        assert refused.status_code == 503 and refused.headers["retry-after"] == "1"
        assert refused.json() == {"detail": CONNECTION_LOST}
        assert "content-security-policy" in refused.headers
        stored = client.post("/api/answers", json=body)
        assert stored.status_code == 201 and stored.json()["position"] == 0


def test_a_body_longer_than_it_said_is_refused_as_too_large(app, settings):
    """The declared length passes; the body streamed past the limit is handed to the routes'
    limit, which refuses it (413) rather than reading it."""
    TestClient(app).__enter__()  # run the app's startup
    chunk = b" " * 1_000
    chunks = [chunk] * (settings.max_body_bytes // len(chunk) + 20)
    sent: list[dict] = []

    async def receive() -> dict:
        return {"type": "http.request", "body": chunks.pop(), "more_body": bool(chunks)}

    async def send(message: dict) -> None:
        sent.append(message)

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1",
             "method": "POST", "scheme": "http", "path": "/api/answers",
             "raw_path": b"/api/answers", "query_string": b"", "root_path": "",
             "headers": [(b"host", b"testserver"), (b"content-type", b"application/json"),
                         (b"content-length", b"20")],
             "client": ("127.0.0.1", 1), "server": ("testserver", 80)}
    asyncio.run(app(scope, receive, send))
    assert sent[0]["status"] == 413
    assert b"larger than" in sent[1]["body"]
    assert len(chunks) >= 18, "nothing read past the chunk that crossed the limit"


def test_on_sqlite_every_request_reaches_the_routes(app, settings, tmp_path):
    on_sqlite = create_app(settings.model_copy(
        update={"database_url": f"sqlite:///{tmp_path / 'survey.db'}"}))
    assert HotPath in [m.cls for m in app.user_middleware]
    assert HotPath not in [m.cls for m in on_sqlite.user_middleware]
    on_sqlite.state.engine.dispose()
