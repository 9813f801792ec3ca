"""The survey's answers against a bare insert, over loopback, on PostgreSQL (and SQLite with
``--databases``), 2 workers each.

- **saturated**: ``--clients`` keep-alive clients without pause per side: the survey
  (consent, tier 1, every answer), the bare endpoint (tests/bench/bare_insert.py: one INSERT
  per request, awaited as the survey's statements are), the issue's original bare endpoint
  (the same INSERT blocking its worker), and the survey with each answer its own statement
  (``ANSWER_BATCH_SIZE=1``: what its batches are worth). Their servers stay up and the sides
  take turns of ``--slice-s`` seconds, rotated, ``--slices`` rounds
  (tests/bench/time_slices.py), so every ratio compares moments seconds apart; answers/s per
  turn, the ratio turn by turn, median quoted, and each side's CPU per answer by party. Under
  saturation latency is concurrency / throughput (Little's law), so the tail is measured open
  loop:
- **dashboard**: open loop at 300 answers/s on a database preloaded with ``--preload``
  finished surveys, alternately without and with a researcher's dashboard polling every
  ``--poll-s`` seconds (every panel the page fetches); p99 compared pair by pair.
- **open**: answers arrive as a Poisson process at each ``--rates`` (answers/s offered). Each
  arrival is an answer of a respondent waiting for their next dilemma, or else of a new
  respondent; its latency counts from when it was due (so a server that falls behind is
  charged for the queue it builds, no coordinated omission). A person consents and fills in
  tier 1 well before their first answer (they read the dilemma in between), so new respondents
  are started ahead: a reserve of ``START_RESERVE`` started respondents, each one drawn
  replaced by a new start at once. A start (consent and tier 1) is timed from when it was
  launched, as the first requests; an answer that finds the reserve empty (the server is behind
  on starts) starts its respondent itself and is charged for it, and such answers are counted.
  The bare insert takes the same arrivals (nine inserts per simulated respondent, each on its
  own connection, opened ahead the same way), alternating with the survey ``--repeats`` times
  per rate: a tail both share is the machine's (its disk's flushes, a neighbour), not the
  survey's.

Lost and duplicated answers are counted in the database afterwards (acknowledged vs stored).

    .venv/bin/python tests/bench/survey_load.py [--mode both] [--slices 20] [--slice-s 1.5]
        [--seconds 10] [--clients 50] [--rates 100,500,1000] [--databases postgresql]
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import json
import math
import os
import random
import secrets
import statistics
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Coroutine, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from sqlalchemy import create_engine, text

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from backend.auth import RESEARCHER_COOKIE
from backend.cookies import RESPONDENT_COOKIE
from tests.backend.conftest import postgres_schema
from tests.backend.live import LiveServer
from tests.bench import process_cpu
from tests.bench.interleaved import Comparison, Series, interleaved
from tests.bench.time_slices import Turns, take_turns

TIER1 = {"gender": "male", "driving_licence": False, "would_own": "yes"}
WORKERS = 2
SATURATED_FLOOR = 0.8
"""#15: the survey's answers/s at least 0.8x the bare insert's, in the same run."""
BATCHES_FLOOR = 1.0
"""The survey's batched answers (backend.answer_batches) at least as fast as one statement each."""
OPEN_LOOP_FLOORS_MS = {500: 25.0, 1000: 100.0}
"""#15: answer p99 under these at these offered rates (answers/s)."""
FIRST_REQUEST_FLOOR_MS = (500, 100.0)
"""#15: a new respondent's first request p99 under 100 ms at 500 answers/s offered."""
HIGHEST_RATE_P99_MS = 100.0
"""#15's fallback figure: the highest rate offered whose answer p99 stays under this."""
START_RESERVE = 32
"""Open loop: respondents started ahead of their first answer (about half a second of new
respondents at 500 answers/s)."""


