"""Concurrent simulated respondents against a running server over loopback, on SQLite and on
PostgreSQL: answers/s, p50/p99 latency of answer submissions, p99 of a new respondent's first
request (consent), and lost/duplicated answers counted in the database afterwards. Every
respondent answers without pause, so the server is always saturated. Bounded in count
(respondents x surveys) and time.

    .venv/bin/python tests/bench/survey_load.py [--respondents 50] [--surveys 4] [--workers 1,4]
        [--loops auto,asyncio]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import resource
import secrets
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import psycopg
from sqlalchemy import create_engine, text

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.backend.live import LiveServer

POSTGRES_DSN = "host=127.0.0.1 port=5432 dbname=test user=postgres"
TIER1 = {"gender": "male", "driving_licence": False, "would_own": "yes"}
TIME_LIMIT_S = 120.0


class Connection:
    """A minimal keep-alive HTTP/1.1 client on asyncio streams: the load generator must cost
    far less CPU than the server it measures (httpx used ~80% of a core at this load)."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None
        self.cookie = ""

    async def request(self, method: str, path: str, body: dict | None = None
                      ) -> tuple[int, dict]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        payload = json.dumps(body).encode() if body is not None else b""
        head = (f"{method} {path} HTTP/1.1\r\nHost: {self.host}\r\n"
                f"Content-Length: {len(payload)}\r\nContent-Type: application/json\r\n")
        if self.cookie:
            head += f"Cookie: {self.cookie}\r\n"
        self.writer.write(head.encode() + b"\r\n" + payload)
        status_line = await self.reader.readline()
        status = int(status_line.split()[1])
        length = 0
        while (line := await self.reader.readline()) not in (b"\r\n", b""):
            name, _, value = line.decode().partition(":")
            name = name.lower()
            if name == "content-length":
                length = int(value)
            elif name == "set-cookie" and value.strip().startswith("dl_respondent="):
                self.cookie = value.strip().split(";")[0]
        data = await self.reader.readexactly(length) if length else b""
        return status, json.loads(data) if data else {}

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


@dataclass
class Observed:
    answer_latencies: list[float] = field(default_factory=list)
    start_latencies: list[float] = field(default_factory=list)
    acked: list[tuple] = field(default_factory=list)


async def respondent(host: str, port: int, surveys: int, seen: Observed, deadline: float
                     ) -> None:
    for _ in range(surveys):
        if time.perf_counter() > deadline:
            return
        client = Connection(host, port)
        try:
            started = time.perf_counter()
            await client.request("POST", "/api/session", {"consent": True})
            seen.start_latencies.append(time.perf_counter() - started)
            rid = client.cookie.split("=", 1)[1].split(".")[0]
            await client.request("POST", "/api/tier1", TIER1)
            _, data = await client.request("GET", "/api/next")
            while not data["done"]:
                item = data["item"]
                body = {"scenario_id": item["scenario_id"],
                        "option_id": item["options"][0]["id"], "time_to_answer_ms": 1000}
                started = time.perf_counter()
                status, reply = await client.request("POST", "/api/answers", body)
                seen.answer_latencies.append(time.perf_counter() - started)
                if status in (200, 201):
                    seen.acked.append((rid, item["scenario_id"]))
                    data = reply["next"]
                else:
                    _, data = await client.request("GET", "/api/next")
        finally:
            client.close()


async def drive(port: int, respondents: int, surveys: int) -> tuple[Observed, float]:
    seen = Observed()
    started = time.perf_counter()
    deadline = started + TIME_LIMIT_S
    await asyncio.gather(*(respondent("127.0.0.1", port, surveys, seen, deadline)
                           for _ in range(respondents)))
    return seen, time.perf_counter() - started


def percentile(values: list[float], fraction: float) -> float:
    """In milliseconds; the nearest-rank method."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(len(ordered) * fraction) - 1)] * 1000


def measure(name: str, url: str, data_dir: Path, args, workers: int, loop: str) -> float:
    """Prints one configuration's figures; returns its answers/s."""
    env = {"ENVIRONMENT": "test", "SECRET_KEY": secrets.token_hex(16), "DATA_DIR": str(data_dir),
           "DATABASE_URL": url, "SESSION_STARTS_PER_MINUTE": "1000000",  # one loopback address
           "EVENT_LOOP": loop}
    server = LiveServer(env, workers=workers).start()
    cpu_before = resource.getrusage(resource.RUSAGE_SELF)
    try:
        seen, elapsed = asyncio.run(drive(server.port, args.respondents, args.surveys))
    finally:
        server.stop()
    cpu_after = resource.getrusage(resource.RUSAGE_SELF)
    client_cpu = (cpu_after.ru_utime - cpu_before.ru_utime + cpu_after.ru_stime
                  - cpu_before.ru_stime)
    engine = create_engine(url)
    with engine.connect() as connection:
        stored = connection.execute(text("SELECT respondent_id, scenario_id FROM answers")).all()
    engine.dispose()
    stored_set = {tuple(r) for r in stored}
    lost = len(set(seen.acked) - stored_set)
    duplicated = len(stored) - len(stored_set)
    rate = len(seen.acked) / elapsed
    print(f"{name:10s} {args.respondents} respondents x {args.surveys} surveys, {workers} "
          f"worker(s), loop {loop}: {rate:6.1f} answers/s, answer p50 "
          f"{percentile(seen.answer_latencies, 0.5):5.1f} ms, p99 "
          f"{percentile(seen.answer_latencies, 0.99):5.1f} ms; first request p99 "
          f"{percentile(seen.start_latencies, 0.99):5.1f} ms; acknowledged {len(seen.acked)}, "
          f"stored {len(stored)}, lost {lost}, duplicated {duplicated}; the load generator "
          f"used {client_cpu / elapsed:.0%} of a core", flush=True)
    return rate


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--respondents", type=int, default=50)
    parser.add_argument("--surveys", type=int, default=4)
    parser.add_argument("--workers", default="2",
                        help="comma-separated worker counts to measure, e.g. 1,4")
    parser.add_argument("--loops", default="auto",
                        help="comma-separated event loops to measure: auto, asyncio, uvloop")
    args = parser.parse_args()
    rates: dict[tuple[str, int, str], float] = {}
    for workers in (int(w) for w in args.workers.split(",")):
        for loop in args.loops.split(","):
            with tempfile.TemporaryDirectory() as tmp:
                data = Path(tmp)
                rates["sqlite", workers, loop] = measure(
                    "sqlite", f"sqlite:///{data / 'load.db'}", data, args, workers, loop)
                schema = "bench_" + secrets.token_hex(4)
                with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
                    conn.execute(f'CREATE SCHEMA "{schema}"')
                try:
                    rates["postgresql", workers, loop] = measure(
                        "postgresql", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
                        f"?options=-csearch_path%3D{schema}", data, args, workers, loop)
                finally:
                    with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
                        conn.execute(f'DROP SCHEMA "{schema}" CASCADE')
    _, *first = next(iter(rates))
    for (database, *config), rate in rates.items():
        if config != first:
            print(f"{database}: {config[0]} worker(s), loop {config[1]} against {first[0]}, "
                  f"loop {first[1]}: {rate / rates[database, *first]:.2f}x the answers/s")

if __name__ == "__main__":
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    main()
