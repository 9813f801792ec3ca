"""A limit on new survey sessions per client address, shared by every worker (it lives in the
database). The address is stored only as an HMAC with the secret key, and rows older than the
window are pruned now and then.

Recording a start and checking the limit are one statement (an INSERT ... SELECT that inserts
nothing once the address is over its limit), the first request of every respondent being the
heaviest one in the survey."""

from __future__ import annotations

import time
from datetime import timedelta

from sqlalchemy import Connection, Integer, bindparam, delete, func, insert, select

from backend.cookies import mac
from backend.models import SessionStart, utcnow

WINDOW = timedelta(minutes=1)
KEPT_WINDOWS = 10
STARTS = SessionStart.__table__
_RECENT = (select(func.count()).select_from(STARTS)
           .where(STARTS.c.address_hash == bindparam("digest"),
                  STARTS.c.at >= bindparam("since", type_=STARTS.c.at.type))
           .scalar_subquery())
_RECORD_UNLESS_OVER = insert(STARTS).from_select(
    ["address_hash", "at"],
    select(bindparam("digest", type_=STARTS.c.address_hash.type),
           bindparam("now", type_=STARTS.c.at.type))
    .where(bindparam("per_minute", type_=Integer) > _RECENT)
).execution_options(preserve_rowcount=True)  # an INSERT's rowcount is dropped by default
_PRUNE = delete(STARTS).where(STARTS.c.at < bindparam("before", type_=STARTS.c.at.type))
_last_prune = float("-inf")
"""When this process last pruned (monotonic seconds); pruning once a window is plenty."""


def address_hash(address: str, secret: str) -> str:
    return mac(f"address:{secret}", address)


def allow_session_start(conn: Connection, address: str, secret: str, per_minute: int) -> bool:
    """Record a session start from ``address`` unless it already made ``per_minute`` of them.
    Concurrent starts may overshoot the limit by a few: it slows floods, it is not a quota."""
    global _last_prune
    now = utcnow()
    if time.monotonic() - _last_prune > WINDOW.total_seconds():
        conn.execute(_PRUNE, {"before": now - KEPT_WINDOWS * WINDOW})
        _last_prune = time.monotonic()
    recorded = conn.execute(_RECORD_UNLESS_OVER, {
        "digest": address_hash(address, secret), "now": now, "since": now - WINDOW,
        "per_minute": per_minute})
    return recorded.rowcount == 1
