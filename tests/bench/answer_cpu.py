"""CPU per request, in one process: the survey's requests against the bare insert's, on the
same PostgreSQL, with no network, server or load generator in between.

The saturated bench (survey_load.py) says how many answers/s the service serves; this one says
where a request's CPU goes, which is what bounds that figure on a 2-core machine (the server's
Python dominates: the database's share per answer is a third of it). Both apps are driven as
raw ASGI calls, alternately, ``--rounds`` times; each round runs ``--respondents`` full surveys
(consent, tier 1, every answer) and as many bare inserts as the survey stored answers.
``--profile FILE`` writes a cProfile of the survey's requests (``python -m pstats FILE``).

    .venv/bin/python tests/bench/answer_cpu.py [--rounds 5] [--respondents 200]
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import json
import os
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Awaitable, Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from backend.app import create_app
from backend.cookies import RESPONDENT_COOKIE
from backend.settings import Settings
from tests.backend.conftest import postgres_schema

TIER1 = {"gender": "male", "driving_licence": False, "would_own": "yes"}
Asgi = Callable[[dict, Callable, Callable], Awaitable[None]]


class Client:
    """One browser's requests as raw ASGI calls; keeps its cookie; charges each request's CPU
    time to its kind (``timings``: kind -> seconds of process time)."""

    def __init__(self, app: Asgi, timings: dict[str, list[float]]) -> None:
        self.app = app
        self.cookie = ""
        self.timings = timings

    async def request(self, kind: str, method: str, path: str, body: dict | None = None
                      ) -> tuple[int, dict]:
        payload = json.dumps(body).encode() if body is not None else b""
        headers = [(b"host", b"bench"), (b"content-type", b"application/json"),
                   (b"content-length", str(len(payload)).encode())]
        if self.cookie:
            headers.append((b"cookie", self.cookie.encode()))
        scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1",
                 "method": method, "scheme": "http", "path": path, "raw_path": path.encode(),
                 "query_string": b"", "root_path": "", "headers": headers,
                 "client": ("10.0.0.1", 1234), "server": ("bench", 80)}
        sent = False
        reply: dict = {"status": 0, "body": b""}

        async def receive() -> dict:
            nonlocal sent
            if sent:
                await asyncio.sleep(3600)
            sent = True
            return {"type": "http.request", "body": payload, "more_body": False}

        async def send(message: dict) -> None:
            if message["type"] == "http.response.start":
                reply["status"] = message["status"]
                for name, value in message.get("headers", []):
                    if name == b"set-cookie" and value.startswith(RESPONDENT_COOKIE.encode()):
                        self.cookie = value.decode().split(";", 1)[0]
            elif message["type"] == "http.response.body":
                reply["body"] += message.get("body", b"")

        started = time.process_time()
        await self.app(scope, receive, send)
        self.timings[kind].append(time.process_time() - started)
        return reply["status"], json.loads(reply["body"] or b"null")


async def one_survey(app: Asgi, timings: dict[str, list[float]]) -> int:
    """Consent, tier 1 and every answer (the first option each time); answers stored."""
    client = Client(app, timings)
    await client.request("session", "POST", "/api/session", {"consent": True})
    _, reply = await client.request("tier1", "POST", "/api/tier1", TIER1)
    data, stored = reply["next"], 0
    while not data["done"]:
        item = data["item"]
        kind = "answer (attention check)" if item["attention_check"] else "answer"
        if data["position"] == data["total"]:
            kind = "answer (the last)"
        status, reply = await client.request(kind, "POST", "/api/answers", {
            "scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 1000})
        assert status == 201, (status, reply)
        stored += 1
        data = reply["next"]
    return stored


async def bare_inserts(app: Asgi, count: int, timings: dict[str, list[float]]) -> None:
    client = Client(app, timings)
    for n in range(count):
        status, _ = await client.request("bare insert", "POST", "/bare/answers", {
            "respondent_id": f"r{n}", "scenario_id": "junction", "option_id": "straight",
            "time_to_answer_ms": 1000})
        assert status == 201


async def lifespan(app: Asgi, stack: list) -> None:
    """Run the app's startup (and keep its shutdown for later) as a server would."""
    queue: asyncio.Queue = asyncio.Queue()
    started = asyncio.Event()

    async def receive() -> dict:
        return await queue.get()

    async def send(message: dict) -> None:
        if message["type"] == "lifespan.startup.complete":
            started.set()

    task = asyncio.ensure_future(app({"type": "lifespan", "asgi": {"version": "3.0"}},
                                     receive, send))
    await queue.put({"type": "lifespan.startup"})
    await started.wait()
    stack.append((task, queue))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--respondents", type=int, default=200)
    parser.add_argument("--profile", type=Path, help="write a cProfile of the survey's requests")
    args = parser.parse_args()
    asyncio.run(run(args))


