"""Researcher sessions: argon2-checked logins, a signed HttpOnly cookie, rate-limited attempts.

The failed-attempt log lives in the database, so the limit holds whichever worker answers.
"""

from __future__ import annotations

import hashlib
import hmac
import time
from datetime import timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from backend.cookies import mac
from backend.models import LoginAttempt, Researcher, utcnow

RESEARCHER_COOKIE = "dl_researcher"
SESSION_SECONDS = 12 * 3600
MAX_FAILED_LOGINS = 5
FAILED_LOGIN_WINDOW = timedelta(minutes=15)
password_hasher = PasswordHasher()
_DUMMY_HASH = password_hasher.hash("not-a-password-of-anyone")


def _mac(secret: str, payload: str) -> str:
    return mac(f"researcher:{secret}", payload)


def session_cookie(researcher_id: int, secret: str, now: float | None = None) -> str:
    payload = f"{researcher_id}:{int(now or time.time())}"
    return f"{payload}.{_mac(secret, payload)}"


def researcher_from_cookie(session: Session, value: str | None, secret: str) -> Researcher | None:
    if not value or "." not in value:
        return None
    payload, _, mac = value.rpartition(".")
    if not hmac.compare_digest(mac.encode(), _mac(secret, payload).encode()):
        return None
    researcher_id, _, issued = payload.partition(":")
    if not (researcher_id.isdigit() and issued.isdigit()):
        return None
    if time.time() - int(issued) > SESSION_SECONDS:
        return None
    return session.get(Researcher, int(researcher_id))


def _email_hash(email: str) -> str:
    return hashlib.sha256(email.strip().lower().encode()).hexdigest()


def too_many_attempts(session: Session, email: str) -> bool:
    since = utcnow() - FAILED_LOGIN_WINDOW
    failed = session.scalar(select(func.count()).select_from(LoginAttempt).where(
        LoginAttempt.email_hash == _email_hash(email), LoginAttempt.at >= since))
    return failed >= MAX_FAILED_LOGINS


def check_login(session: Session, email: str, password: str) -> Researcher | None:
    """The researcher if the password matches; a failure is recorded for the rate limit."""
    researcher = session.scalar(select(Researcher).where(Researcher.email == email.strip()))
    try:
        password_hasher.verify(researcher.password_hash if researcher else _DUMMY_HASH, password)
        ok = researcher is not None
    except (VerifyMismatchError, InvalidHashError):
        ok = False
    if not ok:
        session.add(LoginAttempt(email_hash=_email_hash(email)))
        session.commit()
        return None
    session.execute(delete(LoginAttempt).where(LoginAttempt.email_hash == _email_hash(email)))
    session.commit()
    return researcher
