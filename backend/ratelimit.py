"""A limit on new survey sessions per client address, shared by every worker (it lives in the
database). The address is stored only as an HMAC with the secret key, and rows older than the
window are pruned as new ones arrive."""

from __future__ import annotations

import hashlib
import hmac
from datetime import timedelta

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from backend.models import SessionStart, utcnow

WINDOW = timedelta(minutes=1)


def address_hash(address: str, secret: str) -> str:
    return hmac.new(f"address:{secret}".encode(), address.encode(), hashlib.sha256).hexdigest()


def allow_session_start(session: Session, address: str, secret: str, per_minute: int) -> bool:
    """Record a session start from ``address`` unless it already made ``per_minute`` of them."""
    digest = address_hash(address, secret)
    now = utcnow()
    recent = session.scalar(select(func.count()).select_from(SessionStart).where(
        SessionStart.address_hash == digest, SessionStart.at >= now - WINDOW))
    if recent >= per_minute:
        return False
    session.execute(delete(SessionStart).where(SessionStart.at < now - 10 * WINDOW))
    session.add(SessionStart(address_hash=digest, at=now))
    return True