async def run(args: argparse.Namespace) -> None:
    schema = postgres_schema()
    url = next(schema)
    try:
        os.environ["DATABASE_URL"] = url
        from tests.bench.bare_insert import app as bare_app
        with tempfile.TemporaryDirectory() as data:
            survey_app = create_app(Settings(
                environment="test", database_url=url, data_dir=Path(data),
                secret_key="bench-" + "k" * 40, session_starts_per_minute=10**9))
            stack: list = []
            await lifespan(survey_app, stack)
            await lifespan(bare_app, stack)
            await measure(survey_app, bare_app, args)
            for task, queue in stack:
                await queue.put({"type": "lifespan.shutdown"})
                await task
    finally:
        next(schema, None)


async def measure(survey_app: Asgi, bare_app: Asgi, args: argparse.Namespace) -> None:
    by_kind: dict[str, list[float]] = defaultdict(list)
    profile = cProfile.Profile() if args.profile else None
    await one_survey(survey_app, defaultdict(list))  # warm-up: caches, prepared statements
    await bare_inserts(bare_app, 20, defaultdict(list))

    rounds = []
    for _ in range(args.rounds):
        survey_t: dict[str, list[float]] = defaultdict(list)
        if profile:
            profile.enable()
        stored = 0
        for _ in range(args.respondents):
            stored += await one_survey(survey_app, survey_t)
        if profile:
            profile.disable()
        bare_t: dict[str, list[float]] = defaultdict(list)
        await bare_inserts(bare_app, stored, bare_t)
        for kind, values in survey_t.items():
            by_kind[kind].extend(values)
        by_kind["bare insert"].extend(bare_t["bare insert"])
        survey_per_answer = sum(map(sum, survey_t.values())) / stored
        bare_per_answer = sum(bare_t["bare insert"]) / stored
        rounds.append((survey_per_answer, bare_per_answer))
    report(by_kind, rounds)
    if profile:
        profile.dump_stats(args.profile)
        print(f"profile: {args.profile}")


def report(by_kind: dict[str, list[float]], rounds: list[tuple[float, float]]) -> None:
    print("### CPU per request, in process (median µs, n)")
    for kind, values in sorted(by_kind.items()):
        print(f"- {kind}: {statistics.median(values) * 1e6:,.0f} µs (n={len(values)})")
    print("### CPU per stored answer, every survey request counted, vs a bare insert")
    for survey_s, bare_s in rounds:
        print(f"- survey {survey_s * 1e6:,.0f} µs, bare {bare_s * 1e6:,.0f} µs: "
              f"ratio bare/survey {bare_s / survey_s:.2f}")
    ratios = [bare / survey for survey, bare in rounds]
    print(f"- median ratio (answers/s the CPU allows, survey / bare): "
          f"**{statistics.median(ratios):.2f}x** (min {min(ratios):.2f}, max {max(ratios):.2f})")


if __name__ == "__main__":
    main()
