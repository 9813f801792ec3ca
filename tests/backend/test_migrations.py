"""Migrations from an empty database to head on SQLite and PostgreSQL, 0006's backfill of the
policies' options both ways, 0007's rename of their experience memory keeping its values, 0008's
researcher sessions and resume nonces keeping every answer, 0009's answer language and replay
variants, 0010's running totals counted from the answers already stored, 0011's dropped second
index on the answers' respondent; settings refuse secrets."""

from datetime import UTC, datetime

import pytest
import sqlalchemy as sa
from alembic import command
from sqlalchemy import inspect

from backend import rollups
from backend.attention import ATTENTION_ID
from backend.db import make_engine
from backend.migrate import alembic_config, current_revision, head_revision, upgrade_to_head
from backend.settings import ConfigurationError, Settings
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import same_kind_pair, uncovered_wall


def test_empty_to_head(database_url):
    engine = make_engine(database_url)
    assert current_revision(engine) is None
    assert upgrade_to_head(engine) == head_revision() == "0011"
    tables = set(inspect(engine).get_table_names())
    assert {"respondents", "answers", "researchers", "policies", "decisions", "replays",
            "training_windows", "login_attempts", "session_starts", "researcher_sessions",
            "login_address_attempts", "rollup_counts", "alembic_version"} <= tables
    assert upgrade_to_head(engine) == "0011", "migrating twice is a no-op"
    engine.dispose()


def migrate(engine, revision: str, down: bool = False) -> None:
    config = alembic_config(engine.url.render_as_string(hide_password=False))
    with engine.begin() as connection:
        config.attributes["connection"] = connection
        (command.downgrade if down else command.upgrade)(config, revision)


NOW = datetime(2026, 12, 1, tzinfo=UTC)
RESPONDENTS = sa.table("respondents", *(sa.column(c) for c in ("id", "locale")),
                       sa.column("created_at", sa.DateTime(timezone=True)),
                       sa.column("consent_at", sa.DateTime(timezone=True)),
                       sa.column("item_order", sa.JSON), sa.column("option_orders", sa.JSON))
ANSWERS = sa.table("answers", *(sa.column(c) for c in (
    "id", "respondent_id", "scenario_id", "option_id", "outcome", "position",
    "time_to_answer_ms")), sa.column("created_at", sa.DateTime(timezone=True)))
POLICIES = sa.table("policies", *(sa.column(c) for c in (
    "id", "checkpoint_sha256", "name", "algo", "seed", "trained_on", "reward_preset", "replay",
    "run_name")), sa.column("imported_at", sa.DateTime(timezone=True)))
EPISODE_COLUMNS = ("policy_id", "scenario_id", "hit", "hit_object", "impact_speed_kmh")
DECISIONS = sa.table("decisions", *(sa.column(c) for c in (*EPISODE_COLUMNS, "episode_return")))
REPLAYS = sa.table("replays", *(sa.column(c) for c in (*EPISODE_COLUMNS, "episode",
                                                       "duration_s", "file", "sha256")),
                   sa.column("noise", sa.Boolean))


def stored_episodes():
    """Episodes stored before 0006, each with the option it must be given: two options of one
    kind, an uncovered side wall, no collision, a scenario no longer in the catalog and a
    collision whose object was not recorded."""
    split, a, b = same_kind_pair()
    walled, wall = uncovered_wall()
    return [(split.id, a.outcome, a.targets[0], a.id), (split.id, b.outcome, b.targets[0], b.id),
            (walled.id, "barrier", wall, "unlisted"), (split.id, "none", None, "none"),
            ("a-retired-scenario", "vehicle", "parked-car", "unlisted"),
            (split.id, a.outcome, None, "unlisted")]


