"""The dashboard's reports computed in a process of their own, beside each worker.

A report is mostly Python: with the study's eight policies a poll of the dashboard's panels
costs 50-100 ms of CPU on 111,112 respondents (the per-respondent κ matrix, 40 chi-square
tests, the rows fetched and the JSON encoded). In the worker's thread pool that CPU holds the
worker's interpreter lock, which the event loop serving the survey's answers needs too: the loop
gets it back only every switch interval, so the answers in flight during a poll waited on it.
A child process shares only the cores with them: it opens its own engine, computes the report,
encodes it, and the worker forwards the bytes (tests/backend/test_report_process.py checks the
worker spends almost no CPU on a report).

The child runs at a lower CPU priority (``Settings.report_niceness``): on a machine as busy as
its cores, the survey's worker and PostgreSQL get a core first and a report waits, not an
answer. It starts with the worker's first report (its imports take a few seconds of CPU, which a
worker that never serves a researcher need not pay), and exits with its worker
(``backend.parent_death``). One that dies (killed, out of memory) is replaced, and the report it
was computing is tried once more in the new one.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Literal

from pydantic import BaseModel
from sqlalchemy import Engine
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend import dashboard_queries as q
from backend.db import make_engine, session_factory
from backend.parent_death import exit_with_parent
from backend.settings import Settings
from backend.study_catalog import study

ReportName = Literal["agreement", "groups", "activity", "training"]

ENGINES_KEPT = 4
"""Engines a child keeps open, one per database (a test run's many SQLite files)."""


def _agreement(session: Session, settings: Settings, ex: q.Exclusions, grain: q.Grain
               ) -> BaseModel:
    return q.agreement_report(session, ex, settings.data_dir, grain=grain,
                              study=study(settings))


def _groups(session: Session, settings: Settings, ex: q.Exclusions, grain: q.Grain
            ) -> BaseModel:
    return q.group_report(session, ex, settings.data_dir, grain=grain)


def _activity(session: Session, settings: Settings) -> BaseModel:
    return q.activity_report(session)


def _training(session: Session, settings: Settings) -> BaseModel:
    return q.training_report(session)


REPORTS: dict[str, Callable[..., BaseModel]] = {
    "agreement": _agreement, "groups": _groups, "activity": _activity, "training": _training}


def encoded_report(session: Session, settings: Settings, name: ReportName,
                   params: dict[str, object]) -> bytes:
    """One report as the JSON its route answers with."""
    return REPORTS[name](session, settings, **params).model_dump_json().encode()


_engines: OrderedDict[str, Engine] = OrderedDict()


def _engine(url: str) -> Engine:
    """The child's engine for ``url``, the least recently used one disposed past
    ``ENGINES_KEPT``."""
    engine = _engines.pop(url, None) or make_engine(url)
    _engines[url] = engine
    while len(_engines) > ENGINES_KEPT:
        _engines.popitem(last=False)[1].dispose()
    return engine


def report_in_child(settings: Settings, name: ReportName, params: dict[str, object]) -> bytes:
    """Run in the child: one report, on the child's own connections."""
    with session_factory(_engine(settings.resolved_database_url))() as session:
        return encoded_report(session, settings, name, params)


def _child_started(niceness: int) -> None:
    """The child's initializer: it exits with its worker and yields the CPU to it."""
    exit_with_parent()
    os.nice(niceness)


class ReportProcess:
    """A one-process pool, started on first use and replaced when its process dies."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def _current(self, settings: Settings) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_child_started, initargs=(settings.report_niceness,))
            return self._pool

    def _replace(self, broken: ProcessPoolExecutor) -> None:
        with self._lock:
            if self._pool is broken:
                self._pool = None
        broken.shutdown(wait=False, cancel_futures=True)

    async def report(self, settings: Settings, name: ReportName,
                     params: dict[str, object]) -> bytes:
        """The report computed in the child; if the child died, once more in a new one."""
        pool = self._current(settings)
        try:
            return await asyncio.wrap_future(pool.submit(report_in_child, settings, name, params))
        except BrokenProcessPool:
            self._replace(pool)
        return await asyncio.wrap_future(
            self._current(settings).submit(report_in_child, settings, name, params))


def import_statistics_libraries() -> None:
    """Import what the reports' statistics need (``backend.analysis`` imports scipy and
    statsmodels where it uses them, not with itself): a worker computing its reports in its own
    thread pool (``Settings.report_process`` off) calls this at start, as its first report's
    seconds of imports would hold the interpreter lock the survey's answers need."""
    import scipy.special  # noqa: F401
    import statsmodels.stats.inter_rater  # noqa: F401


REPORT_PROCESS = ReportProcess()
"""This process's reports' child: one per worker, whichever apps the process builds."""


async def report_json(session: Session, settings: Settings, name: ReportName,
                      params: dict[str, object]) -> bytes:
    """A report's JSON, from the child (``Settings.report_process``) or, when it is off, from
    ``session`` in the thread pool."""
    if settings.report_process:
        return await REPORT_PROCESS.report(settings, name, params)
    return await run_in_threadpool(encoded_report, session, settings, name, params)
