"""The survey's answers against a bare insert, over loopback, on PostgreSQL (and SQLite with
``--databases``), 2 workers each.

- **saturated**: ``--clients`` keep-alive clients without pause for ``--seconds``; the survey
  (consent, tier 1, every answer), the bare endpoint (tests/bench/bare_insert.py: one INSERT
  per request, awaited as the survey's statements are) and the issue's original bare endpoint
  (the same INSERT blocking its worker) take turns ``--pairs`` times; answers/s, latency
  percentiles and the ratio to each bare insert round by round, median quoted. Under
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

    .venv/bin/python tests/bench/survey_load.py [--mode both] [--pairs 5] [--seconds 10]
        [--clients 50] [--rates 100,500,1000] [--databases postgresql]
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
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Coroutine, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import uvloop
from sqlalchemy import create_engine, text

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from backend.auth import RESEARCHER_COOKIE
from backend.cookies import RESPONDENT_COOKIE
from tests.backend.conftest import postgres_schema
from tests.backend.live import LiveServer
from tests.bench import process_cpu
from tests.bench.interleaved import interleaved, interleaved_against

TIER1 = {"gender": "male", "driving_licence": False, "would_own": "yes"}
WORKERS = 2
SATURATED_FLOOR = 0.8
"""#15: the survey's answers/s at least 0.8x the bare insert's, in the same run."""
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
        """Connect now (a bare respondent's start), not at the first request."""
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection("127.0.0.1", self.port)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


@dataclass
class Observed:
    answer_latencies: list[float] = field(default_factory=list)
    start_latencies: list[float] = field(default_factory=list)
    acked: list[tuple[str, str]] = field(default_factory=list)
    elapsed: float = 0.0
    refused: int = 0
    """Arrivals whose connection the server reset or refused (beyond its capacity)."""
    measured: int | None = None
    """Answers acknowledged while measuring, where ``acked`` also holds a warm-up's."""
    unready: int = 0
    """Open loop: answers that found no respondent started ahead and waited for a start."""
    cpu: dict[str, float] = field(default_factory=dict)
    """CPU seconds each party used during the load (``process_cpu.PARTIES``)."""

    def cpu_per_answer_us(self) -> dict[str, float]:
        return {party: used / len(self.acked) * 1e6 for party, used in self.cpu.items()}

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
    """Run one load on uvloop, as the servers run, with this process's garbage collector held
    off. The load generator shares the 2 cores with the server it measures, so its own CPU
    per request is taken from the server (uvloop halves the event loop's share of it). Its
    full collections took 150-200 ms once the process held a few runs' results, and every
    request in flight then waited for the load generator, not the server: one in a 10 s run
    made the run's p99. The collector runs before the load instead, and after it."""
    gc.collect()
    gc.disable()
    try:
        return uvloop.run(load)
    finally:
        gc.enable()
        gc.collect()


# -- saturated ---------------------------------------------------------------------------------

async def survey_saturated(port: int, clients: int, seconds: float) -> Observed:
    seen = Observed()
    deadline = time.perf_counter() + seconds

    async def one_client() -> None:
        while time.perf_counter() < deadline:
            respondent = Respondent(port)
            try:
                started = time.perf_counter()
                await respondent.start()
                seen.start_latencies.append(time.perf_counter() - started)
                while respondent.item is not None and time.perf_counter() < deadline:
                    started = time.perf_counter()
                    await respondent.answer(seen)
                    seen.answer_latencies.append(time.perf_counter() - started)
            except RESETS:
                seen.refused += 1  # this respondent gives up; the client starts another
            finally:
                respondent.client.close()

    started = time.perf_counter()
    await asyncio.gather(*(one_client() for _ in range(clients)))
    seen.elapsed = time.perf_counter() - started
    return seen


