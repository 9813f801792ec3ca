"""The reference the survey's hot path is measured against: a bare FastAPI endpoint that
inserts one answer row and replies, with the same framework, server, workers and database
driver as the survey, and nothing else — no cookie, no respondent state, no order or
attention rules.

- ``POST /bare/answers``, the reference: its INSERT awaited on the survey's own
  ``backend.async_statements`` (the connections, preparation and autocommit an answer's
  statement gets), so that the comparison measures the survey's rules and framework work, not
  a difference in how the two wait for PostgreSQL.
- ``POST /bare/answers-blocking``: the issue's original reference, SQLAlchemy Core on the event
  loop (``backend.db``), which holds the worker while PostgreSQL commits. Saturated, it is bound
  by commit latency, not by CPU (it used 1.4-1.6 of the 2 cores), so it follows the disk's
  moment; kept beside the reference so figures stay comparable with the issue's.

    DATABASE_URL=... uvicorn tests.bench.bare_insert:app --workers 2
"""

from __future__ import annotations

import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from pydantic import BaseModel
from sqlalchemy import Column, Integer, MetaData, String, Table, insert

from backend.async_statements import AsyncStatements
from backend.db import autocommit, make_engine
from backend.settings import Settings

METADATA = MetaData()
BARE_ANSWERS = Table("bare_answers", METADATA,
                     Column("id", Integer, primary_key=True, autoincrement=True),
                     Column("respondent_id", String(32), nullable=False),
                     Column("scenario_id", String(64), nullable=False),
                     Column("option_id", String(64), nullable=False),
                     Column("time_to_answer_ms", Integer, nullable=False))
INSERT = ("INSERT INTO bare_answers (respondent_id, scenario_id, option_id, time_to_answer_ms) "
          "VALUES (%(respondent_id)s, %(scenario_id)s, %(option_id)s, %(time_to_answer_ms)s) "
          "RETURNING id")
"""The reference's one statement, raw SQL for psycopg as the survey's hot statements are."""


class BareAnswer(BaseModel):
    respondent_id: str
    scenario_id: str
    option_id: str
    time_to_answer_ms: int


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    url = os.environ["DATABASE_URL"]
    engine = make_engine(url)
    METADATA.create_all(engine)  # a no-op: the bench creates it before starting the workers
    app.state.engine = autocommit(engine)
    app.state.statements = AsyncStatements(  # the survey's default connections per worker
        url, Settings.model_fields["answer_connections"].default
    ) if engine.dialect.name == "postgresql" else None
    yield
    if app.state.statements is not None:
        await app.state.statements.close()
    engine.dispose()


app = FastAPI(lifespan=lifespan, openapi_url=None)


@app.get("/healthz")
async def healthz() -> dict[str, bool]:
    return {"ok": True}


@app.post("/bare/answers", status_code=201)
async def bare_answer(body: BareAnswer) -> dict[str, bool]:
    """One INSERT awaited, as the survey's answers are (the reference); on SQLite, where the
    survey has no async statements either, the blocking insert."""
    if app.state.statements is None:
        return await bare_answer_blocking(body)
    await app.state.statements.fetchone(INSERT, body.model_dump())
    return {"stored": True}


@app.post("/bare/answers-blocking", status_code=201)
async def bare_answer_blocking(body: BareAnswer) -> dict[str, bool]:
    """One INSERT on the event loop, waiting for the commit (the issue's original reference)."""
    with app.state.engine.connect() as connection:
        connection.execute(insert(BARE_ANSWERS).values(**body.model_dump()))
    return {"stored": True}
