"""The autocommit connection and the transactions taken on it, on SQLite and PostgreSQL."""

from __future__ import annotations

import pytest
from sqlalchemy import func, insert, select

from backend.db import transaction
from backend.models import SessionStart, utcnow

STARTS = SessionStart.__table__


def _count(app) -> int:
    with app.state.engine.connect() as connection:
        return connection.scalar(select(func.count()).select_from(STARTS))


def test_a_failed_transaction_keeps_nothing_and_autocommit_comes_back(app):
    row = {"address_hash": "h", "at": utcnow()}
    with app.state.survey_engine.connect() as connection:
        with pytest.raises(RuntimeError), transaction(connection) as tx:
            tx.execute(insert(STARTS), row)
            raise RuntimeError("fails before the commit")
        assert _count(app) == 0
        with transaction(connection) as tx:
            tx.execute(insert(STARTS), row)
        assert _count(app) == 1
        connection.execute(insert(STARTS), row)  # autocommit again: no commit() follows
    assert _count(app) == 2