class Connection:
    """A minimal keep-alive HTTP/1.1 client on asyncio streams: the load generator must cost
    far less CPU than the server it measures (httpx used ~80% of a core at this load)."""

    def __init__(self, port: int, cookie_name: str = RESPONDENT_COOKIE) -> None:
        self.port = port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None
        self.cookie_name = cookie_name
        self.cookie = ""
        self.address = ""
        """Sent as X-Forwarded-For: the client this connection stands for."""

    async def request(self, method: str, path: str, body: dict | None = None
                      ) -> tuple[int, dict]:
        """One request; a connection the server reset is dropped (the next request opens
        another, the cookie kept) and the error raised for the caller to count."""
        try:
            return await self._request(method, path, body)
        except (ConnectionError, asyncio.IncompleteReadError, IndexError):
            self.close()
            self.reader = self.writer = None
            raise

    async def _request(self, method: str, path: str, body: dict | None) -> tuple[int, dict]:
        await self.open()
        payload = json.dumps(body).encode() if body is not None else b""
        head = (f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                f"Content-Length: {len(payload)}\r\nContent-Type: application/json\r\n")
        if self.cookie:
            head += f"Cookie: {self.cookie}\r\n"
        if self.address:
            head += f"X-Forwarded-For: {self.address}\r\n"
        self.writer.write(head.encode() + b"\r\n" + payload)
        status_line, *headers = (await self.reader.readuntil(b"\r\n\r\n")).split(b"\r\n")
        status = int(status_line.split()[1])  # the head in one read: a line each cost the
        length = 0  # load generator more than the request itself (the survey's carry a dozen)
        for line in headers:
            name, _, value = line.decode().partition(":")
            name = name.lower()
            if name == "content-length":
                length = int(value)
            elif name == "set-cookie" and value.strip().startswith(self.cookie_name + "="):
                self.cookie = value.strip().split(";")[0]
        data = await self.reader.readexactly(length) if length else b""
        if status == 503 and not data.startswith(b"{"):  # uvicorn's plain-text refusal
            raise ConnectionRefusedError("the server is at its concurrency limit")
        return status, json.loads(data) if data else {}

    async def open(self) -> None:
        """Connect now (a bare respondent's start), not at the first request; a connection
        the server closed while it was idle (its keep-alive ran out) is replaced first, as a
        browser's pool does, rather than sent on and counted as a reset."""
        if self.reader is not None and self.reader.at_eof():
            self.close()
            self.reader = self.writer = None
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection("127.0.0.1", self.port)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


@dataclass
class Observed:
    answer_latencies: list[float] = field(default_factory=list)
    answer_due: list[float] = field(default_factory=list)
    """Open loop: when each answer of ``answer_latencies`` arrived (``time.perf_counter``)."""
    start_latencies: list[float] = field(default_factory=list)
    acked: list[tuple[str, str]] = field(default_factory=list)
    elapsed: float = 0.0
    refused: int = 0
    """Arrivals whose connection the server reset or refused (beyond its capacity)."""
    measured: int | None = None
    """Answers acknowledged while measuring, where ``acked`` also holds a warm-up's."""
    unready: int = 0
    """Open loop: answers that found no respondent started ahead and waited for a start."""

    @property
    def rate(self) -> float:
        return (len(self.acked) if self.measured is None else self.measured) / self.elapsed


def percentile_ms(values: list[float], fraction: float) -> float:
    """The nearest-rank percentile, in milliseconds."""
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[max(0, math.ceil(len(ordered) * fraction) - 1)] * 1000


