"""Researcher sessions: argon2-checked logins, server-side sessions behind a signed HttpOnly
cookie, rate-limited attempts.

A login creates a row in ``researcher_sessions`` keyed by the digest of a random id; the cookie
carries that id, signed. A session ends when its researcher logs out, when their password is
reset or an operator revokes their sessions (``backend researcher reset-password | revoke``),
after ``RESEARCHER_IDLE_MINUTES`` unused, and ``SESSION_SECONDS`` after the login in any case.

Every login attempt is counted before its password is checked, per client address first and
then per e-mail (``backend.ratelimit``), and a successful one clears both counts: once an address
has ``LOGIN_FAILURES_PER_ADDRESS`` failures in 15 minutes, or an e-mail
``LOGIN_FAILURES_PER_ACCOUNT``, the next attempt is refused (429) without any argon2 work, the
right password included (accepting it would tell someone guessing from many addresses when they
have found it). The refusals end by themselves as the failures age out of the window. Argon2
costs tens of milliseconds of CPU and 64 MiB per check, so at most ``ARGON2_CONCURRENCY`` run at
once; the callers run in the thread pool, never on the event loop.
"""

from __future__ import annotations

import secrets
import threading
from datetime import UTC, datetime, timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from backend.models import Researcher, ResearcherSession, utcnow
from backend.ratelimit import LOGIN_ADDRESS_ATTEMPTS, LOGIN_ATTEMPTS
from backend.settings import Settings
from backend.tokens import keyed_digest, sign, unsign

RESEARCHER_COOKIE = "dl_researcher"
SESSION_SECONDS = 12 * 3600
"""A researcher session's absolute lifetime, however busy."""
LAST_SEEN_RESOLUTION = timedelta(minutes=1)
"""A session's last use is written at most this often (not on every dashboard request)."""
SESSION_ID_BYTES = 32
ARGON2_CONCURRENCY = 2
"""Password checks at once per process: one per core of the machines we run on."""
password_hasher = PasswordHasher()
_hashing = threading.BoundedSemaphore(ARGON2_CONCURRENCY)
_DUMMY_HASH = password_hasher.hash("not-a-password-of-anyone")


def hash_password(password: str) -> str:
    with _hashing:
        return password_hasher.hash(password)


def _password_matches(stored_hash: str, password: str) -> bool:
    with _hashing:
        try:
            return password_hasher.verify(stored_hash, password)
        except (VerifyMismatchError, InvalidHashError):
            return False


def _session_digest(session_id: str, secret: str) -> str:
    return keyed_digest(session_id, secret, "researcher-session")


def _aware(moment: datetime) -> datetime:
    """SQLite hands times back without their zone; every stored time is UTC."""
    return moment if moment.tzinfo else moment.replace(tzinfo=UTC)


def start_session(session: Session, researcher: Researcher, settings: Settings) -> str:
    """A new session for ``researcher``: its cookie value. Sessions past their absolute
    lifetime (anyone's) are deleted on the way."""
    now = utcnow()
    session.execute(delete(ResearcherSession).where(
        ResearcherSession.created_at < now - timedelta(seconds=SESSION_SECONDS)))
    session_id = secrets.token_urlsafe(SESSION_ID_BYTES)
    session.add(ResearcherSession(
        id_hash=_session_digest(session_id, settings.secret_key), researcher_id=researcher.id,
        created_at=now, last_seen_at=now, idle_timeout_s=settings.researcher_idle_minutes * 60))
    session.commit()
    return sign(session_id, settings.secret_key, "researcher")


def _session_row(session: Session, value: str | None, secret: str) -> ResearcherSession | None:
    session_id = unsign(value, secret, "researcher", max_age_s=SESSION_SECONDS)
    if session_id is None:
        return None
    return session.get(ResearcherSession, _session_digest(session_id, secret))


def _end(session: Session, row: ResearcherSession) -> None:
    """Delete the row (a statement, not the ORM's delete: two requests may end it at once)."""
    session.execute(delete(ResearcherSession).where(ResearcherSession.id_hash == row.id_hash))
    session.commit()


def researcher_from_cookie(session: Session, value: str | None, secret: str) -> Researcher | None:
    """The researcher of a live session: an authentic cookie whose session was neither ended
    nor left unused longer than its idle timeout, at most ``SESSION_SECONDS`` old."""
    row = _session_row(session, value, secret)
    if row is None:
        return None
    now = utcnow()
    last_seen = _aware(row.last_seen_at)
    if (now - last_seen > timedelta(seconds=row.idle_timeout_s)
            or now - _aware(row.created_at) > timedelta(seconds=SESSION_SECONDS)):
        _end(session, row)
        return None
    researcher_id = row.researcher_id
    if now - last_seen > LAST_SEEN_RESOLUTION:
        session.execute(update(ResearcherSession)
                        .where(ResearcherSession.id_hash == row.id_hash)
                        .values(last_seen_at=now))
        session.commit()
    return session.get(Researcher, researcher_id)


def end_session(session: Session, value: str | None, secret: str) -> None:
    """Log out: the session of this cookie ends on the server (a copy of it is refused too)."""
    row = _session_row(session, value, secret)
    if row is not None:
        _end(session, row)


def revoke_sessions(session: Session, researcher_id: int) -> int:
    """End every session of a researcher (the caller commits); how many there were."""
    ended = session.execute(delete(ResearcherSession).where(
        ResearcherSession.researcher_id == researcher_id))
    return ended.rowcount


def _email_key(email: str) -> str:
    return email.strip().lower()


def attempt_allowed(session: Session, email: str, address: str, settings: Settings) -> bool:
    """Count a login attempt from ``address`` for ``email``; False once the address or the
    e-mail has as many failures in the window as the settings allow (the address is asked first;
    an attempt it refuses is counted against neither)."""
    connection, secret = session.connection(), settings.secret_key
    allowed = (LOGIN_ADDRESS_ATTEMPTS.allow(connection, address, secret,
                                            settings.login_failures_per_address)
               and LOGIN_ATTEMPTS.allow(connection, _email_key(email), secret,
                                        settings.login_failures_per_account))
    session.commit()
    return allowed


def check_login(session: Session, email: str, password: str, address: str,
                secret: str) -> Researcher | None:
    """The researcher if the password matches (the counted attempts of their e-mail and of this
    address are then cleared); an unknown e-mail costs the same argon2 check as a known one."""
    researcher = session.scalar(select(Researcher).where(Researcher.email == email.strip()))
    matches = _password_matches(researcher.password_hash if researcher else _DUMMY_HASH,
                                password)
    if researcher is None or not matches:
        return None
    LOGIN_ATTEMPTS.forget(session.connection(), _email_key(email), secret)
    LOGIN_ADDRESS_ATTEMPTS.forget(session.connection(), address, secret)
    session.commit()
    return researcher
