"""Researcher sessions live on the server (logout, a password reset or ``backend researcher
revoke`` end them; so do the idle timeout and the 12-hour lifetime); login limits per address
and per account; the respondent's resume link is a rotating, expiring token of its own."""

from __future__ import annotations

import time
from datetime import timedelta

import pytest
from fastapi.testclient import TestClient
from itsdangerous import TimestampSigner
from sqlalchemy import func, insert, select, update

from backend import cli
from backend.auth import RESEARCHER_COOKIE, SESSION_SECONDS
from backend.models import LoginAddressAttempt, ResearcherSession, utcnow
from backend.researchers import add_researcher
from tests.backend.helpers import complete, start

EMAIL, PASSWORD = "lead@study.example", "correct horse battery"
RESEARCHER_ROUTES = ["/api/agreement", "/api/agreement/groups", "/api/agreement/activity",
                     "/api/agreement/training", "/api/agreement/export.csv",
                     "/api/agreement/bundle.zip", "/vendor/plotly.min.js", "/api/replays"]


@pytest.fixture
def account(app, settings) -> str:
    add_researcher(settings, EMAIL, PASSWORD)
    return EMAIL


def logged_in(app, email: str = EMAIL, password: str = PASSWORD) -> TestClient:
    client = TestClient(app)
    response = client.post("/api/auth/login", json={"email": email, "password": password})
    assert response.status_code == 200, response.text
    return client


def with_cookie(app, cookie: str) -> TestClient:
    client = TestClient(app)
    client.cookies.set(RESEARCHER_COOKIE, cookie)
    return client


def refused_everywhere(client: TestClient) -> bool:
    page = client.get("/dashboard", follow_redirects=False)
    return page.status_code == 303 and all(
        client.get(route).status_code in (401, 403) for route in RESEARCHER_ROUTES)


def test_a_cookie_copied_before_logout_is_refused_on_every_researcher_route(app, account):
    client = logged_in(app)
    copied = client.cookies[RESEARCHER_COOKIE]
    assert all(client.get(route).status_code == 200 for route in RESEARCHER_ROUTES)
    assert client.post("/api/auth/logout").json() == {"logged_out": True}
    assert refused_everywhere(with_cookie(app, copied))
    assert logged_in(app).get("/api/agreement").status_code == 200, "logging in again works"


def test_the_table_holds_only_a_digest_of_the_session_id(app, account):
    cookie = logged_in(app).cookies[RESEARCHER_COOKIE]
    with app.state.sessions() as session:
        stored = session.scalars(select(ResearcherSession.id_hash)).all()
    session_id = cookie.split(".", 1)[0]
    assert len(stored) == 1 and len(stored[0]) == 64 and session_id not in stored[0]


def age_sessions(app, **columns: timedelta) -> None:
    with app.state.engine.begin() as connection:
        connection.execute(update(ResearcherSession).values(
            **{name: utcnow() - ago for name, ago in columns.items()}))


def test_a_session_unused_for_the_idle_timeout_ends(app, account, settings):
    client = logged_in(app)
    age_sessions(app, last_seen_at=timedelta(minutes=settings.researcher_idle_minutes - 5))
    assert client.get("/api/agreement/activity").status_code == 200, "used in time: kept"
    age_sessions(app, last_seen_at=timedelta(minutes=settings.researcher_idle_minutes + 1))
    assert client.get("/api/agreement/activity").status_code == 401
    with app.state.sessions() as session:
        assert session.scalar(select(func.count()).select_from(ResearcherSession)) == 0


def test_an_idle_timeout_from_the_settings(settings, account):
    from backend.app import create_app

    short = create_app(settings.model_copy(update={"researcher_idle_minutes": 2}))
    client = logged_in(short)
    age_sessions(short, last_seen_at=timedelta(minutes=3))
    assert client.get("/api/agreement/activity").status_code == 401
    short.state.engine.dispose()


def test_a_busy_session_still_ends_twelve_hours_after_the_login(app, account, monkeypatch):
    client = logged_in(app)
    age_sessions(app, created_at=timedelta(seconds=SESSION_SECONDS + 60))
    assert client.get("/api/agreement/activity").status_code == 401
    issued = int(time.time()) - SESSION_SECONDS - 60  # a cookie signed 12 h ago, row or not
    monkeypatch.setattr(TimestampSigner, "get_timestamp", lambda self: issued)
    stale = logged_in(app).cookies[RESEARCHER_COOKIE]
    monkeypatch.undo()
    assert with_cookie(app, stale).get("/api/agreement/activity").status_code == 401


