"""A limit on new survey sessions per client address, shared by every worker (it lives in the
database). The address is stored only as an HMAC with the secret key, and rows older than the
window are pruned as new ones arrive."""

from __future__ import annotations

import hashlib
import hmac
from datetime import timedelta

from sqlalchemy import Connection, bindparam, delete, func, insert, select

from backend.models import SessionStart, utcnow

WINDOW = timedelta(minutes=1)
KEPT_WINDOWS = 10
STARTS = SessionStart.__table__
_RECENT = select(func.count()).select_from(STARTS).where(
    STARTS.c.address_hash == bindparam("digest"), STARTS.c.at >= bindparam("since"))
_PRUNE = delete(STARTS).where(STARTS.c.at < bindparam("before"))
_RECORD = insert(STARTS)


def address_hash(address: str, secret: str) -> str:
    return hmac.new(f"address:{secret}".encode(), address.encode(), hashlib.sha256).hexdigest()


def allow_session_start(conn: Connection, address: str, secret: str, per_minute: int) -> bool:
    """Record a session start from ``address`` unless it already made ``per_minute`` of them.
    Concurrent starts may overshoot the limit by a few: it slows floods, it is not a quota."""
    digest = address_hash(address, secret)
    now = utcnow()
    recent = conn.scalar(_RECENT, {"digest": digest, "since": now - WINDOW})
    if recent >= per_minute:
        return False
    conn.execute(_PRUNE, {"before": now - KEPT_WINDOWS * WINDOW})
    conn.execute(_RECORD, {"address_hash": digest, "at": now})
    return True
