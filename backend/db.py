"""Engine and sessions. SQLite gets WAL, foreign keys and a busy timeout so concurrent requests
wait instead of failing, and synchronous=FULL so a commit survives a power cut, not only a crash
of the server. PostgreSQL connections are not pinged before use (a round trip on every
request); a dropped connection fails its request with 503, is discarded by the pool, and the
client's retry (answers are idempotent) gets a fresh one."""

from __future__ import annotations

import threading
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


class LoopConnection:
    """One autocommit connection kept open for the survey's busiest routes.

    Those routes run on a worker's event loop and never await between their statements, so
    the loop can only ever use the connection for one request at a time: checking one out of
    the pool and back in for every request (the pool's bookkeeping and reset) cost more CPU
    than the request's statement. Should another thread ask while it is in use (a test's
    second client), that caller gets a pooled connection instead. A connection the database
    dropped is replaced on the next use (the request that met the drop is refused with 503,
    as with a pooled one); one an error left in a transaction is rolled back."""

    def __init__(self, engine: Engine) -> None:
        self._engine = engine
        self._lock = threading.Lock()
        self._connection: Connection | None = None

    @contextmanager
    def use(self) -> Iterator[Connection]:
        if not self._lock.acquire(blocking=False):
            with self._engine.connect() as pooled:
                yield pooled
            return
        try:
            connection = self._connection
            if connection is None or connection.closed or connection.invalidated:
                connection = self._connection = self._engine.connect()
            try:
                yield connection
            except BaseException:
                if not connection.invalidated:
                    connection.rollback()
                raise
        finally:
            self._lock.release()


def session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(bind=engine, expire_on_commit=False)

