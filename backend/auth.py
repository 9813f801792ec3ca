"""Researcher sessions: argon2-checked logins, a signed HttpOnly cookie, rate-limited attempts.

Every login attempt is counted by the shared rate limit (``backend.ratelimit``) before its
password is checked, and a successful one clears the count: five failures per e-mail in 15
minutes refuse the next attempt, whichever worker answers. Argon2 costs tens of milliseconds of
CPU and 64 MiB per check, so at most ``ARGON2_CONCURRENCY`` run at once; the callers run in the
thread pool, never on the event loop.
"""

from __future__ import annotations

import threading

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Researcher
from backend.ratelimit import LOGIN_ATTEMPTS, MAX_FAILED_LOGINS
from backend.tokens import sign, unsign

RESEARCHER_COOKIE = "dl_researcher"
SESSION_SECONDS = 12 * 3600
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


def session_cookie(researcher_id: int, secret: str) -> str:
    return sign(str(researcher_id), secret, "researcher")


def researcher_from_cookie(session: Session, value: str | None, secret: str) -> Researcher | None:
    """The researcher of an authentic session cookie at most ``SESSION_SECONDS`` old."""
    researcher_id = unsign(value, secret, "researcher", max_age_s=SESSION_SECONDS)
    if researcher_id is None or not researcher_id.isdigit():
        return None
    return session.get(Researcher, int(researcher_id))


def _email_key(email: str) -> str:
    return email.strip().lower()


def attempt_allowed(session: Session, email: str, secret: str) -> bool:
    """Count a login attempt for ``email``; False (nothing counted) once it has failed
    ``MAX_FAILED_LOGINS`` times in the window."""
    allowed = LOGIN_ATTEMPTS.allow(session.connection(), _email_key(email), secret,
                                   MAX_FAILED_LOGINS)
    session.commit()
    return allowed


def check_login(session: Session, email: str, password: str, secret: str) -> Researcher | None:
    """The researcher if the password matches (their counted attempts are then cleared); an
    unknown e-mail costs the same argon2 check as a known one."""
    researcher = session.scalar(select(Researcher).where(Researcher.email == email.strip()))
    matches = _password_matches(researcher.password_hash if researcher else _DUMMY_HASH,
                                password)
    if researcher is None or not matches:
        return None
    LOGIN_ATTEMPTS.forget(session.connection(), _email_key(email), secret)
    session.commit()
    return researcher
