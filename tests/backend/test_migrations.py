"""Migrations from an empty database to head on SQLite and PostgreSQL; settings refuse secrets."""

import pytest
from sqlalchemy import inspect

from backend.db import make_engine
from backend.migrate import current_revision, head_revision, upgrade_to_head
from backend.settings import ConfigurationError, Settings


def test_empty_to_head(database_url):
    engine = make_engine(database_url)
    assert current_revision(engine) is None
    assert upgrade_to_head(engine) == head_revision() == "0005"
    tables = set(inspect(engine).get_table_names())
    assert {"respondents", "answers", "researchers", "policies", "decisions", "replays",
            "training_windows", "login_attempts", "session_starts", "alembic_version"} <= tables
    assert upgrade_to_head(engine) == "0005", "migrating twice is a no-op"
    engine.dispose()


@pytest.mark.parametrize("secret", ["", "changeme", "dev-secret-not-for-production"])
def test_placeholder_secret_refused_outside_development(secret):
    with pytest.raises(ConfigurationError, match="SECRET_KEY"):
        Settings(environment="production", secret_key=secret)


def test_development_may_use_the_development_secret(tmp_path):
    settings = Settings(environment="development", data_dir=tmp_path)
    assert settings.resolved_database_url.startswith("sqlite:///")
    assert settings.resolved_database_url.endswith("dilemma.db")


def test_postgres_url_gets_the_psycopg_driver():
    settings = Settings(database_url="postgresql://u@h/db")
    assert settings.resolved_database_url == "postgresql+psycopg://u@h/db"
