"""The survey's hottest statements, awaited: an answer's, tier 1's and a new session's one round
trip on PostgreSQL.

The survey's other statements run synchronously (on the event loop, each well under a
millisecond, or in the thread pool where they commit), but while a worker waits for the
database — the statement, and the commit's flush to disk — its loop can serve nobody else.
These requests are most of the survey's traffic, so they are sent on asyncio connections of
psycopg instead: a worker keeps many in flight, PostgreSQL runs them side by side and flushes
their commits together. The connections are few, opened on demand, and kept per event loop (a
connection belongs to the loop it was opened on).
"""

from __future__ import annotations

import asyncio
from collections.abc import Mapping
from contextlib import suppress

import psycopg
from sqlalchemy.engine import make_url


class ConnectionLost(Exception):
    """The database dropped the connection mid-statement: the request may be retried."""


CONNECTION_LOST = "database: connection lost, please retry"
"""What a request that met a dropped connection is refused with (503, ``Retry-After``)."""
RETRY_AFTER_S = 1


def libpq_url(sqlalchemy_url: str) -> str:
    """The same database as a libpq URI (``postgresql+psycopg://`` without the driver)."""
    url = make_url(sqlalchemy_url).set(drivername="postgresql")
    return url.render_as_string(hide_password=False)


class AsyncStatements:
    """At most ``size`` autocommit connections per event loop, each used by one statement
    at a time."""

    def __init__(self, url: str, size: int) -> None:
        self._url = libpq_url(url)
        self._size = size
        self._loop: asyncio.AbstractEventLoop | None = None
        self._idle: list[psycopg.AsyncConnection] = []
        self._slots = asyncio.Semaphore(size)

    def _for_this_loop(self) -> None:
        loop = asyncio.get_running_loop()
        if loop is not self._loop:  # a new loop (a test's second client): start afresh
            self._loop, self._idle, self._slots = loop, [], asyncio.Semaphore(self._size)

    async def fetchone(self, statement: str, params: Mapping[str, object]) -> tuple | None:
        """Run one statement (prepared on its connection) and return its first row."""
        rows = await self._run(statement, params, all_rows=False)
        return rows[0] if rows else None

    async def fetchall(self, statement: str, params: Mapping[str, object]) -> list[tuple]:
        """Run one statement (prepared on its connection) and return all its rows."""
        return await self._run(statement, params, all_rows=True)

    async def _run(self, statement: str, params: Mapping[str, object],
                   all_rows: bool) -> list[tuple]:
        self._for_this_loop()
        slots = self._slots
        async with slots:
            connection = self._idle.pop() if self._idle else None
            try:
                if connection is None:
                    connection = await psycopg.AsyncConnection.connect(self._url,
                                                                       autocommit=True)
                cursor = await connection.execute(statement, params, prepare=True)
                if all_rows:
                    rows = await cursor.fetchall()
                else:
                    row = await cursor.fetchone()
                    rows = [] if row is None else [row]
            except BaseException as error:  # its state unknown: the connection goes
                if connection is not None:
                    await _discard(connection)
                if isinstance(error, psycopg.OperationalError):
                    raise ConnectionLost(str(error)) from error
                raise
            if slots is self._slots:
                self._idle.append(connection)
            return rows

    async def close(self) -> None:
        """Close this loop's idle connections (the worker's, at shutdown)."""
        idle, self._idle = self._idle, []
        for connection in idle:
            await connection.close()


async def _discard(connection: psycopg.AsyncConnection) -> None:
    with suppress(Exception):  # already broken: nothing left to close
        await connection.close()