async def bare_saturated(port: int, clients: int, seconds: float, path: str = BARE_PATH
                         ) -> Observed:
    seen = Observed()
    deadline = time.perf_counter() + seconds

    async def one_client() -> None:
        client, rid, n = Connection(port), secrets.token_hex(16), 0
        try:
            while time.perf_counter() < deadline:
                started = time.perf_counter()
                try:
                    status = await bare_insert(client, rid, f"s{n}", path)
                except RESETS:
                    seen.refused += 1
                    n += 1
                    continue
                seen.answer_latencies.append(time.perf_counter() - started)
                if status == 201:
                    seen.acked.append((rid, f"s{n}"))
                n += 1
        finally:
            client.close()

    started = time.perf_counter()
    await asyncio.gather(*(one_client() for _ in range(clients)))
    seen.elapsed = time.perf_counter() - started
    return seen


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
def survey_server(url: str, data_dir: Path) -> Iterator[LiveServer]:
    # Each simulated respondent is a client of its own, as behind a reverse proxy that sends
    # X-Forwarded-For (the session-start limit then counts each at its default)
    env = {"ENVIRONMENT": "test", "SECRET_KEY": secrets.token_hex(16), "DATA_DIR": str(data_dir),
           "DATABASE_URL": url, "FORWARDED_ALLOW_IPS": "127.0.0.1"}
    server = LiveServer(env, workers=WORKERS).start()
    try:
        yield server
    finally:
        server.stop()


@contextmanager
def bare_server(url: str) -> Iterator[LiveServer]:
    from tests.bench.bare_insert import METADATA

    engine = create_engine(url)  # once, before the workers: two creating it at once collide,
    METADATA.create_all(engine)  # and the worker that loses exits, halving the reference
    engine.dispose()
    server = LiveServer({"DATABASE_URL": url}, workers=WORKERS)
    server.command = [sys.executable, "-m", "uvicorn", "tests.bench.bare_insert:app",
                      "--port", str(server.port), "--workers", str(WORKERS), "--no-access-log",
                      "--log-level", "warning"]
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


def measured(label: str, kind: str, run: Callable[[int], Observed], server_for,
             table: str, lines: list[str], cpu: list[dict[str, float]]) -> float:
    """One fresh database and server, one load; a line of figures; its answers/s. A run whose
    server reset more connections than ``BROKEN_RUN_RESETS`` of the answers it acknowledged
    (a server that came up broken, seen once in many runs) is reported and run again, once."""
    for attempt in range(2):
        with database(kind) as url, tempfile.TemporaryDirectory() as tmp:
            with server_for(url, Path(tmp)) as server:
                before = process_cpu.snapshot(server.process.pid)
                seen = run(server.port)
                seen.cpu = process_cpu.snapshot(server.process.pid).minus(before)
            lost, duplicated = lost_and_duplicated(url, table, seen)
        if attempt or seen.refused <= BROKEN_RUN_RESETS * len(seen.acked):
            break
        lines.append(f"  - {label}: run again, {seen.refused} connections reset against "
                     f"{len(seen.acked)} answers acknowledged")
    lines.append(f"  - {label}: {seen.rate:,.0f} answers/s, answer p50 "
                 f"{percentile_ms(seen.answer_latencies, 0.5):.1f} ms, p99 "
                 f"{percentile_ms(seen.answer_latencies, 0.99):.1f} ms; acknowledged "
                 f"{len(seen.acked)}, lost {lost}, duplicated {duplicated}"
                 + (f"; {seen.refused} connections reset" if seen.refused else "")
                 + "; CPU per answer: " + _cpu_us(seen.cpu_per_answer_us()))
    print(lines[-1], file=sys.stderr, flush=True)  # progress; the summary goes to stdout
    cpu.append(seen.cpu_per_answer_us())
    return seen.rate


def _cpu_us(per_party: dict[str, float]) -> str:
    return ", ".join(f"{party} {per_party[party]:,.0f} µs" for party in process_cpu.PARTIES)