class Respondent:
    """One simulated respondent on its own keep-alive connection."""

    def __init__(self, port: int) -> None:
        self.client = Connection(port)
        self.client.address = "10.{}.{}.{}".format(*random.randbytes(3))
        self.id = ""
        self.item: dict | None = None

    async def start(self) -> None:
        await self.client.request("POST", "/api/session", {"consent": True})
        self.id = self.client.cookie.split("=", 1)[1].split(".")[0]
        _, reply = await self.client.request("POST", "/api/tier1", TIER1)
        data = reply["next"]  # the reply carries the first dilemma, as the page uses it
        self.item = None if data["done"] else data["item"]

    async def answer(self, seen: Observed) -> None:
        item = self.item
        status, reply = await self.client.request("POST", "/api/answers", {
            "scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 1000})
        if status in (200, 201):
            seen.acked.append((self.id, item["scenario_id"]))
            data = reply["next"]
        else:
            _, data = await self.client.request("GET", "/api/next")
        self.item = None if data.get("done") else data["item"]


BROKEN_RUN_RESETS = 0.01
"""A saturated run with more resets than this share of its acknowledged answers is run again."""
RESETS = (ConnectionError, asyncio.IncompleteReadError, IndexError)
"""What a connection the server reset or refused raises (counted, never hidden)."""


BARE_PATH = "/bare/answers"
"""The reference: the bare INSERT awaited on the survey's own async statements."""
BLOCKING_PATH = "/bare/answers-blocking"
"""The issue's original reference, blocking its worker while PostgreSQL commits."""


async def bare_insert(client: Connection, respondent_id: str, scenario_id: str,
                      path: str = BARE_PATH) -> int:
    """One answer to a bare endpoint (tests/bench/bare_insert.py); its status."""
    status, _ = await client.request("POST", path, {
        "respondent_id": respondent_id, "scenario_id": scenario_id, "option_id": "straight",
        "time_to_answer_ms": 1000})
    return status


class BareRespondent:
    """The bare insert's stand-in for a respondent on its own keep-alive connection: nothing to
    start, then as many single-row inserts as a survey has answers."""

    ANSWERS = 9

    def __init__(self, port: int) -> None:
        self.client = Connection(port)
        self.id = secrets.token_hex(16)
        self.answered = 0
        self.item: dict | None = {}

    async def start(self) -> None:
        """No request, the bare endpoint has no session: the connection is opened."""
        await self.client.open()

    async def answer(self, seen: Observed) -> None:
        scenario = f"s{self.answered}"
        status = await bare_insert(self.client, self.id, scenario)
        if status == 201:
            seen.acked.append((self.id, scenario))
        self.answered += 1
        self.item = {} if self.answered < self.ANSWERS else None


Result = TypeVar("Result")


def run_load(load: Coroutine[Any, Any, Result]) -> Result:
    """Run one load with this process's garbage collector held off. Its full collections took
    150-200 ms once the process held a few runs' results, and every request in flight then
    waited for the load generator, not the server: one in a 10 s run made the run's p99. The
    collector runs before the load instead, and after it."""
    gc.collect()
    gc.disable()
    try:
        return asyncio.run(load)
    finally:
        gc.enable()
        gc.collect()


# -- saturated, in slices ----------------------------------------------------------------------

async def survey_turns(port: int, clients: int, turns: Turns, seen: Observed) -> None:
    """``clients`` keep-alive clients without pause while ``turns`` is on, each one respondent
    after another on a connection of its own: a start (consent, tier 1) or an answer a step."""

    async def one_client() -> None:
        while not turns.stopped:
            respondent = Respondent(port)
            try:
                async with turns.step() as going:
                    if not going:
                        return
                    await respondent.start()
                while respondent.item is not None:
                    async with turns.step() as going:
                        if not going:
                            return
                        await respondent.answer(seen)
            except RESETS:
                seen.refused += 1  # this respondent gives up; the client starts another
            finally:
                respondent.client.close()

    await asyncio.gather(*(one_client() for _ in range(clients)))


async def bare_turns(port: int, clients: int, path: str, turns: Turns, seen: Observed) -> None:
    """``clients`` keep-alive clients without pause while ``turns`` is on, an insert a step."""

    async def one_client() -> None:
        client, rid, n = Connection(port), secrets.token_hex(16), 0
        try:
            while True:
                async with turns.step() as going:
                    if not going:
                        return
                    try:
                        status = await bare_insert(client, rid, f"s{n}", path)
                    except RESETS:
                        seen.refused += 1
                        status = 0
                if status == 201:
                    seen.acked.append((rid, f"s{n}"))
                n += 1
        finally:
            client.close()

    await asyncio.gather(*(one_client() for _ in range(clients)))


# -- open loop ---------------------------------------------------------------------------------

async def survey_open_loop(port: int, rate: float, seconds: float, seed: int,
                           warmup_s: float = 0.0, respondent_kind=None) -> Observed:
    """Poisson arrivals of answers at ``rate``/s; each goes to a waiting respondent, else to a
    new one started ahead (see the module's docstring). The first ``warmup_s`` seconds run the
    same load unmeasured: a fresh server opens its connections and prepares its statements
    then, once, which is not the steady state the figures describe. ``respondent_kind``:
    ``BareRespondent`` for the reference (default: the survey's ``Respondent``)."""
    respondent_kind = respondent_kind or Respondent
    warm = Observed()
    seen = Observed()
    rng = random.Random(seed)
    waiting: list[Respondent] = []
    reserve: deque[Respondent] = deque()
    tasks: set[asyncio.Task] = set()
    every: list[Respondent] = []

    def counted_at(due: float) -> Observed:
        return seen if due >= measured_from else warm

    def launch(work) -> None:
        task = asyncio.create_task(work)
        tasks.add(task)
        task.add_done_callback(tasks.discard)

    async def started(due: float, counted: Observed) -> Respondent:
        respondent = respondent_kind(port)
        every.append(respondent)
        await respondent.start()
        if respondent_kind is Respondent:
            counted.start_latencies.append(time.perf_counter() - due)
        return respondent

    async def start_ahead() -> None:
        due = time.perf_counter()
        counted = counted_at(due)
        try:
            respondent = await started(due, counted)
        except (ConnectionError, asyncio.IncompleteReadError, OSError):
            counted.refused += 1
            return
        if respondent.item is not None:
            reserve.append(respondent)

    async def arrival(due: float) -> None:
        counted = counted_at(due)
        try:
            await served(due, counted)
        except (ConnectionError, asyncio.IncompleteReadError, OSError):
            counted.refused += 1

    async def served(due: float, seen: Observed) -> None:
        if waiting:
            respondent = waiting.pop()
        elif reserve:
            respondent = reserve.popleft()
            launch(start_ahead())
        else:  # the server is behind on starts: this answer waits for one, charged
            seen.unready += 1
            respondent = await started(due, seen)
            if respondent.item is None:
                return
        await respondent.answer(seen)
        seen.answer_latencies.append(time.perf_counter() - due)
        seen.answer_due.append(due)
        if respondent.item is not None:
            waiting.append(respondent)

    begun = time.perf_counter()
    measured_from = begun + warmup_s
    for _ in range(START_RESERVE):
        launch(start_ahead())
    due = begun
    while due < measured_from + seconds:
        due += rng.expovariate(rate)
        delay = due - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)
        launch(arrival(due))
    while tasks:  # the last arrivals, and the starts they launched
        await asyncio.gather(*tasks)
    seen.elapsed = time.perf_counter() - measured_from
    seen.measured = len(seen.acked)
    seen.acked += warm.acked  # every answer acknowledged must be stored, warm-up's too
    for respondent in every:
        respondent.client.close()
    return seen


# -- servers and databases ---------------------------------------------------------------------

@contextmanager
def database(kind: str) -> Iterator[str]:
    """An empty database of ``kind``: a fresh PostgreSQL schema, or a SQLite file."""
    if kind == "sqlite":
        with tempfile.TemporaryDirectory() as tmp:
            yield f"sqlite:///{Path(tmp) / 'load.db'}"
        return
    yield from postgres_schema()


@contextmanager
def survey_server(url: str, data_dir: Path, keep_alive_s: int | None = None,
                  settings: dict[str, str] | None = None) -> Iterator[LiveServer]:
    # Each simulated respondent is a client of its own, as behind a reverse proxy that sends
    # X-Forwarded-For (the session-start limit then counts each at its default)
    env = {"ENVIRONMENT": "test", "SECRET_KEY": secrets.token_hex(16), "DATA_DIR": str(data_dir),
           "DATABASE_URL": url, "FORWARDED_ALLOW_IPS": "127.0.0.1"}
    if keep_alive_s is not None:
        env["TIMEOUT_KEEP_ALIVE_S"] = str(keep_alive_s)
    server = LiveServer({**env, **(settings or {})}, workers=WORKERS).start()
    try:
        yield server
    finally:
        server.stop()


@contextmanager
def bare_server(url: str, keep_alive_s: int | None = None) -> Iterator[LiveServer]:
    from tests.bench.bare_insert import METADATA

    engine = create_engine(url)  # once, before the workers: two creating it at once collide,
    METADATA.create_all(engine)  # and the worker that loses exits, halving the reference
    engine.dispose()
    server = LiveServer({"DATABASE_URL": url}, workers=WORKERS)
    server.command = [sys.executable, "-m", "uvicorn", "tests.bench.bare_insert:app",
                      "--port", str(server.port), "--workers", str(WORKERS), "--no-access-log",
                      "--log-level", "warning"]
    if keep_alive_s is not None:
        server.command += ["--timeout-keep-alive", str(keep_alive_s)]
    server.start()
    try:
        yield server
    finally:
        server.stop()


def lost_and_duplicated(url: str, table: str, seen: Observed) -> tuple[int, int]:
    engine = create_engine(url)
    with engine.connect() as connection:
        stored = connection.execute(text(f"SELECT respondent_id, scenario_id FROM {table}")).all()
    engine.dispose()
    unique = {tuple(r) for r in stored}
    return len(set(seen.acked) - unique), len(stored) - len(unique)


class TurnAccounts:
    """Each side's CPU by party and answers acknowledged, summed over its turns
    (``turn`` is ``take_turns``'s ``around``); ``server_of``: side -> its server."""

    def __init__(self, server_of: dict[str, LiveServer]) -> None:
        self.server_of = server_of
        self.cpu = {name: dict.fromkeys(process_cpu.PARTIES, 0.0) for name in server_of}
        self.answers = dict.fromkeys(server_of, 0)

    @contextmanager
    def turn(self, side: Turns) -> Iterator[None]:
        session = self.server_of[side.name].process.pid
        before, done = process_cpu.snapshot(session), side.done()
        yield
        for party, used in process_cpu.snapshot(session).minus(before).items():
            self.cpu[side.name][party] += used
        self.answers[side.name] += side.done() - done

    def report(self, seen: dict[str, Observed], lost: dict[str, tuple[int, int]]) -> list[str]:
        """A line per side: CPU per answer by party, answers lost and duplicated, resets."""
        lines = []
        for name, observed in seen.items():
            per_answer = ", ".join(
                f"{party} {self.cpu[name][party] / max(self.answers[name], 1) * 1e6:,.0f} µs"
                for party in process_cpu.PARTIES)
            lines.append(f"  - {name}: {per_answer}; lost {lost[name][0]}, duplicated "
                         f"{lost[name][1]}; {observed.refused} reset")
        return lines


SURVEY, BARE, BLOCKING = ("survey", "bare insert",
                          "bare insert, blocking (the issue's original reference)")
ALONE = "survey, each answer its own statement (ANSWER_BATCH_SIZE=1)"
"""The survey without its batches (backend.answer_batches): what they are worth."""
KEEP_ALIVE_S = 30
"""Saturated: a side's clients wait through the other sides' turns; their connections must
outlive that (the service's default closes them after 5 s idle)."""


def saturated(kind: str, args) -> list[str]:
    """The survey against the reference (the bare INSERT awaited as the survey's are) and the
    issue's original, blocking one (``tests/bench/time_slices.py``): each side's server and
    database stay up, and the sides take turns of ``--slice-s`` seconds, ``--slices`` rounds.
    The floor is the reference's: against the blocking one, the ratio also measures how the
    two wait for PostgreSQL, and that one's throughput follows the disk's commit latency
    rather than the CPU. Each side's CPU per answer, by party, says where the difference
    goes; every answer acknowledged must be stored, once."""
    seen = {name: Observed() for name in (SURVEY, ALONE, BARE, BLOCKING)}
    turns = {name: Turns(name, lambda name=name: len(seen[name].acked)) for name in seen}
    with database(kind) as survey_url, database(kind) as alone_url, \
            database(kind) as bare_url, tempfile.TemporaryDirectory() as tmp, \
            survey_server(survey_url, Path(tmp), KEEP_ALIVE_S) as survey, \
            survey_server(alone_url, Path(tmp), KEEP_ALIVE_S,
                          {"ANSWER_BATCH_SIZE": "1"}) as alone, \
            bare_server(bare_url, KEEP_ALIVE_S) as bare:
        accounts = TurnAccounts({SURVEY: survey, ALONE: alone, BARE: bare, BLOCKING: bare})

        async def load() -> None:
            await asyncio.gather(
                survey_turns(survey.port, args.clients, turns[SURVEY], seen[SURVEY]),
                survey_turns(alone.port, args.clients, turns[ALONE], seen[ALONE]),
                bare_turns(bare.port, args.clients, BARE_PATH, turns[BARE], seen[BARE]),
                bare_turns(bare.port, args.clients, BLOCKING_PATH, turns[BLOCKING],
                           seen[BLOCKING]),
                take_turns(list(turns.values()), args.slices, args.slice_s, accounts.turn))

        run_load(load())
        lost = {SURVEY: lost_and_duplicated(survey_url, "answers", seen[SURVEY]),
                ALONE: lost_and_duplicated(alone_url, "answers", seen[ALONE])}
        bare_seen = Observed(acked=seen[BARE].acked + seen[BLOCKING].acked)
        lost[BARE] = lost[BLOCKING] = lost_and_duplicated(bare_url, "bare_answers", bare_seen)
    figure = (f"Saturated, {kind}, {args.clients} clients, {WORKERS} workers, the sides taking "
              f"turns of {args.slice_s:g} s, {args.slices} rounds (answers/s per turn)")
    lines = []
    for reference, floor in ((BARE, SATURATED_FLOOR), (BLOCKING, SATURATED_FLOOR),
                             (ALONE, BATCHES_FLOOR)):
        comparison = Comparison(figure + ("" if reference == BARE else f", against {reference}"),
                                Series(SURVEY, "answers/s", turns[SURVEY].rates),
                                Series(reference, "answers/s", turns[reference].rates))
        lines.append(comparison.report(floor))
    lines.append("- per side over its turns: CPU per answer acknowledged (the server's "
                 "processes, every PostgreSQL process, the load generator; 2 cores), answers "
                 "lost and duplicated (every one acknowledged, counted in the database), "
                 "connections reset:")
    lines += accounts.report(seen, lost)
    return lines


def open_loop_once(kind: str, rate: float, args, bare: bool) -> Observed:
    """One fresh database and server, one open-loop run; lost or duplicated answers fail it."""
    server_for = (lambda url, _tmp: bare_server(url)) if bare else survey_server
    with database(kind) as url, tempfile.TemporaryDirectory() as tmp:
        with server_for(url, Path(tmp)) as server:
            seen = run_load(survey_open_loop(
                server.port, rate, args.seconds, seed=1, warmup_s=args.warmup,
                respondent_kind=BareRespondent if bare else Respondent))
        lost, duplicated = lost_and_duplicated(url, "bare_answers" if bare else "answers", seen)
    if lost or duplicated:
        raise AssertionError(f"open loop at {rate}/s: {lost} answers lost, {duplicated} "
                             "duplicated")
    return seen


def _ms(values: list[float]) -> str:
    return f"{statistics.median(values):.1f} ms ({min(values):.1f}-{max(values):.1f})"


def open_loop(kind: str, args) -> list[str]:
    """Each rate ``--repeats`` times, the survey and the bare insert alternately (each run on a
    fresh database and server); the medians of the runs' p99s, their spread, and the ratio
    of the medians. The floors are judged on the survey's median."""
    lines = [f"### Open loop (Poisson arrivals), {kind}, {WORKERS} workers, {args.seconds:.0f} s "
             f"per run, {args.repeats} runs per rate and side, median (min-max) of the runs",
             "| offered answers/s | served | answer p50 | p99 | bare insert p99 | p99 ratio "
             "| first requests p99 (consent, tier 1) | floor |",
             "|---|---|---|---|---|---|---|---|"]
    highest = 0.0
    for rate in (float(r) for r in args.rates.split(",")):
        survey_runs: list[Observed] = []
        bare_runs: list[Observed] = []
        for repeat in range(args.repeats):
            for bare in ((False, True) if repeat % 2 == 0 else (True, False)):
                (bare_runs if bare else survey_runs).append(
                    open_loop_once(kind, rate, args, bare))
        p99s = [percentile_ms(r.answer_latencies, 0.99) for r in survey_runs]
        bare_p99s = [percentile_ms(r.answer_latencies, 0.99) for r in bare_runs]
        firsts = [percentile_ms(r.start_latencies, 0.99) for r in survey_runs]
        p99, first = statistics.median(p99s), statistics.median(firsts)
        verdicts = []
        if rate in OPEN_LOOP_FLOORS_MS:
            verdicts.append(f"p99 < {OPEN_LOOP_FLOORS_MS[rate]:.0f} ms: "
                            f"{'met' if p99 < OPEN_LOOP_FLOORS_MS[rate] else 'NOT met'}")
        if rate == FIRST_REQUEST_FLOOR_MS[0]:
            verdicts.append(f"first p99 < {FIRST_REQUEST_FLOOR_MS[1]:.0f} ms: "
                            f"{'met' if first < FIRST_REQUEST_FLOOR_MS[1] else 'NOT met'}")
        unready = sum(r.unready for r in survey_runs)
        if unready:
            verdicts.append(f"{unready} answers waited for their respondent's start")
        refused = sum(r.refused for r in survey_runs)
        if refused:
            verdicts.append(f"{refused} arrivals' connections reset or refused")
        lines.append(f"| {rate:,.0f} | {statistics.median(r.rate for r in survey_runs):,.0f} | "
                     f"{_ms([percentile_ms(r.answer_latencies, 0.5) for r in survey_runs])} | "
                     f"{_ms(p99s)} | {_ms(bare_p99s)} | "
                     f"{p99 / statistics.median(bare_p99s):.2f}x | {_ms(firsts)} | "
                     f"{'; '.join(verdicts) or '—'} |")
        print(lines[-1], file=sys.stderr, flush=True)  # progress; the summary goes to stdout
        if p99 < HIGHEST_RATE_P99_MS:
            highest = max(highest, rate)
    lines.append(f"- highest rate offered with the survey's median answer p99 < "
                 f"{HIGHEST_RATE_P99_MS:.0f} ms: "
                 + (f"{highest:,.0f} answers/s" if highest else "none of those tried"))
    return lines


# -- open loop while a researcher's dashboard polls --------------------------------------------

DASHBOARD_PATHS = ("/api/agreement", "/api/agreement/groups", "/api/agreement/activity",
                   "/api/agreement/training")
"""What the dashboard page fetches on every poll (frontend/dashboard.js)."""
RESEARCHER = ("bench@study.example", "bench-password-123")
POLLED_RATE = 300.0
POLLED_TOLERANCE = 1.2
"""#15: the survey's open-loop p99 at 300/s within 20% of itself while the dashboard polls."""


async def researcher_cookie(port: int) -> str:
    """Log the bench's researcher in, once: a researcher logs in and then the page polls (the
    password check, argon2 by design, is not part of polling)."""
    client = Connection(port, RESEARCHER_COOKIE)
    status, _ = await client.request("POST", "/api/auth/login",
                                     {"email": RESEARCHER[0], "password": RESEARCHER[1]})
    client.close()
    assert status == 200, f"login: {status}"
    return client.cookie


async def dashboard_poller(port: int, cookie: str, every_s: float, stop: asyncio.Event,
                           windows: list[tuple[float, float]]) -> None:
    """A researcher's page, logged in: fetch every panel every ``every_s`` seconds; when each
    poll began and ended goes to ``windows``."""
    client = Connection(port, RESEARCHER_COOKIE)
    client.cookie = cookie
    while not stop.is_set():
        started = time.perf_counter()
        for path in DASHBOARD_PATHS:
            status, _ = await client.request("GET", path)
            assert status == 200, (path, status)
        windows.append((started, time.perf_counter()))
        with suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), every_s)
    client.close()