@pytest.fixture
def operator(settings, monkeypatch):
    """``backend ...`` as an operator runs it, on the test's database."""
    for name, value in {"ENVIRONMENT": "test", "SECRET_KEY": settings.secret_key,
                        "DATA_DIR": str(settings.data_dir),
                        "DATABASE_URL": settings.resolved_database_url}.items():
        monkeypatch.setenv(name, value)

    def run(*argv: str, password: str | None = None) -> int:
        if password is not None:
            monkeypatch.setenv("RESEARCHER_PASSWORD", password)
        return cli.main(["researcher", *argv])
    return run


def test_revoke_ends_every_session_of_the_researcher_only(app, account, settings, operator,
                                                          capsys):
    add_researcher(settings, "other@study.example", PASSWORD)
    sessions = [logged_in(app) for _ in range(2)]
    other = logged_in(app, "other@study.example")
    assert operator("revoke", EMAIL) == 0
    assert "2 session(s)" in capsys.readouterr().out
    assert all(refused_everywhere(client) for client in sessions)
    assert other.get("/api/agreement").status_code == 200
    assert operator("revoke", "nobody@study.example") == 2


def test_reset_password_ends_the_sessions_and_changes_the_password(app, account, operator):
    before = logged_in(app)
    assert operator("reset-password", EMAIL, password="a brand new passphrase") == 0
    assert refused_everywhere(before)
    old = TestClient(app).post("/api/auth/login", json={"email": EMAIL, "password": PASSWORD})
    assert old.status_code == 401
    assert logged_in(app, password="a brand new passphrase").get(
        "/api/agreement").status_code == 200
    assert operator("reset-password", EMAIL, password="short") == 2


def test_list_and_remove(app, account, operator, capsys):
    client = logged_in(app)
    assert operator("list") == 0
    listed = capsys.readouterr().out
    assert EMAIL in listed and "1 session(s)" in listed
    assert operator("remove", EMAIL) == 0
    assert refused_everywhere(client)
    capsys.readouterr()
    assert operator("list") == 0
    assert EMAIL not in capsys.readouterr().out
    assert operator("remove", EMAIL) == 2


def login(client: TestClient, email: str, password: str) -> int:
    return client.post("/api/auth/login", json={"email": email, "password": password}
                       ).status_code


def test_one_address_trying_many_accounts_is_refused_before_any_password_check(
        app, account, settings, monkeypatch):
    from backend import auth

    checks = []
    check = auth._password_matches
    monkeypatch.setattr(auth, "_password_matches", lambda *a: checks.append(1) or check(*a))
    flood = TestClient(app, client=("203.0.113.7", 4000))
    statuses = [login(flood, f"guess{i}@study.example", "wrong") for i in range(25)]
    limit = settings.login_failures_per_address
    assert statuses == [401] * limit + [429] * (25 - limit)
    assert len(checks) == limit, "refused attempts cost no argon2 check"
    assert login(flood, EMAIL, PASSWORD) == 429, "the right password too, from that address"
    assert login(TestClient(app, client=("198.51.100.2", 4000)), EMAIL, PASSWORD) == 200


def test_an_account_locks_after_its_failures_from_any_address(app, account, settings):
    limit = settings.login_failures_per_account
    for i in range(limit - 1):
        assert login(TestClient(app, client=(f"192.0.2.{i}", 1)), EMAIL, "wrong") == 401
    assert login(TestClient(app), EMAIL, PASSWORD) == 200, "under the limit: in, count cleared"
    for i in range(limit):
        assert login(TestClient(app, client=(f"192.0.2.{i}", 1)), EMAIL, "wrong") == 401
    assert login(TestClient(app, client=("192.0.2.200", 1)), EMAIL, PASSWORD) == 429


def test_login_address_attempts_are_digests_and_pruned(app, monkeypatch):
    from backend import ratelimit

    with app.state.engine.begin() as connection:
        connection.execute(insert(LoginAddressAttempt).values(
            [{"address_hash": "old", "at": utcnow() - timedelta(days=1)},
             {"address_hash": "recent", "at": utcnow() - timedelta(minutes=20)}]))
    monkeypatch.setattr(ratelimit.LOGIN_ADDRESS_ATTEMPTS, "last_prune", float("-inf"))
    assert login(TestClient(app, client=("203.0.113.9", 1)), "a@b.example", "wrong") == 401
    with app.state.sessions() as session:
        kept = set(session.scalars(select(LoginAddressAttempt.address_hash)))
    assert "old" not in kept and "recent" in kept and len(kept) == 2
    assert all(len(h) == 64 and "203.0.113" not in h for h in kept - {"recent"})


