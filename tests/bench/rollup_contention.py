"""Contention on the running totals: finished surveys per second when every respondent makes
the same choices (so all write the same rows, the worst case), the rows in 16 shards (ours)
against a single copy of each (a hot counter row per option), from concurrent connections to
PostgreSQL, each completion one transaction as the survey commits it. Interleaved pairs.

    .venv/bin/python tests/bench/rollup_contention.py [--threads 12] [--seconds 5] [--pairs 3]
"""

from __future__ import annotations

import argparse
import secrets
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from backend import rollups
from backend.db import make_engine
from backend.migrate import upgrade_to_head
from dilemma_contract.catalog import default_catalog
from tests.backend.conftest import postgres_schema
from tests.bench.interleaved import interleaved

SHARDED = rollups.ROLLUP_SHARDS
FLOOR = 1.0
"""Sharding must not cost throughput, and should gain under contention."""


def same_choices() -> list[rollups.Choice]:
    return [rollups.Choice(s.id, s.options[0].id, s.options[0].outcome)
            for s in default_catalog().values()]


def completions_per_s(url: str, shards: int, threads: int, seconds: float) -> float:
    """Completions/s with ``shards`` copies of each row (patched for this run only)."""
    rollups.ROLLUP_SHARDS = shards
    engine = make_engine(url)
    choices = same_choices()
    profile = {"gender": "female", "driving_licence": True, "would_own": "yes"}
    done = [0] * threads
    deadline = time.perf_counter() + seconds

    def worker(slot: int) -> None:
        with engine.connect() as connection:
            while time.perf_counter() < deadline:
                contribution = rollups.Contribution.of(secrets.token_hex(16), True, profile,
                                                       choices, datetime.now(UTC))
                with connection.begin():
                    rollups.apply(connection, contribution)
                done[slot] += 1

    try:
        workers = [threading.Thread(target=worker, args=(i,)) for i in range(threads)]
        started = time.perf_counter()
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        return sum(done) / (time.perf_counter() - started)
    finally:
        rollups.ROLLUP_SHARDS = SHARDED
        engine.dispose()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=12)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--pairs", type=int, default=3)
    args = parser.parse_args()
    schema = postgres_schema()
    url = next(schema)
    try:
        upgrade_to_head(make_engine(url))
        comparison = interleaved(
            f"Finished surveys/s, all choosing alike, {args.threads} connections, "
            f"{args.seconds:.0f} s each", "completions/s",
            (f"{SHARDED} shards", lambda: completions_per_s(url, SHARDED, args.threads,
                                                            args.seconds)),
            ("1 shard", lambda: completions_per_s(url, 1, args.threads, args.seconds)),
            pairs=args.pairs)
        print(comparison.report(FLOOR))
    finally:
        schema.close()  # drops the schema

if __name__ == "__main__":
    main()
