"""The study's policies for the dashboard benches: the trainer's publication (its reference
policies) and two tiny trained runs, imported as ``backend import`` imports them. The
dashboard compares respondents with every policy (a κ per answer pattern and policy), so a
bench without them would time a dashboard no study has.

The runs are built once under ``runs/bench-fixtures`` by the trainer's own commands
(tests/backend/trained_fixtures.py; a minute the first time), or taken from
``DILEMMA_TEST_FIXTURES`` when set."""

from __future__ import annotations

from pathlib import Path

from backend.db import make_engine, session_factory
from backend.importer import import_run
from backend.migrate import upgrade_to_head
from backend.publication import import_publication
from backend.settings import Settings
from tests.backend.trained_fixtures import ALGORITHMS, fixtures

BENCH_FIXTURES = Path(__file__).resolve().parents[2] / "runs" / "bench-fixtures"


def import_study_policies(settings: Settings) -> int:
    """Import the publication and the trained runs into ``settings``' data folder and
    database (migrated first); how many policies the dashboard then compares with."""
    built = fixtures(BENCH_FIXTURES)
    publication = import_publication(built / "publication", settings.data_dir)
    engine = make_engine(settings.resolved_database_url)
    try:
        upgrade_to_head(engine)
        with session_factory(engine)() as session:
            for algo in ALGORITHMS:
                import_run(session, built / "runs" / algo, settings.replays_dir)
    finally:
        engine.dispose()
    return publication.reference_policies + len(ALGORITHMS)