def saturated(kind: str, args) -> list[str]:
    """The survey against the reference (the bare INSERT awaited as the survey's are) and the
    issue's original, blocking one, in turn ``--pairs`` times; each run on a fresh database
    and server. The floor is the reference's: against the blocking one, the ratio also
    measures how the two wait for PostgreSQL, and that one's throughput follows the disk's
    commit latency rather than the CPU. Each side's CPU per answer, by party, says where the
    difference goes."""
    lines: list[str] = []
    cpu: dict[str, list[dict[str, float]]] = {}

    def side(label: str, load: Callable[[int], Coroutine[Any, Any, Observed]], server_for,
             table: str):
        return label, lambda: measured(label, kind, lambda port: run_load(load(port)),
                                       server_for, table, lines, cpu.setdefault(label, []))

    def bare(path: str, label: str):
        return side(label, lambda port: bare_saturated(port, args.clients, args.seconds, path),
                    lambda url, _tmp: bare_server(url), "bare_answers")

    against_reference, against_blocking = interleaved_against(
        f"Saturated, {kind}, {args.clients} clients, {WORKERS} workers, {args.seconds:.0f} s "
        "each", "answers/s",
        side("survey", lambda port: survey_saturated(port, args.clients, args.seconds),
             survey_server, "answers"),
        [bare(BARE_PATH, "bare insert"),
         bare(BLOCKING_PATH, "bare insert, blocking (the issue's original reference)")],
        rounds=args.pairs)
    return [against_reference.report(SATURATED_FLOOR),
            against_blocking.report(SATURATED_FLOOR),
            "- CPU per answer acknowledged, median of the runs (the server's processes, every "
            "PostgreSQL process, the load generator; 2 cores):",
            *(f"  - {label}: " + _cpu_us({party: statistics.median(run[party] for run in runs)
                                          for party in process_cpu.PARTIES})
              for label, runs in cpu.items()),
            "- runs in order:", *lines]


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
                           polls: list[float]) -> None:
    """A researcher's page, logged in: fetch every panel every ``every_s`` seconds."""
    client = Connection(port, RESEARCHER_COOKIE)
    client.cookie = cookie
    while not stop.is_set():
        started = time.perf_counter()
        for path in DASHBOARD_PATHS:
            status, _ = await client.request("GET", path)
            assert status == 200, (path, status)
        polls.append(time.perf_counter() - started)
        with suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), every_s)
    client.close()


async def open_loop_polled(port: int, cookie: str, seconds: float, poll_s: float | None,
                           polls: list[float]) -> Observed:
    stop = asyncio.Event()
    poller = (asyncio.create_task(dashboard_poller(port, cookie, poll_s, stop, polls))
              if poll_s else None)
    seen = await survey_open_loop(port, POLLED_RATE, seconds, seed=2)
    stop.set()
    if poller:
        await poller
    return seen


def dashboard_polling(kind: str, args) -> list[str]:
    """One database preloaded with ``--preload`` finished respondents (COPY, as the dashboard
    bench does) and one server, warmed up with ``--warmup`` seconds of the load and one poll;
    open-loop runs at 300 answers/s alternate without and with a dashboard polling every
    ``--poll-s``; the p99s are compared pair by pair."""
    from backend.researchers import add_researcher
    from backend.settings import Settings
    from tests.bench.dashboard_speed import seed

    lines: list[str] = []
    polls: list[float] = []
    with database(kind) as url, tempfile.TemporaryDirectory() as tmp, \
            survey_server(url, Path(tmp)) as server:
        schema = url.rsplit("%3D", 1)[1]
        seed(schema, args.preload)
        settings = Settings(environment="test", database_url=url, data_dir=Path(tmp),
                            secret_key=secrets.token_hex(16))
        add_researcher(settings, *RESEARCHER)
        cookie = asyncio.run(researcher_cookie(server.port))
        # Unmeasured: the fresh server opens its connections and prepares its statements, and
        # the first poll reads the preloaded tables into memory, once; that was the first
        # measured run's cost (p99 172-213 ms, polled, in two benches), not polling's.
        run_load(open_loop_polled(server.port, cookie, args.warmup, args.poll_s, []))

        def run(poll_s: float | None) -> float:
            seen = run_load(open_loop_polled(server.port, cookie, args.seconds, poll_s,
                                                polls))
            p99 = percentile_ms(seen.answer_latencies, 0.99)
            lines.append(f"  - {'polled' if poll_s else 'alone'}: {seen.rate:,.0f} "
                         f"answers/s served, p99 {p99:.1f} ms")
            print(lines[-1], file=sys.stderr, flush=True)  # progress; the summary goes to stdout
            return p99

        comparison = interleaved(
            f"Open loop at {POLLED_RATE:.0f} answers/s offered, {kind}, "
            f"{args.preload * 9:,} answers stored, a dashboard polling every "
            f"{args.poll_s:.0f} s vs none", "p99 ms",
            ("polled", lambda: run(args.poll_s)), ("alone", lambda: run(None)),
            pairs=args.pairs, higher_is_better=False)
    return [comparison.report(POLLED_TOLERANCE),
            f"- one poll (all {len(DASHBOARD_PATHS)} panels): median "
            f"{percentile_ms(polls, 0.5):.0f} ms, max {percentile_ms(polls, 1.0):.0f} ms "
            f"over {len(polls)} polls", "- runs in order:", *lines]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mode", choices=["saturated", "open", "dashboard", "both", "all"],
                        default="all", help="both: saturated and open; all: and dashboard")
    parser.add_argument("--pairs", type=int, default=5)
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
