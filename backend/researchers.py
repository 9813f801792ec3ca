"""Researcher accounts: e-mail and an argon2 password hash."""

from __future__ import annotations

import re

from sqlalchemy import select

from backend.auth import hash_password
from backend.db import session_factory
from backend.migrate import migrated_engine
from backend.models import Researcher
from backend.settings import Settings

EMAIL = re.compile(r"^[^@\s]+@[^@\s]+\.[^@\s]+$")
MIN_PASSWORD_LENGTH = 10


def add_researcher(settings: Settings, email: str, password: str) -> None:
    if not EMAIL.match(email):
        raise ValueError(f"email: {email!r} is not an e-mail address")
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"password: at least {MIN_PASSWORD_LENGTH} characters")
    engine = migrated_engine(settings)
    with session_factory(engine)() as session:
        if session.scalar(select(Researcher).where(Researcher.email == email)):
            raise ValueError(f"email: researcher {email!r} already exists")
        session.add(Researcher(email=email, password_hash=hash_password(password)))
        session.commit()
