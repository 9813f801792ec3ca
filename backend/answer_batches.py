"""Answers in turn gathered into one statement while the previous ones are with PostgreSQL.

Each answer alone is one statement and one commit: PostgreSQL initialises its plan, runs it,
commits and wakes its WAL writer for every answer, and the worker pays psycopg's send and
receive for each. Saturated, that per-statement work is most of an answer's cost, though the
rows themselves are cheap (tests/bench/survey_load.py). So a worker sends at most
``in_flight`` batches at a time; answers that arrive meanwhile wait for the next batch and go
together (``survey.IN_TURN_BATCH``), one round trip and one commit for all of them. Under light
load a batch is one answer, sent at once: nobody waits for others to arrive.

A batch holds one answer per respondent and stores what ``survey.IN_TURN`` would store but the
last answer (the completion and its running totals stay with ``IN_TURN``); whatever it did not
store (the last answer, a resubmission, an answer out of turn, or any answer of a batch that
failed) the caller sends alone as ``IN_TURN``, which decides it exactly as before. A lost
connection is raised to every answer of its batch, as it is to an answer alone.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Mapping
from contextlib import suppress
from dataclasses import dataclass, field
from itertools import islice

from backend.async_statements import AsyncStatements, ConnectionLost
from backend.survey import IN_TURN_BATCH, in_turn_batch_params

log = logging.getLogger("backend")

NOT_STORED = None
"""What ``store`` returns for an answer its batch did not store."""
LAST_NEXT_KEPT = 50_000
"""Respondents remembered as one answer from the end, per worker (a few MB)."""


@dataclass
class _Waiting:
    """This event loop's answers waiting for a batch, and the batches it has in flight."""

    loop: asyncio.AbstractEventLoop
    answers: dict[str, tuple[Mapping[str, object], asyncio.Future]] = field(default_factory=dict)
    """respondent -> (``in_turn_params``, the future its row is set on)."""
    in_flight: int = 0
    senders: set[asyncio.Task] = field(default_factory=set)
    """The tasks sending batches (kept: the loop holds only weak references to tasks)."""


class AnswerBatches:
    """Sends answers in turn in batches of at most ``size``, ``in_flight`` batches at a time
    per event loop, on ``statements``' connections."""

    def __init__(self, statements: AsyncStatements, size: int, in_flight: int) -> None:
        self._statements = statements
        self._size = size
        self._in_flight = in_flight
        self._waiting: _Waiting | None = None
        self._last_next: dict[str, str] = {}
        """Respondent -> their last item, once a batch stored the answer before it: their
        answer to it goes alone at once. A hint, bounded, oldest dropped: without it their
        last answer costs a batch's row more, nothing else."""

    def _for_this_loop(self) -> _Waiting:
        loop = asyncio.get_running_loop()
        if self._waiting is None or self._waiting.loop is not loop:  # a test's second client
            self._waiting = _Waiting(loop)
        return self._waiting

    async def store(self, params: Mapping[str, object]) -> tuple | None:
        """Store this answer (``in_turn_params``) with the others waiting; its row as
        ``IN_TURN`` would give it, or ``NOT_STORED``."""
        waiting = self._for_this_loop()
        respondent = str(params["respondent_key"])
        if respondent in waiting.answers:  # one per respondent: the other is sent alone
            return NOT_STORED
        if self._last_next.get(respondent) == params["scenario_id"]:  # the completion: alone
            del self._last_next[respondent]
            return NOT_STORED
        future = waiting.loop.create_future()
        waiting.answers[respondent] = (params, future)
        if waiting.in_flight < self._in_flight:
            waiting.in_flight += 1
            sender = waiting.loop.create_task(self._send(waiting))
            waiting.senders.add(sender)
            sender.add_done_callback(waiting.senders.discard)
        return await future

    async def _send(self, waiting: _Waiting) -> None:
        """Send what is waiting, batch after batch, until nothing is."""
        try:
            while waiting.answers:
                batch = _taken(waiting.answers, self._size)
                with suppress(ConnectionLost):  # raised to its answers; the next may pass
                    await self._settle(batch)
        finally:
            waiting.in_flight -= 1

    async def _settle(self, batch: dict[str, tuple[Mapping[str, object], asyncio.Future]]
                      ) -> None:
        rows: dict[str, tuple] = {}
        try:
            for row in await self._statements.fetchall(
                    IN_TURN_BATCH, in_turn_batch_params([p for p, _ in batch.values()])):
                rows[row[2]] = row
        except (ConnectionLost, asyncio.CancelledError) as lost:
            for _, future in batch.values():
                _set(future, error=lost)
            raise
        except Exception:  # each answer is then decided alone, as before
            log.exception("a batch of %d answers failed; each is sent alone", len(batch))
        for respondent, (_, future) in batch.items():
            row = rows.get(respondent, NOT_STORED)
            if row is not None and row[0] + 2 == len(row[4]):  # the next is the last item
                self._remember_last_next(respondent, row[4][-1])
            _set(future, row=row)

    def _remember_last_next(self, respondent: str, last_item: str) -> None:
        if len(self._last_next) >= LAST_NEXT_KEPT:
            del self._last_next[next(iter(self._last_next))]
        self._last_next[respondent] = last_item


def _taken(answers: dict, size: int) -> dict:
    """The first ``size`` answers waiting, removed from ``answers`` (arrival order)."""
    return {respondent: answers.pop(respondent)
            for respondent in list(islice(answers, size))}


def _set(future: asyncio.Future, row: tuple | None = None,
         error: BaseException | None = None) -> None:
    if future.done():  # its request was cancelled meanwhile
        return
    if error is not None:
        future.set_exception(error)
    else:
        future.set_result(row)