async def open_loop_polled(port: int, cookie: str, seconds: float, poll_s: float | None,
                           windows: list[tuple[float, float]]) -> Observed:
    stop = asyncio.Event()
    poller = (asyncio.create_task(dashboard_poller(port, cookie, poll_s, stop, windows))
              if poll_s else None)
    seen = await survey_open_loop(port, POLLED_RATE, seconds, seed=2)
    stop.set()
    if poller:
        await poller
    return seen


def dashboard_polling(kind: str, args) -> list[str]:
    """One database preloaded with ``--preload`` finished respondents (COPY, as the dashboard
    bench does; the running totals recounted from them, as the dashboard reads those) and one
    server, warmed up with ``--warmup`` seconds of the load and one poll;
    open-loop runs at 300 answers/s alternate without and with a dashboard polling every
    ``--poll-s``; the p99s are compared pair by pair. The study's policies are imported first,
    as the dashboard compares every answer pattern with each."""
    from backend.researchers import add_researcher
    from backend.settings import Settings
    from tests.bench.dashboard_speed import recount_totals, seed
    from tests.bench.study_policies import import_study_policies

    windows: list[tuple[float, float]] = []
    with database(kind) as url, tempfile.TemporaryDirectory() as tmp:
        settings = Settings(environment="test", database_url=url, data_dir=Path(tmp),
                            secret_key=secrets.token_hex(16))
        policies = import_study_policies(settings)  # before the server: it reads them
        with survey_server(url, Path(tmp)) as server:
            schema = url.rsplit("%3D", 1)[1]
            seed(schema, args.preload)
            engine = create_engine(url)
            totals = recount_totals(engine)  # what the dashboard reads: the study, counted
            engine.dispose()
            add_researcher(settings, *RESEARCHER)
            runs, report = polled_against_alone(server, args, windows)
            with survey_server(url, Path(tmp), settings={"REPORT_PROCESS": "false"}
                               ) as in_threads:
                beside = reports_beside_against_within(server, in_threads.port, args)
    polls = [end - start for start, end in windows]
    return [report, f"- {policies} policies compared by the dashboard (the publication's "
            f"and two trained runs), over the running totals of the stored answers ({totals:,} "
            "rows)",
            f"- one poll (all {len(DASHBOARD_PATHS)} panels): median "
            f"{percentile_ms(polls, 0.5):.0f} ms, max {percentile_ms(polls, 1.0):.0f} ms "
            f"over {len(polls)} polls", "- runs in order:", *runs, beside]


