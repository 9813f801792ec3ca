"""Fixtures: the app on a real SQLite file and on the real PostgreSQL at 127.0.0.1:5432.

Each PostgreSQL test gets its own schema, dropped afterwards. PostgreSQL being unreachable fails
the tests instead of skipping them.
"""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.publication import import_publication
from backend.settings import Settings
from tests.backend.trained_fixtures import ALGORITHMS, fixtures

POSTGRES_DSN = "host=127.0.0.1 port=5432 dbname=test user=postgres"
POSTGRES_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
TEST_SECRET = "test-secret-0123456789abcdef"
LOOPBACK_SESSION_LIMIT = 100_000
"""Every test client shares one address; the limit itself is tested with a small value."""


@pytest.fixture(scope="session")
def trained(tmp_path_factory) -> Path:
    """The trainer's publication and two tiny recorded runs (built once, or handed over)."""
    return fixtures(tmp_path_factory.mktemp("trained"))


@pytest.fixture(scope="session")
def pictures(trained, tmp_path_factory) -> Path:
    """A data directory holding the imported publication; every test's data starts as a copy."""
    data = tmp_path_factory.mktemp("shared-data")
    import_publication(trained / "publication", data)
    return data


def postgres_schema() -> Iterator[str]:
    """A fresh schema of the test PostgreSQL, as a database URL, dropped afterwards (also used
    by the benches)."""
    schema = "t_" + secrets.token_hex(6)
    with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
        conn.execute(f'CREATE SCHEMA "{schema}"')
    try:
        yield f"{POSTGRES_URL}?options=-csearch_path%3D{schema}"
    finally:
        with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
            conn.execute(f'DROP SCHEMA "{schema}" CASCADE')


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path) -> Iterator[str]:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'survey.db'}"
    else:
        yield from postgres_schema()


@pytest.fixture
def settings(database_url, pictures, tmp_path) -> Settings:
    import shutil

    data = tmp_path / "data"
    shutil.copytree(pictures, data)
    return Settings(environment="test", secret_key=TEST_SECRET, data_dir=data,
                    database_url=database_url,
                    completion_redirect_url="https://panel.example/complete?cc=ABC",
                    session_starts_per_minute=LOOPBACK_SESSION_LIMIT)


@pytest.fixture
def app(settings):
    application = create_app(settings)
    yield application
    application.state.engine.dispose()


@pytest.fixture
def client(app) -> TestClient:
    return TestClient(app)


@pytest.fixture(scope="session")
def recorded_runs(trained) -> list[Path]:
    """Two tiny trained runs (Rawlsian and baseline), recorded on every catalog scenario."""
    return [trained / "runs" / algo for algo in ALGORITHMS]
