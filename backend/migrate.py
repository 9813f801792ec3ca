"""Bring a database to the newest Alembic revision (run by ``backend migrate`` and on start)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Engine, text

from backend.db import make_engine
from backend.settings import Settings

MIGRATION_LOCK = 731_205
"""PostgreSQL advisory-lock key held while migrating."""
MIGRATIONS_DIR = Path(__file__).resolve().parents[1] / "migrations"


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


def upgrade_to_head(engine: Engine) -> str:
    """Migrate ``engine``'s database to head; returns the revision it is at afterwards."""
    config = alembic_config(str(engine.url.render_as_string(hide_password=False)))
    with engine.begin() as connection:
        if connection.dialect.name == "postgresql":  # one migrator at a time across processes
            connection.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK})
        config.attributes["connection"] = connection
        command.upgrade(config, "head")
    return current_revision(engine)


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def migrated_engine(settings: Settings) -> Engine:
    """The configured database's engine, migrated to head (its data directory created)."""
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.resolved_database_url)
    upgrade_to_head(engine)
    return engine


@cache
def head_revision() -> str:
    """The newest revision in migrations/ (it cannot change while the process runs)."""
    config = alembic_config("sqlite://")
    return ScriptDirectory.from_config(config).get_current_head() or ""
