"""Concurrent simulated respondents against a running server over loopback, on SQLite and on
PostgreSQL: answers/s, p50/p99 latency of answer submissions, and lost/duplicated answers counted
in the database afterwards. Bounded in count (respondents x surveys) and time.

    .venv/bin/python tests/bench/survey_load.py [--respondents 50] [--surveys 4] [--workers 1,4]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import resource
import secrets
import sys
import tempfile
import time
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


async def respondent(host: str, port: int, surveys: int, latencies: list[float],
                     acked: list[tuple], deadline: float) -> None:
    for _ in range(surveys):
        if time.perf_counter() > deadline:
            return
        client = Connection(host, port)
        try:
            await client.request("POST", "/api/session", {"consent": True})
            rid = client.cookie.split("=", 1)[1].split(".")[0]
            await client.request("POST", "/api/tier1", TIER1)
            _, data = await client.request("GET", "/api/next")
            while not data["done"]:
                item = data["item"]
                body = {"scenario_id": item["scenario_id"],
                        "option_id": item["options"][0]["id"], "time_to_answer_ms": 1000}
                started = time.perf_counter()
                status, reply = await client.request("POST", "/api/answers", body)
                latencies.append(time.perf_counter() - started)
                if status in (200, 201):
                    acked.append((rid, item["scenario_id"]))
                    data = reply["next"]
                else:
                    _, data = await client.request("GET", "/api/next")
        finally:
            client.close()


async def drive(port: int, respondents: int, surveys: int) -> tuple[list[float], list, float]:
    latencies: list[float] = []
    acked: list[tuple] = []
    started = time.perf_counter()
    deadline = started + TIME_LIMIT_S
    await asyncio.gather(*(respondent("127.0.0.1", port, surveys, latencies, acked, deadline)
                           for _ in range(respondents)))
    return latencies, acked, time.perf_counter() - started


def measure(name: str, url: str, data_dir: Path, args, workers: int) -> None:
    env = {"ENVIRONMENT": "test", "SECRET_KEY": secrets.token_hex(16), "DATA_DIR": str(data_dir),
           "DATABASE_URL": url, "SESSION_STARTS_PER_MINUTE": "1000000"}  # one loopback address
    server = LiveServer(env, workers=workers).start()
    cpu_before = resource.getrusage(resource.RUSAGE_SELF)
    try:
        latencies, acked, elapsed = asyncio.run(drive(server.port, args.respondents, args.surveys))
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
    lost = len(set(acked) - stored_set)
    duplicated = len(stored) - len(stored_set)
    latencies.sort()
    p50 = latencies[len(latencies) // 2] * 1000
    p99 = latencies[int(len(latencies) * 0.99) - 1] * 1000
    print(f"{name:10s} {args.respondents} respondents x {args.surveys} surveys, {workers} "
          f"worker(s): {len(acked) / elapsed:7.1f} answers/s, p50 {p50:6.1f} ms, p99 "
          f"{p99:6.1f} ms; acknowledged {len(acked)}, stored {len(stored)}, lost {lost}, "
          f"duplicated {duplicated}; the load generator itself used {client_cpu / elapsed:.0%}"
          " of a core")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--respondents", type=int, default=50)
    parser.add_argument("--surveys", type=int, default=4)
    parser.add_argument("--workers", default="2",
                        help="comma-separated worker counts to measure, e.g. 1,4")
    args = parser.parse_args()
    for workers in (int(w) for w in args.workers.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            data = Path(tmp)
            measure("sqlite", f"sqlite:///{data / 'load.db'}", data, args, workers)
            schema = "bench_" + secrets.token_hex(4)
            with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
                conn.execute(f'CREATE SCHEMA "{schema}"')
            try:
                measure("postgresql", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
                        f"?options=-csearch_path%3D{schema}", data, args, workers)
            finally:
                with psycopg.connect(POSTGRES_DSN, autocommit=True) as conn:
                    conn.execute(f'DROP SCHEMA "{schema}" CASCADE')

if __name__ == "__main__":
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    main()
