"""Bring a database to the newest Alembic revision (run by ``backend migrate`` and on start)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.util.exc import CommandError
from sqlalchemy import Connection, Engine, inspect, text

from backend.db import make_engine
from backend.settings import Settings

MIGRATION_LOCK = 731_205
"""PostgreSQL advisory-lock key held while migrating."""
MIGRATIONS_DIR = Path(__file__).resolve().parents[1] / "migrations"
SERVICE_TABLES = frozenset({"respondents", "answers", "researchers", "policies"})
"""Tables of the first revisions: any of them without alembic_version is a database to refuse."""


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


class MigrationError(ValueError):
    """The database is in a state no revision here can migrate from (one line, for the CLI)."""


def upgrade_to_head(engine: Engine) -> str:
    """Migrate ``engine``'s database to head; returns the revision it is at afterwards."""
    config = alembic_config(str(engine.url.render_as_string(hide_password=False)))
    with engine.begin() as connection:
        if connection.dialect.name == "postgresql":  # one migrator at a time across processes
            connection.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK})
        refuse_unknown_state(connection, config)
        config.attributes["connection"] = connection
        try:
            command.upgrade(config, "head")
        except CommandError as exc:
            raise MigrationError(f"database: {' '.join(str(exc).split())}") from exc
    return current_revision(engine)


def refuse_unknown_state(connection: Connection, config: Config) -> None:
    """Refuse a revision no file here defines (a newer release migrated it), and the service's
    tables without ``alembic_version`` (created by hand, or the version table dropped)."""
    revision = MigrationContext.configure(connection).get_current_revision()
    if revision is None:
        known = set(inspect(connection).get_table_names()) & SERVICE_TABLES
        if known:
            raise MigrationError(
                f"database: holds the service's tables ({', '.join(sorted(known))}) but no "
                "alembic_version; restore it from a backup or `alembic stamp` the revision it "
                "is at")
        return
    try:
        found = ScriptDirectory.from_config(config).get_revision(revision)
    except CommandError:
        found = None
    if found is None:
        raise MigrationError(
            f"database: at revision {revision!r}, which this release does not know (migrated "
            f"by a newer one?); newest known is {head_revision()!r}")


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
