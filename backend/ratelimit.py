"""Rate limits shared by every worker: one sliding-window counter in the database, used for new
survey sessions per client address and for failed researcher logins per client address and per
e-mail.

Each limit keeps a table of events (a keyed digest of the key, never the address or e-mail
itself, and a time). Recording an event and checking the limit are one statement, an
INSERT ... SELECT that inserts nothing once the key has ``limit`` events in the window: a
respondent's first request is the heaviest in the survey, and concurrent requests may overshoot
by a few at most (it slows floods, it is not a quota). Events older than ``KEPT_WINDOWS``
windows are pruned at most once a window per process.
"""

from __future__ import annotations

import time
from datetime import timedelta

from sqlalchemy import Connection, Integer, Table, bindparam, delete, func, insert, literal, select

from backend.models import LoginAddressAttempt, LoginAttempt, SessionStart, utcnow
from backend.tokens import keyed_digest

KEPT_WINDOWS = 10


class SlidingWindowLimit:
    """At most ``limit`` events per key in any ``window``; ``table`` holds the events (a
    ``key_column`` of 64-character digests and an ``at`` time)."""

    def __init__(self, purpose: str, table: Table, key_column: str, window: timedelta) -> None:
        self.purpose = purpose
        self.window = window
        self.last_prune = float("-inf")
        """When this process last pruned (monotonic seconds)."""
        key, at = table.c[key_column], table.c.at
        # Counting stops at the limit: a busy address (a panel behind one proxy) costs at
        # most ``limit`` index entries a check, not every event of its last window.
        window = (select(literal(1)).select_from(table)
                  .where(key == bindparam("digest"), at >= bindparam("since", type_=at.type))
                  .limit(bindparam("limit", type_=Integer)).subquery())
        recent = select(func.count()).select_from(window).scalar_subquery()
        self._record_unless_over = insert(table).from_select(
            [key_column, "at"],
            select(bindparam("digest", type_=key.type), bindparam("now", type_=at.type))
            .where(bindparam("limit", type_=Integer) > recent)
        ).execution_options(preserve_rowcount=True)  # an INSERT's rowcount is dropped by default
        self._forget = delete(table).where(key == bindparam("digest"))
        self._prune = delete(table).where(at < bindparam("before", type_=at.type))

    def digest(self, key: str, secret: str) -> str:
        return keyed_digest(key, secret, self.purpose)

    def allow(self, conn: Connection, key: str, secret: str, limit: int) -> bool:
        """Record an event for ``key`` unless it already has ``limit`` in the window; True when
        recorded (the caller may go on)."""
        self.prune_if_due(conn)
        recorded = conn.execute(self._record_unless_over, self.window_params(key, secret, limit))
        return recorded.rowcount == 1

    def window_params(self, key: str, secret: str, limit: int) -> dict[str, object]:
        """The parameters of one check: the key's digest, now, the window's start, the limit
        (also for a statement that records the event with more, ``survey.START``)."""
        now = utcnow()
        return {"digest": self.digest(key, secret), "now": now, "since": now - self.window,
                "limit": limit}

    def prune_due(self) -> bool:
        return time.monotonic() - self.last_prune > self.window.total_seconds()

    def prune_if_due(self, conn: Connection) -> None:
        """Delete the events older than ``KEPT_WINDOWS`` windows, at most once a window."""
        if self.prune_due():
            conn.execute(self._prune, {"before": utcnow() - KEPT_WINDOWS * self.window})
            self.last_prune = time.monotonic()

    def forget(self, conn: Connection, key: str, secret: str) -> None:
        """Drop every event of ``key`` (a login that succeeded clears its failures)."""
        conn.execute(self._forget, {"digest": self.digest(key, secret)})


SESSION_STARTS = SlidingWindowLimit("address", SessionStart.__table__, "address_hash",
                                    timedelta(minutes=1))
"""New survey sessions per client address a minute (the limit is a setting)."""
LOGIN_WINDOW = timedelta(minutes=15)
"""The window of both login limits (their sizes are settings)."""
LOGIN_ATTEMPTS = SlidingWindowLimit("login", LoginAttempt.__table__, "email_hash", LOGIN_WINDOW)
"""Researcher logins per e-mail in 15 minutes that did not succeed (a success clears them)."""
LOGIN_ADDRESS_ATTEMPTS = SlidingWindowLimit("login-address", LoginAddressAttempt.__table__,
                                            "address_hash", LOGIN_WINDOW)
"""Researcher logins per client address in 15 minutes that did not succeed (likewise)."""
