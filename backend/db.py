"""Engine and sessions. SQLite gets WAL, foreign keys and a busy timeout so concurrent requests
wait instead of failing, and synchronous=FULL so a commit survives a power cut, not only a crash
of the server. PostgreSQL connections are not pinged before use (a round trip on every
request); a dropped connection fails its request with 503, is discarded by the pool, and the
client's retry (answers are idempotent) gets a fresh one."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from sqlalchemy import Connection, Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 10_000
POOL_SIZE = 5
POOL_OVERFLOW = 10
AUTOCOMMIT = "AUTOCOMMIT"


def make_engine(url: str) -> Engine:
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"check_same_thread": False,
                                                  "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(connection, _record) -> None:
            cursor = connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
            cursor.execute("PRAGMA synchronous=FULL")
            cursor.close()

        return engine
    return create_engine(url, pool_size=POOL_SIZE, max_overflow=POOL_OVERFLOW)


def autocommit(engine: Engine) -> Engine:
    """The same pool, with every statement committed as it runs: the survey's writes are each
    one statement, so this saves the BEGIN and COMMIT round trips of a transaction."""
    return engine.execution_options(isolation_level=AUTOCOMMIT)


@contextmanager
def transaction(autocommit_connection: Connection) -> Iterator[Connection]:
    """A real transaction on an autocommit connection, for the few writes that must commit
    together; the connection is back to autocommit afterwards."""
    connection = autocommit_connection
    connection.commit()  # ends SQLAlchemy's logical transaction; nothing is pending in autocommit
    connection.execution_options(isolation_level=connection.default_isolation_level)
    try:
        with connection.begin():
            yield connection
    finally:
        if not connection.invalidated:
            connection.execution_options(isolation_level=AUTOCOMMIT)


def session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)