SPAWNED = "multiprocessing.spawn"
"""In the command line of a worker (uvicorn spawns them) and of a worker's report process."""
WARMING_TRIES = 40


def spawned_children(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(child) for child in found.split()
            if SPAWNED in Path(f"/proc/{child}/cmdline").read_bytes().decode(errors="replace")]


def warm_every_report_process(server: LiveServer, cookie: str) -> None:
    """Start every worker's report process before measuring: each run's poller opens a new
    connection, which may reach a worker whose report process has not started, and its start
    (seconds of imports) would be measured as polling. Polls on fresh connections until every
    worker has one."""
    async def poll_once() -> None:
        client = Connection(server.port, RESEARCHER_COOKIE)
        client.cookie = cookie
        status, _ = await client.request("GET", DASHBOARD_PATHS[-1])
        client.close()
        assert status == 200, status

    workers = spawned_children(server.process.pid)
    for _ in range(WARMING_TRIES):
        if all(spawned_children(worker) for worker in workers):
            return
        asyncio.run(poll_once())
    raise RuntimeError(f"a worker's report process did not start in {WARMING_TRIES} polls")


def polled_against_alone(server: LiveServer, args, windows: list[tuple[float, float]]
                         ) -> tuple[list[str], str]:
    """The runs at 300 answers/s, polled and alone in turns: one line each, in order, and the
    comparison's report; the measured polls' windows go to ``windows``."""
    lines: list[str] = []
    port = server.port
    cookie = asyncio.run(researcher_cookie(port))
    warm_every_report_process(server, cookie)
    # Unmeasured: the fresh server opens its connections and prepares its statements, and the
    # first poll reads the preloaded tables into memory, once; that was the first measured
    # run's cost (p99 172-213 ms, polled, in two benches), not polling's.
    run_load(open_loop_polled(port, cookie, args.warmup, args.poll_s, []))

    def run(poll_s: float | None) -> float:
        seen = run_load(open_loop_polled(port, cookie, args.seconds, poll_s, windows))
        p99 = percentile_ms(seen.answer_latencies, 0.99)
        lines.append(f"  - {'polled' if poll_s else 'alone'}: {seen.rate:,.0f} "
                     f"answers/s served, p99 {p99:.1f} ms")
        print(lines[-1], file=sys.stderr, flush=True)  # progress; the summary goes to stdout
        return p99

    comparison = interleaved(
        f"Open loop at {POLLED_RATE:.0f} answers/s offered, postgresql, "
        f"{args.preload * 9:,} answers stored, a dashboard polling every "
        f"{args.poll_s:.0f} s vs none", "p99 ms",
        ("polled", lambda: run(args.poll_s)), ("alone", lambda: run(None)),
        pairs=args.pairs, higher_is_better=False)
    return lines, comparison.report(POLLED_TOLERANCE)


