"""The dashboard and the results page at Moral-Machine scale: 10,000,000 answers (1,111,112
respondents x 9) bulk-loaded into PostgreSQL with COPY, the running totals recounted from them
(``backend rollups --rebuild``'s code), then every dashboard endpoint and a respondent's results
page timed through the real app (median of ``--repeats``), beside the scan the totals replace;
with the study's policies imported (tests/bench/study_policies.py), as the dashboard compares
every respondent with each.

    .venv/bin/python tests/bench/dashboard_speed.py [--respondents 1111112] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import secrets
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import psycopg
from sqlalchemy import Engine

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from fastapi.testclient import TestClient
from tqdm import tqdm

from backend import rollups
from backend.app import create_app
from backend.attention import ATTENTION_CORRECT, ATTENTION_ID
from backend.researchers import add_researcher
from backend.settings import Settings
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import complete
from tests.bench.study_policies import import_study_policies

DSN = "host=127.0.0.1 port=5432 dbname=test user=postgres"
FLOOR_S = 1.0
"""#15: /api/agreement and the results page under 1 s at 10,000,000 answers."""
FLOORED = ("/api/agreement", "/api/results")
CHUNK = 20_000
NOW = datetime(2026, 12, 12, 10, tzinfo=UTC)
GENDERS = ("female", "male", "other", "prefer-not-to-say")
COUNTRIES = ("DE", "CN", "US", "FR", "IN", "BR", "JP", "GB")


def recount_totals(engine: Engine) -> int:
    """The running totals recounted from the answers ``seed`` loaded (``backend rollups
    --rebuild``'s code): the dashboard reads them, not the answers. Their rows."""
    with engine.begin() as connection:
        return rollups.rebuild(connection, ATTENTION_ID)


def seed(schema: str, respondents: int) -> None:
    """Respondents and their answers in COPY's text format, streamed in chunks (ten million
    lines never sit in memory at once); each finished survey carries its answer pattern. Then
    vacuumed and analysed, as autovacuum leaves a study's tables."""
    rng = random.Random(0)
    catalog = default_catalog()
    items = [*catalog, ATTENTION_ID]
    now = "2026-12-12 10:00:00+00"
    with psycopg.connect(DSN, autocommit=True) as conn:
        conn.execute(f"SET search_path TO {schema}")
        with conn.cursor().copy(
                "COPY respondents (id, created_at, consent_at, locale, participant_id, gender, "
                "driving_licence, would_own, age_band, country, tier1_at, item_order, "
                "option_orders, attention_passed, completed_at, answer_pattern) FROM STDIN"
        ) as people, conn.cursor() as _:
            answers: list[str] = []
            for r in tqdm(range(respondents), desc="respondents", unit=" resp", mininterval=2):
                rid = secrets.token_hex(16) if r % 1000 == 0 else f"{rng.getrandbits(128):032x}"
                order = items[:]
                rng.shuffle(order)
                chosen = {}
                for position, sid in enumerate(order):
                    if sid == ATTENTION_ID:
                        option, outcome = ATTENTION_CORRECT, "none"
                    else:
                        pick = rng.choice(catalog[sid].options)
                        option, outcome = pick.id, pick.outcome
                        chosen[sid] = rollups.Choice(sid, option, outcome)
                    answers.append(f"{rid}\t{sid}\t{option}\t{outcome}\t{position}\t"
                                   f"{rng.randint(800, 20000)}\t{now}\n")
                pattern = rollups.Contribution.of(rid, True, {}, chosen.values(),
                                                  NOW).pattern
                country = rng.choice(COUNTRIES) if rng.random() < 0.6 else "\\N"
                people.write(f"{rid}\t{now}\t{now}\ten\t\\N\t{rng.choice(GENDERS)}\t"
                             f"{rng.random() < 0.5}\t{rng.choice(['yes', 'no', 'unsure'])}\t"
                             f"\\N\t{country}\t{now}\t{json.dumps(order)}\t{{}}\t"
                             f"{rng.random() < 0.95}\t{now}\t{pattern}\n")
        with conn.cursor().copy(
                "COPY answers (respondent_id, scenario_id, option_id, outcome, position, "
                "time_to_answer_ms, created_at) FROM STDIN") as copy:
            for start in tqdm(range(0, len(answers), CHUNK * 9), desc="answers COPY",
                              unit=" chunk", mininterval=2):
                copy.write("".join(answers[start:start + CHUNK * 9]))
        # the steady state a study reaches, not a bulk load's aftermath: autovacuum would
        # otherwise start on the fresh rows while the bench measures
        conn.execute("VACUUM (ANALYZE) respondents")
        conn.execute("VACUUM (ANALYZE) answers")


def timed(client: TestClient, path: str, repeats: int) -> list[float]:
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        response = client.get(path)
        samples.append(time.perf_counter() - started)
        assert response.status_code == 200, response.text[:300]
    return samples


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--respondents", type=int, default=1_111_112)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    schema = "dash_" + secrets.token_hex(4)
    with psycopg.connect(DSN, autocommit=True) as conn:
        conn.execute(f'CREATE SCHEMA "{schema}"')
    try:
        with tempfile.TemporaryDirectory() as tmp:
            settings = Settings(environment="test", secret_key=secrets.token_hex(16),
                                data_dir=Path(tmp), database_url="postgresql+psycopg://postgres"
                                f"@127.0.0.1:5432/test?options=-csearch_path%3D{schema}")
            policies = import_study_policies(settings)
            app = create_app(settings)
            started = time.perf_counter()
            seed(schema, args.respondents)
            loaded = time.perf_counter() - started
            started = time.perf_counter()
            rows = recount_totals(app.state.engine)
            rebuilt = time.perf_counter() - started
            answers = args.respondents * 9
            print(f"# Dashboard at {answers:,} answers\n\nLoaded {args.respondents:,} "
                  f"respondents x 9 answers with COPY in {loaded:.0f} s; the running totals "
                  f"recounted from them in {rebuilt:.0f} s ({rows:,} rows); {policies} "
                  f"policies compared (the publication's and two trained runs). Median of "
                  f"{args.repeats} calls each (min-max), through the app.\n")
            add_researcher(settings, "bench@study.example", "bench-password-123")
            respondent = TestClient(app)
            complete(respondent)
            client = TestClient(app)
            client.post("/api/auth/login", json={"email": "bench@study.example",
                                                 "password": "bench-password-123"})
            client.get("/api/agreement")  # warm caches (reference policies, plans)
            print("| endpoint | median ms | min-max ms | floor |\n|---|---|---|---|")
            paths = [("/api/agreement", client), ("/api/results", respondent),
                     ("/api/agreement/groups", client), ("/api/agreement/activity", client),
                     ("/api/agreement/training", client), ("/dashboard", client),
                     ("/api/agreement?min_answer_ms=1000", client)]
            for path, caller in paths:
                samples = timed(caller, path, args.repeats)
                median = statistics.median(samples)
                floor = (f"< {FLOOR_S:.0f} s: {'met' if median < FLOOR_S else 'NOT met'}"
                         if path in FLOORED else ("the scan (a time threshold)"
                                                  if "min_answer_ms" in path else ""))
                print(f"| `{path}` | {median * 1000:,.0f} | {min(samples) * 1000:,.0f}-"
                      f"{max(samples) * 1000:,.0f} | {floor} |", flush=True)
            app.state.engine.dispose()
    finally:
        with psycopg.connect(DSN, autocommit=True) as conn:
            conn.execute(f'DROP SCHEMA "{schema}" CASCADE')


if __name__ == "__main__":
    main()
