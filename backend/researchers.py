"""Researcher accounts: e-mail and an argon2 password hash."""

from __future__ import annotations

import re

from argon2 import PasswordHasher
from sqlalchemy import select

from backend.db import make_engine, session_factory
from backend.migrate import upgrade_to_head
from backend.models import Researcher
from backend.settings import Settings

EMAIL = re.compile(r"^[^@\s]+@[^@\s]+\.[^@\s]+$")
MIN_PASSWORD_LENGTH = 10
hasher = PasswordHasher()


def add_researcher(settings: Settings, email: str, password: str) -> None:
    if not EMAIL.match(email):
        raise ValueError(f"email: {email!r} is not an e-mail address")
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"password: at least {MIN_PASSWORD_LENGTH} characters")
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.resolved_database_url)
    upgrade_to_head(engine)
    with session_factory(engine)() as session:
        if session.scalar(select(Researcher).where(Researcher.email == email)):
            raise ValueError(f"email: researcher {email!r} already exists")
        session.add(Researcher(email=email, password_hash=hasher.hash(password)))
        session.commit()
