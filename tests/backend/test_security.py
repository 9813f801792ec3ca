"""Security headers, cross-site refusal, withdrawal, and export/restore of the study's data."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import func, insert, select

from backend.backup import export_data, restore_data
from backend.db import make_engine
from backend.migrate import upgrade_to_head
from backend.models import Answer, Respondent
from tests.backend.helpers import complete, start


def test_pages_carry_security_headers(client):
    for path in ("/", "/api/catalog", "/dashboard/login", "/replays"):
        headers = client.get(path).headers
        csp = headers["content-security-policy"]
        assert "script-src 'self';" in csp and "frame-ancestors 'self'" in csp
        assert headers["x-content-type-options"] == "nosniff"
    viewer = client.get("/viewer/").headers["content-security-policy"]
    assert "frame-ancestors 'self'" in viewer


def test_cross_site_state_changes_are_refused(client):
    refused = client.post("/api/session", json={"consent": True},
                          headers={"Origin": "https://evil.example"})
    assert refused.status_code == 403 and "cross-site" in refused.json()["detail"]
    same = client.post("/api/session", json={"consent": True},
                       headers={"Origin": "http://testserver"})
    assert same.status_code == 201


def test_a_respondent_can_withdraw(app, client):
    complete(client)
    other = TestClient(app)
    start(other)
    result = client.post("/api/session/withdraw").json()
    assert result == {"withdrawn": True, "answers_deleted": 9}
    with app.state.sessions() as session:
        assert session.scalar(select(func.count()).select_from(Answer)) == 0
        assert session.scalar(select(func.count()).select_from(Respondent)) == 1
    assert client.get("/api/session").status_code == 401


def test_export_and_restore_round_trip(app, settings, tmp_path):
    for _ in range(2):
        complete(TestClient(app))
    path = tmp_path / "study.jsonl"
    counts = export_data(app.state.engine, path)
    assert counts["respondents"] == 2 and counts["answers"] == 18
    assert "password" not in path.read_text() and "researcher" not in path.read_text()
    target = make_engine(f"sqlite:///{tmp_path / 'restored.db'}")
    upgrade_to_head(target)
    assert restore_data(target, path)["answers"] == 18
    with target.connect() as connection:
        restored = connection.execute(select(Answer.respondent_id, Answer.scenario_id,
                                             Answer.option_id).order_by(Answer.id)).all()
    with app.state.sessions() as session:
        original = session.execute(select(Answer.respondent_id, Answer.scenario_id,
                                          Answer.option_id).order_by(Answer.id)).all()
    assert restored == original
    try:
        restore_data(target, path)
    except ValueError as exc:
        assert "empty database" in str(exc)
    else:
        raise AssertionError("restoring twice must be refused")
    target.dispose()


def test_readiness_reports_the_schema_revision(client):
    from backend.migrate import head_revision

    assert client.get("/readyz").json() == {"status": "ready", "revision": head_revision()}


def test_logs_are_json_lines():
    import json
    import logging

    from backend.logs import JsonFormatter

    record = logging.LogRecord("backend", logging.WARNING, __file__, 1, "database %s", ("lost",),
                               None)
    entry = json.loads(JsonFormatter().format(record))
    assert entry["level"] == "warning" and entry["message"] == "database lost"


def test_the_resume_link_reopens_the_session_elsewhere_and_can_withdraw(app, client):
    complete(client)
    link = client.get("/api/session/link").json()["resume_url"]
    token = link.split("resume=", 1)[1]
    elsewhere = TestClient(app)
    assert elsewhere.post("/api/session/resume", json={"token": token}).json()["stage"] == "done"
    assert elsewhere.post("/api/session/withdraw").json()["answers_deleted"] == 9
    forged = TestClient(app).post("/api/session/resume", json={"token": token[:-4] + "0000"})
    assert forged.status_code == 404


def test_new_sessions_are_rate_limited_per_address(settings):
    from backend.app import create_app

    limited = create_app(settings.model_copy(update={"session_starts_per_minute": 3}))
    statuses = [TestClient(limited).post("/api/session", json={"consent": True}).status_code
                for _ in range(4)]
    assert statuses == [201, 201, 201, 429]
    with limited.state.sessions() as session:
        from backend.models import SessionStart

        hashes = {row.address_hash for row in session.scalars(select(SessionStart))}
    assert hashes and all(len(h) == 64 and "testclient" not in h for h in hashes)
    limited.state.engine.dispose()


def test_session_starts_older_than_the_kept_windows_are_pruned(app, monkeypatch):
    from datetime import timedelta

    from backend import ratelimit
    from backend.models import SessionStart, utcnow

    with app.state.engine.begin() as connection:
        connection.execute(insert(SessionStart).values(
            [{"address_hash": "old", "at": utcnow() - timedelta(hours=1)},
             {"address_hash": "recent", "at": utcnow() - timedelta(minutes=2)}]))
    monkeypatch.setattr(ratelimit.SESSION_STARTS, "last_prune", float("-inf"))
    assert TestClient(app).post("/api/session", json={"consent": True}).status_code == 201
    with app.state.sessions() as session:
        kept = {row.address_hash for row in session.scalars(select(SessionStart))}
    assert "old" not in kept and "recent" in kept and len(kept) == 2


def test_cookies_and_tokens_with_any_characters_are_refused_cleanly(client):
    assert client.post("/api/session/resume", json={"token": "é" * 20}).status_code == 404
    client.cookies.set("dl_researcher", "1:2.not-a-mac")
    assert client.get("/api/agreement").status_code == 401


def test_ids_beyond_the_database_range_are_a_422(client):
    complete(client)  # replays answer only finished respondents and researchers
    response = client.get("/api/replays/9223372036854775808")
    assert response.status_code == 422 and "replay_id" in response.json()["detail"]


def test_a_token_signed_for_one_purpose_is_no_other(app, client, settings):
    """The respondent's cookie and the researcher's session share one signing primitive, with
    a salt each: a respondent's token holding a researcher's id is no session."""
    from backend.tokens import sign, unsign

    as_respondent = sign("1", settings.secret_key, "respondent")
    assert unsign(as_respondent, settings.secret_key, "respondent") == "1"
    assert unsign(as_respondent, settings.secret_key, "researcher") is None
    assert unsign(as_respondent, "another-secret-0123456789", "respondent") is None
    client.cookies.set("dl_researcher", as_respondent)
    assert client.get("/api/agreement").status_code == 401


def test_login_attempts_are_stored_as_digests_and_pruned(app, settings, monkeypatch):
    from datetime import timedelta

    from backend import ratelimit
    from backend.models import LoginAttempt, utcnow

    with app.state.engine.begin() as connection:
        connection.execute(insert(LoginAttempt).values(
            [{"email_hash": "old", "at": utcnow() - timedelta(days=1)},
             {"email_hash": "recent", "at": utcnow() - timedelta(minutes=20)}]))
    monkeypatch.setattr(ratelimit.LOGIN_ATTEMPTS, "last_prune", float("-inf"))
    refused = TestClient(app).post("/api/auth/login", json={"email": "Someone@Study.example",
                                                            "password": "wrong"})
    assert refused.status_code == 401
    with app.state.sessions() as session:
        kept = {row.email_hash for row in session.scalars(select(LoginAttempt))}
    assert "old" not in kept and "recent" in kept and len(kept) == 2
    digest = (kept - {"recent"}).pop()
    assert len(digest) == 64 and "someone" not in digest.lower()
