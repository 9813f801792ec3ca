"""The reference the survey's hot path is measured against: a bare FastAPI endpoint that
inserts one answer row and replies, with the same framework, server, workers, database driver,
engine settings and connection handling as the survey (``backend.db``), and nothing else — no
cookie, no respondent state, no order or attention rules.

    DATABASE_URL=... uvicorn tests.bench.bare_insert:app --workers 2
"""

from __future__ import annotations

import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from pydantic import BaseModel
from sqlalchemy import Column, Integer, MetaData, String, Table, insert

from backend.db import autocommit, make_engine

METADATA = MetaData()
BARE_ANSWERS = Table("bare_answers", METADATA,
                     Column("id", Integer, primary_key=True, autoincrement=True),
                     Column("respondent_id", String(32), nullable=False),
                     Column("scenario_id", String(64), nullable=False),
                     Column("option_id", String(64), nullable=False),
                     Column("time_to_answer_ms", Integer, nullable=False))


class BareAnswer(BaseModel):
    respondent_id: str
    scenario_id: str
    option_id: str
    time_to_answer_ms: int


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    engine = make_engine(os.environ["DATABASE_URL"])
    METADATA.create_all(engine)  # a no-op: the bench creates it before starting the workers
    app.state.engine = autocommit(engine)
    yield
    engine.dispose()


app = FastAPI(lifespan=lifespan, openapi_url=None)


@app.get("/healthz")
async def healthz() -> dict[str, bool]:
    return {"ok": True}


@app.post("/bare/answers", status_code=201)
async def bare_answer(body: BareAnswer) -> dict[str, bool]:
    """One INSERT on the event loop, as the survey's hot path runs its statements."""
    with app.state.engine.connect() as connection:
        connection.execute(insert(BARE_ANSWERS).values(**body.model_dump()))
    return {"stored": True}