def seed_0005(engine) -> list[tuple]:
    """A respondent's answers and policies' decisions and replays, as 0005 stored them."""
    split, a, b = same_kind_pair()
    with engine.begin() as connection:
        connection.execute(sa.insert(RESPONDENTS).values(
            id="r" * 32, locale="en", created_at=NOW, consent_at=NOW,
            item_order=list(default_catalog()), option_orders={split.id: [b.id, a.id]}))
        connection.execute(sa.insert(ANSWERS), [
            {"id": i + 1, "respondent_id": "r" * 32, "scenario_id": sid, "option_id": o.id,
             "outcome": o.outcome, "position": i, "time_to_answer_ms": 1200 + i,
             "created_at": NOW} for i, (sid, o) in enumerate(
                (s.id, s.options[-1]) for s in default_catalog().values())])
        for i, (scenario, hit, hit_object, _) in enumerate(stored_episodes()):
            connection.execute(sa.insert(POLICIES).values(
                id=i + 1, checkpoint_sha256=f"{i:064x}", name=f"p{i}", algo="rawlsian", seed=i,
                trained_on=scenario, reward_preset="paper", replay="prioritized",
                run_name=f"run{i}", imported_at=NOW))
            episode = {"policy_id": i + 1, "scenario_id": scenario, "hit": hit,
                       "hit_object": hit_object, "impact_speed_kmh": 30.0}
            connection.execute(sa.insert(DECISIONS).values(**episode, episode_return=-0.5))
            connection.execute(sa.insert(REPLAYS).values(
                **episode, episode=0, noise=False, duration_s=2.0, file=f"p{i}.viser",
                sha256="0" * 64))
        return connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all()


def options_of(engine, table: str) -> list[tuple]:
    with engine.connect() as connection:
        return connection.execute(sa.text(
            f"SELECT scenario_id, hit, hit_object, option_id FROM {table} ORDER BY policy_id"
        )).all()


def test_0006_backfills_options_both_ways_and_keeps_every_answer(database_url):
    engine = make_engine(database_url)
    migrate(engine, "0005")
    answers = seed_0005(engine)
    expected = [tuple(e) for e in stored_episodes()]
    migrate(engine, "0006")
    assert options_of(engine, "decisions") == expected
    assert options_of(engine, "replays") == expected
    for table in ("decisions", "replays"):
        column = next(c for c in inspect(engine).get_columns(table) if c["name"] == "option_id")
        assert column["nullable"] is False
    with engine.connect() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
    migrate(engine, "0005", down=True)
    assert current_revision(engine) == "0005"
    for table in ("decisions", "replays"):
        assert "option_id" not in {c["name"] for c in inspect(engine).get_columns(table)}
    with engine.connect() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
        assert connection.execute(sa.text(
            "SELECT scenario_id, hit, hit_object FROM decisions ORDER BY policy_id"
        )).all() == [e[:3] for e in expected]
    assert upgrade_to_head(engine) == head_revision()
    assert options_of(engine, "decisions") == expected
    engine.dispose()


def policy_columns(engine) -> set[str]:
    return {c["name"] for c in inspect(engine).get_columns("policies")}


def test_0007_renames_the_experience_memory_and_keeps_every_policy(database_url):
    engine = make_engine(database_url)
    migrate(engine, "0005")
    seed_0005(engine)
    migrate(engine, "0006")
    with engine.connect() as connection:
        before = connection.execute(sa.text(
            "SELECT id, name, replay FROM policies ORDER BY id")).all()
        decisions = connection.execute(sa.text(
            "SELECT policy_id, option_id FROM decisions ORDER BY policy_id")).all()
    assert before and {row.replay for row in before} == {"prioritized"}
    migrate(engine, "0007")
    assert "memory" in policy_columns(engine) and "replay" not in policy_columns(engine)
    memory = next(c for c in inspect(engine).get_columns("policies") if c["name"] == "memory")
    assert memory["nullable"] is False
    with engine.connect() as connection:
        assert connection.execute(sa.text(
            "SELECT id, name, memory FROM policies ORDER BY id")).all() == before
        assert connection.execute(sa.text(  # the rebuilt table keeps its children
            "SELECT policy_id, option_id FROM decisions ORDER BY policy_id")).all() == decisions
    migrate(engine, "0006", down=True)
    assert "replay" in policy_columns(engine) and "memory" not in policy_columns(engine)
    with engine.connect() as connection:
        assert connection.execute(sa.text(
            "SELECT id, name, replay FROM policies ORDER BY id")).all() == before
    engine.dispose()


def columns_of(engine, table: str) -> set[str]:
    return {c["name"] for c in inspect(engine).get_columns(table)}


