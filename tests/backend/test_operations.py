"""Running the service: connection limits handed to uvicorn, trusted proxies, oversized streamed
bodies, same-origin checks with the scheme, the API docs, uncached researcher responses, workers
that die with their master, migrations refused with one clear line, and 0004's downgrade."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from argparse import Namespace

import httpx
import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.db import make_engine
from backend.migrate import MigrationError, upgrade_to_head
from backend.researchers import add_researcher
from backend.settings import Settings
from tests.backend.live import BACKEND, LiveServer, server_env
from tests.backend.test_migrations import NOW, RESPONDENTS, migrate

EMAIL, PASSWORD = "ops@study.example", "operations-password-1"


def test_serve_hands_the_connection_limits_and_trusted_proxies_to_uvicorn(tmp_path,
                                                                          monkeypatch):
    import uvicorn

    from backend.cli import cmd_serve

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda *args, **kwargs: seen.update(kwargs))
    settings = Settings(environment="test", secret_key="s" * 32, data_dir=tmp_path,
                        timeout_keep_alive_s=7, limit_concurrency=50,
                        max_incomplete_event_bytes=8_192)
    assert cmd_serve(settings, Namespace(host=None, port=None, workers=None)) == 0
    assert seen["timeout_keep_alive"] == 7 and seen["limit_concurrency"] == 50
    assert seen["h11_max_incomplete_event_size"] == 8_192
    assert seen["proxy_headers"] is False and seen["forwarded_allow_ips"] is None
    proxied = settings.model_copy(update={"forwarded_allow_ips": "10.0.0.2"})
    cmd_serve(proxied, Namespace(host=None, port=None, workers=None))
    assert seen["proxy_headers"] is True and seen["forwarded_allow_ips"] == "10.0.0.2"


def starts(server: LiveServer, forwarded_for: str) -> int:
    return httpx.post(server.url + "/api/session", json={"consent": True},
                      headers={"X-Forwarded-For": forwarded_for}).status_code


@pytest.fixture
def database_url(request, tmp_path):
    """SQLite unless a test asks for PostgreSQL too: the rest is the middleware and uvicorn."""
    if getattr(request, "param", "sqlite") == "postgresql":
        from tests.backend.conftest import postgres_schema

        yield from postgres_schema()
    else:
        yield f"sqlite:///{tmp_path / 'survey.db'}"


def test_behind_a_trusted_proxy_the_session_limit_sees_each_client(settings):
    env = {**server_env(settings), "SESSION_STARTS_PER_MINUTE": "1"}
    trusted = LiveServer({**env, "FORWARDED_ALLOW_IPS": "127.0.0.1"}).start()
    try:
        assert [starts(trusted, ip) for ip in ("203.0.113.1", "203.0.113.2",
                                               "203.0.113.1")] == [201, 201, 429]
    finally:
        trusted.stop()
    untrusted = LiveServer(env).start()  # proxy headers ignored: every start is 127.0.0.1's
    try:
        assert [starts(untrusted, ip) for ip in ("203.0.113.3", "203.0.113.4")] == [201, 429]
    finally:
        untrusted.stop()


def test_a_streamed_body_over_the_limit_is_a_413(client, settings):
    def chunks():
        for _ in range(settings.max_body_bytes // 1_000 + 2):
            yield b" " * 1_000

    response = client.post("/api/session", content=chunks(),
                           headers={"Content-Type": "application/json"})
    assert response.status_code == 413 and "body" in response.json()["detail"]
    assert client.post("/api/session", json={"consent": True}).status_code == 201


def test_the_origin_must_match_the_scheme_too(client, settings):
    wrong_scheme = client.post("/api/session", json={"consent": True},
                               headers={"Origin": "https://testserver"})
    assert wrong_scheme.status_code == 403
    app = create_app(settings.model_copy(update={"https": True}))
    try:
        behind_tls = TestClient(app)
        assert behind_tls.post("/api/session", json={"consent": True},
                               headers={"Origin": "http://testserver"}).status_code == 403
        assert behind_tls.post("/api/session", json={"consent": True},
                               headers={"Origin": "https://testserver"}).status_code == 201
    finally:
        app.state.engine.dispose()


def test_the_docs_work_outside_production_and_are_off_in_it(client, settings):
    docs = client.get("/docs")
    assert docs.status_code == 200 and "cdn.jsdelivr.net" in docs.text
    csp = docs.headers["content-security-policy"]
    script_src = next(d for d in csp.split(";") if d.strip().startswith("script-src"))
    assert "https://cdn.jsdelivr.net" in script_src and "'unsafe-inline'" in script_src
    assert "https://cdn.jsdelivr.net" in client.get("/redoc").headers["content-security-policy"]
    assert "cdn.jsdelivr.net" not in client.get("/").headers["content-security-policy"]
    app = create_app(settings.model_copy(update={"environment": "production"}))
    try:
        production = TestClient(app)
        assert production.get("/docs").status_code == 404
        assert production.get("/redoc").status_code == 404
        assert production.get("/openapi.json").status_code == 200
    finally:
        app.state.engine.dispose()


def test_researcher_responses_are_never_stored(app, client, settings):
    add_researcher(settings, EMAIL, PASSWORD)
    login = client.post("/api/auth/login", json={"email": EMAIL, "password": PASSWORD})
    assert login.headers["cache-control"] == "no-store"
    for path in ("/dashboard", "/dashboard/login", "/api/agreement", "/api/agreement/activity",
                 "/api/agreement/export.csv", "/vendor/plotly.min.js"):
        response = client.get(path)
        assert response.status_code == 200, path
        assert response.headers.get_list("cache-control") == ["no-store"], path
    assert TestClient(app).get("/api/agreement").headers["cache-control"] == "no-store"
    assert "cache-control" not in client.get("/api/catalog").headers


def test_workers_die_with_their_killed_master_and_a_restart_binds_the_port(settings):
    first = LiveServer(server_env(settings), workers=2).start()
    second = first.restarted(workers=1)
    try:
        assert first.kill_master(), "an orphaned worker still holds the port"
        second.start()
        assert httpx.get(second.url + "/healthz").status_code == 200
    finally:
        second.kill()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(first.process.pid, signal.SIGKILL)  # any orphan left by a failure


def one_line_refusal(settings) -> str:
    env = {**os.environ, **server_env(settings)}
    result = subprocess.run([BACKEND, "migrate"], env=env, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    return result.stderr


def test_an_unknown_revision_or_a_missing_version_table_is_one_clear_line(settings):
    engine = make_engine(settings.resolved_database_url)
    upgrade_to_head(engine)
    with engine.begin() as connection:
        connection.execute(sa.text("UPDATE alembic_version SET version_num = 'f00d'"))
    assert "revision 'f00d'" in one_line_refusal(settings)
    with engine.begin() as connection:
        connection.execute(sa.text("DROP TABLE alembic_version"))
    assert "no alembic_version" in one_line_refusal(settings)
    engine.dispose()


@pytest.mark.parametrize("database_url", ["sqlite", "postgresql"], indirect=True)
def test_migration_refusals_on_both_databases(database_url):
    engine = make_engine(database_url)
    upgrade_to_head(engine)
    with engine.begin() as connection:
        connection.execute(sa.text("UPDATE alembic_version SET version_num = 'f00d'"))
    with pytest.raises(MigrationError, match="does not know"):
        upgrade_to_head(engine)
    with engine.begin() as connection:
        connection.execute(sa.text("DELETE FROM alembic_version"))
    with pytest.raises(MigrationError, match="no alembic_version"):
        upgrade_to_head(engine)
    engine.dispose()


@pytest.mark.parametrize("database_url", ["sqlite", "postgresql"], indirect=True)
def test_0004_downgrades_prefer_not_to_say_to_not_given(database_url):
    engine = make_engine(database_url)
    upgrade_to_head(engine)
    with engine.begin() as connection:
        for rid, gender in (("a" * 32, "prefer-not-to-say"), ("b" * 32, "female")):
            connection.execute(sa.insert(RESPONDENTS).values(
                id=rid, locale="en", created_at=NOW, consent_at=NOW, item_order=[],
                option_orders={}))
            connection.execute(sa.text("UPDATE respondents SET gender = :g WHERE id = :id"),
                               {"g": gender, "id": rid})
    migrate(engine, "0003", down=True)
    with engine.connect() as connection:
        genders = dict(connection.execute(sa.text("SELECT id, gender FROM respondents")).all())
    assert genders == {"a" * 32: None, "b" * 32: "female"}
    engine.dispose()