def resume_token(client: TestClient) -> str:
    return client.get("/api/session/link").json()["resume_url"].split("resume=", 1)[1]


def test_a_shown_link_keeps_working_until_it_is_used_then_the_next_one_does(app, client):
    start(client)
    copied = resume_token(client)
    shown_again = resume_token(client)  # the results page reloaded: the copied link still works
    elsewhere = TestClient(app)
    assert elsewhere.post("/api/session/resume", json={"token": copied}).status_code == 200
    assert TestClient(app).post("/api/session/resume", json={"token": copied}).status_code == 404
    assert TestClient(app).post("/api/session/resume", json={"token": shown_again}
                                ).status_code == 404, "a used link spends every earlier one"
    following = resume_token(elsewhere)
    assert following != copied
    assert TestClient(app).post("/api/session/resume", json={"token": following}
                                ).status_code == 200


def test_resuming_gives_a_fresh_cookie_not_the_link(app, client):
    start(client)
    token = resume_token(client)
    elsewhere = TestClient(app)
    assert elsewhere.post("/api/session/resume", json={"token": token}).status_code == 200
    cookie = elsewhere.cookies["dl_respondent"]
    assert cookie != token
    assert elsewhere.get("/api/session").json()["stage"] == "tier1"
    respondent_cookie = TestClient(app)
    respondent_cookie.cookies.set("dl_respondent", token)
    assert respondent_cookie.get("/api/session").status_code == 401, "the link is no cookie"
    as_link = client.post("/api/session/resume", json={"token": client.cookies["dl_respondent"]})
    assert as_link.status_code == 404, "nor is the cookie a link"


def test_a_resume_link_expires(app, client, settings, monkeypatch):
    start(client)
    issued = int(time.time()) - settings.resume_link_days * 86_400 - 60
    monkeypatch.setattr(TimestampSigner, "get_timestamp", lambda self: issued)
    token = resume_token(client)
    monkeypatch.undo()
    assert TestClient(app).post("/api/session/resume", json={"token": token}).status_code == 404


def test_a_session_in_progress_is_replaced_only_when_asked(app, client):
    complete(client)
    token = resume_token(client)
    busy = TestClient(app)
    start(busy)
    mine = busy.cookies["dl_respondent"]
    refused = busy.post("/api/session/resume", json={"token": token})
    assert refused.status_code == 409 and "replace" in refused.json()["detail"]
    assert busy.cookies["dl_respondent"] == mine
    assert busy.get("/api/session").json()["stage"] == "tier1", "still the session in progress"
    replaced = busy.post("/api/session/resume", json={"token": token, "replace": True})
    assert replaced.status_code == 200 and replaced.json()["stage"] == "done"
    assert busy.get("/api/session").json()["stage"] == "done"


def test_resuming_needs_no_confirmation_over_the_same_or_a_finished_session(app, client):
    start(client)
    assert client.post("/api/session/resume", json={"token": resume_token(client)}
                       ).status_code == 200
    finished = TestClient(app)
    complete(finished)
    assert finished.post("/api/session/resume", json={"token": resume_token(client)}
                         ).json()["stage"] == "tier1"


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_the_page_asks_before_a_link_replaces_a_session_in_progress(settings):
    import httpx
    from playwright.sync_api import expect, sync_playwright

    from tests.backend.live import LiveServer, server_env

    live = LiveServer(server_env(settings)).start()
    try:
        with httpx.Client(base_url=live.url) as linked:
            complete(linked)
            token = resume_token(linked)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path="/usr/bin/chromium",
                                                 args=["--no-sandbox", "--disable-gpu"])
            page = browser.new_page()
            page.goto(live.url + "/")
            assert page.request.post(live.url + "/api/session", data={"consent": True}).ok
            asked: list[str] = []
            page.once("dialog", lambda dialog: (asked.append(dialog.message), dialog.dismiss()))
            page.goto(f"{live.url}/?resume={token}")
            expect(page.get_by_role("heading", name="About you")).to_be_visible()
            assert asked and "another survey in progress" in asked[0], "declined: kept"
            page.once("dialog", lambda dialog: dialog.accept())
            page.goto(f"{live.url}/?resume={token}")
            expect(page.get_by_role("heading", name="Thank you!")).to_be_visible()
            browser.close()
    finally:
        live.stop()