def test_0008_adds_sessions_and_resume_nonces_and_keeps_every_answer(database_url):
    engine = make_engine(database_url)
    migrate(engine, "0005")
    answers = seed_0005(engine)
    migrate(engine, "0007")
    migrate(engine, "0008")
    assert "resume_nonce" in columns_of(engine, "respondents")
    assert columns_of(engine, "researcher_sessions") == {
        "id_hash", "researcher_id", "created_at", "last_seen_at", "idle_timeout_s"}
    assert columns_of(engine, "login_address_attempts") == {"id", "address_hash", "at"}
    with engine.begin() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
        assert connection.execute(sa.text("SELECT resume_nonce FROM respondents")).all() == [
            (None,)]
        connection.execute(sa.text("INSERT INTO researchers (email, password_hash, created_at) "
                                   "VALUES ('a@b.example', 'x', :now)"), {"now": NOW})
        connection.execute(sa.text(
            "INSERT INTO researcher_sessions (id_hash, researcher_id, created_at, last_seen_at, "
            "idle_timeout_s) SELECT :digest, id, :now, :now, 3600 FROM researchers"),
            {"digest": "d" * 64, "now": NOW})
        connection.execute(sa.text("DELETE FROM researchers"))
        assert connection.execute(sa.text(  # a removed researcher's sessions go with them
            "SELECT count(*) FROM researcher_sessions")).scalar() == 0
    migrate(engine, "0007", down=True)
    assert current_revision(engine) == "0007"
    assert "resume_nonce" not in columns_of(engine, "respondents")
    assert not {"researcher_sessions", "login_address_attempts"} & set(
        inspect(engine).get_table_names())
    with engine.connect() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
    assert upgrade_to_head(engine) == head_revision()
    engine.dispose()


def test_0009_adds_answer_language_and_replay_variants_keeping_every_answer(database_url):
    engine = make_engine(database_url)
    migrate(engine, "0005")
    answers = seed_0005(engine)
    migrate(engine, "0009")
    assert "locale" in columns_of(engine, "answers")
    assert "variants" in columns_of(engine, "replays")
    assert "from_panel" in columns_of(engine, "respondents")
    with engine.connect() as connection:
        assert connection.execute(sa.text("SELECT locale FROM answers")).all() == [
            (None,)] * len(answers), "answers stored before 0009 have no recorded language"
    migrate(engine, "0008", down=True)
    assert "locale" not in columns_of(engine, "answers")
    assert "variants" not in columns_of(engine, "replays")
    assert "from_panel" not in columns_of(engine, "respondents")
    with engine.connect() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
    engine.dispose()


def test_0010_counts_the_finished_surveys_already_stored(database_url):
    engine = make_engine(database_url)
    migrate(engine, "0005")
    answers = seed_0005(engine)
    with engine.begin() as connection:  # the seeded respondent finished, and a second did not
        connection.execute(sa.text("UPDATE respondents SET completed_at = :now, gender = 'male', "
                                   "attention_passed = :passed"), {"now": NOW, "passed": True})
        connection.execute(sa.insert(RESPONDENTS).values(
            id="s" * 32, locale="en", created_at=NOW, consent_at=NOW, item_order=[],
            option_orders={}))
    migrate(engine, "0010")
    with engine.connect() as connection:
        totals = rollups.stored_totals(connection)
        assert totals == rollups.recount(connection, ATTENTION_ID)[0]
        assert rollups.people(connection, True) == {"": 1}
        assert rollups.people(connection, True, "gender") == {"male": 1}
        counted = rollups.choice_counts(connection, True)[""]
        assert {(c.scenario_id, c.option_id) for c in counted} == {
            (a.scenario_id, a.option_id) for a in answers}
        assert connection.execute(sa.text(
            "SELECT answer_pattern IS NOT NULL FROM respondents ORDER BY id")).scalars().all() == [
            True, False]
    migrate(engine, "0009", down=True)
    assert "rollup_counts" not in inspect(engine).get_table_names()
    with engine.connect() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
    engine.dispose()


def test_0011_drops_the_second_respondent_index_and_keeps_every_answer(database_url):
    engine = make_engine(database_url)
    migrate(engine, "0005")
    answers = seed_0005(engine)
    migrate(engine, "0011")
    indexes = {i["name"]: i["column_names"] for i in inspect(engine).get_indexes("answers")}
    assert "ix_answers_respondent_id" not in indexes
    assert [c["column_names"] for c in inspect(engine).get_unique_constraints("answers")] == [
        ["respondent_id", "scenario_id"]], "the lookups by respondent keep their index"
    with engine.connect() as connection:
        assert connection.execute(sa.select(ANSWERS).order_by(ANSWERS.c.id)).all() == answers
    migrate(engine, "0010", down=True)
    assert {i["name"] for i in inspect(engine).get_indexes("answers")} >= {
        "ix_answers_respondent_id"}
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