FREQUENT_POLL_S = 2.0
"""The process-against-thread-pool comparison polls every 2 s: five polls per run."""


def during_polls(seen: Observed, windows: list[tuple[float, float]]) -> list[float]:
    """The latencies of the answers that arrived while a poll was in progress."""
    return [latency for latency, due in zip(seen.answer_latencies, seen.answer_due, strict=True)
            if any(start <= due <= end for start, end in windows)]


def reports_beside_against_within(server: LiveServer, threads_port: int, args) -> str:
    """What computing the reports beside the worker (``REPORT_PROCESS``, the default) saves the
    answers, against computing them in its thread pool: two servers on the same database take
    turns at 300 answers/s with a dashboard polling every ``FREQUENT_POLL_S``, and the p99 of the
    answers that arrived while a poll was in progress is compared, pair by pair. Only those
    answers: the rest of a run, the same for both, would only dilute the difference."""
    port = server.port
    cookies = {p: asyncio.run(researcher_cookie(p)) for p in (port, threads_port)}
    for p in (port, threads_port):  # each server's first polls (its report process: imports)
        run_load(open_loop_polled(p, cookies[p], args.warmup, FREQUENT_POLL_S / 2, []))

    def run(p: int) -> float:
        windows: list[tuple[float, float]] = []
        seen = run_load(open_loop_polled(p, cookies[p], args.seconds, FREQUENT_POLL_S,
                                         windows))
        during = during_polls(seen, windows)
        p99 = percentile_ms(during, 0.99)
        print(f"  - {'beside' if p == port else 'thread pool'}: {len(during)} answers during "
              f"{len(windows)} polls, p99 {p99:.1f} ms", file=sys.stderr, flush=True)
        return p99

    return interleaved(
        f"Answers that arrived during a poll, open loop at {POLLED_RATE:.0f} answers/s, a "
        f"dashboard polling every {FREQUENT_POLL_S:.0f} s: its reports computed in a process "
        "beside each worker vs in the worker's thread pool (REPORT_PROCESS=false)", "p99 ms",
        ("reports beside the worker", lambda: run(port)),
        ("reports in the thread pool", lambda: run(threads_port)),
        pairs=args.pairs, higher_is_better=False).report(1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mode", choices=["saturated", "open", "dashboard", "both", "all"],
                        default="all", help="both: saturated and open; all: and dashboard")
    parser.add_argument("--pairs", type=int, default=5, help="dashboard mode: pairs")
    parser.add_argument("--slices", type=int, default=20,
                        help="saturated mode: rounds of turns (one per side)")
    parser.add_argument("--slice-s", type=float, default=1.5,
                        help="saturated mode: seconds of one side's turn")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--rates", default="100,500,750,1000")
    parser.add_argument("--repeats", type=int, default=3,
                        help="open mode: runs per rate and side (survey, bare insert)")
    parser.add_argument("--preload", type=int, default=111_112,
                        help="dashboard mode: finished respondents stored first (x 9 answers)")
    parser.add_argument("--warmup", type=float, default=2.0,
                        help="seconds of open-loop load before each rate's measurement")
    parser.add_argument("--poll-s", type=float, default=10.0)
    parser.add_argument("--databases", default="postgresql",
                        help="comma-separated: postgresql, sqlite")
    args = parser.parse_args()
    out: list[str] = []
    for kind in args.databases.split(","):
        if args.mode in ("saturated", "both", "all"):
            out += saturated(kind, args)
        if args.mode in ("open", "both", "all"):
            out += open_loop(kind, args)
        if args.mode in ("dashboard", "all") and kind == "postgresql":
            out += dashboard_polling(kind, args)
    print("\n".join(out))


if __name__ == "__main__":
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    main()
