"""Researcher accounts: e-mail and an argon2 password hash; what the ``backend researcher``
commands do (add, list, remove, reset-password, revoke)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.auth import hash_password, revoke_sessions
from backend.db import session_factory
from backend.migrate import migrated_engine
from backend.models import Researcher, ResearcherSession
from backend.settings import Settings

EMAIL = re.compile(r"^[^@\s]+@[^@\s]+\.[^@\s]+$")
MIN_PASSWORD_LENGTH = 10


@dataclass(frozen=True)
class ResearcherAccount:
    email: str
    created_at: datetime
    sessions: int
    """Sessions not ended by a logout or a revocation (some may have timed out meanwhile)."""


@contextmanager
def _session(settings: Settings) -> Iterator[Session]:
    engine = migrated_engine(settings)
    try:
        with session_factory(engine)() as session:
            yield session
    finally:
        engine.dispose()


def _check_password(password: str) -> None:
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"password: at least {MIN_PASSWORD_LENGTH} characters")


def _researcher(session: Session, email: str) -> Researcher:
    researcher = session.scalar(select(Researcher).where(Researcher.email == email))
    if researcher is None:
        raise ValueError(f"email: no researcher {email!r}")
    return researcher


def add_researcher(settings: Settings, email: str, password: str) -> None:
    if not EMAIL.match(email):
        raise ValueError(f"email: {email!r} is not an e-mail address")
    _check_password(password)
    with _session(settings) as session:
        if session.scalar(select(Researcher).where(Researcher.email == email)):
            raise ValueError(f"email: researcher {email!r} already exists")
        session.add(Researcher(email=email, password_hash=hash_password(password)))
        session.commit()


def list_researchers(settings: Settings) -> list[ResearcherAccount]:
    with _session(settings) as session:
        sessions = (select(func.count()).select_from(ResearcherSession)
                    .where(ResearcherSession.researcher_id == Researcher.id)
                    .scalar_subquery())
        rows = session.execute(select(Researcher.email, Researcher.created_at, sessions)
                               .order_by(Researcher.email))
        return [ResearcherAccount(email, created_at, count) for email, created_at, count in rows]


def remove_researcher(settings: Settings, email: str) -> None:
    """Delete the account and end its sessions."""
    with _session(settings) as session:
        researcher = _researcher(session, email)
        revoke_sessions(session, researcher.id)
        session.delete(researcher)
        session.commit()


def reset_password(settings: Settings, email: str, password: str) -> int:
    """Set a new password and end every session of the account; how many were ended."""
    _check_password(password)
    with _session(settings) as session:
        researcher = _researcher(session, email)
        researcher.password_hash = hash_password(password)
        ended = revoke_sessions(session, researcher.id)
        session.commit()
        return ended


def revoke_researcher_sessions(settings: Settings, email: str) -> int:
    """End every session of the account (it may log in again); how many were ended."""
    with _session(settings) as session:
        ended = revoke_sessions(session, _researcher(session, email).id)
        session.commit()
        return ended
