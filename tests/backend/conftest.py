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
from backend.settings import Settings

POSTGRES_DSN = "host=127.0.0.1 port=5432 dbname=test user=postgres"
POSTGRES_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
TEST_SECRET = "test-secret-0123456789abcdef"
LOOPBACK_SESSION_LIMIT = 100_000
"""Every test client shares one address; the limit itself is tested with a small value."""


@pytest.fixture(scope="session")
def pictures(tmp_path_factory) -> Path:
    """Render the scene pictures and solve the reference policies once for the session."""
    from backend.dashboard_queries import reference_options
    from trainer.catalog import default_catalog
    from trainer.pictures import write_scene_pictures

    data = tmp_path_factory.mktemp("shared-data")
    write_scene_pictures(list(default_catalog()), data / "pictures")
    reference_options(data)  # solved once; every test's data directory starts with it
    return data


def _postgres_schema() -> Iterator[str]:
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
        yield from _postgres_schema()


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


TINY_TRAIN = ["--steps", "300", "--learning-starts", "100", "--batch-size", "16",
              "--buffer-size", "300", "--eval-episodes", "2", "--hidden", "32", "32"]


@pytest.fixture(scope="session")
def recorded_runs(tmp_path_factory) -> list[Path]:
    """Two tiny trained runs (Rawlsian and baseline), recorded on every catalog scenario."""
    import subprocess
    import sys

    trainer = str(Path(sys.executable).with_name("trainer"))
    root = tmp_path_factory.mktemp("runs")
    runs = []
    for algo in ("rawlsian", "dqn"):
        out = root / algo
        subprocess.run([trainer, "train", "--algo", algo, "--out", str(out), *TINY_TRAIN],
                       check=True, capture_output=True)
        subprocess.run([trainer, "record", str(out), "--all", "--episodes", "2"], check=True,
                       capture_output=True)
        runs.append(out)
    return runs
