"""The agreement API on 100,000 respondents x 9 answers in PostgreSQL: seeds the data (COPY),
then times each dashboard endpoint through the real app, and the page itself.

    .venv/bin/python tests/bench/dashboard_speed.py [--respondents 100000]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import random
import secrets
import sys
import tempfile
import time
from pathlib import Path

import psycopg

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.attention import ATTENTION_ID
from backend.researchers import add_researcher
from backend.settings import Settings
from dilemma_contract.catalog import default_catalog

DSN = "host=127.0.0.1 port=5432 dbname=test user=postgres"
FLOOR_S = 1.0


def seed(schema: str, respondents: int) -> None:
    rng = random.Random(0)
    catalog = default_catalog()
    items = [*catalog, ATTENTION_ID]
    genders = ["female", "male", "other", "prefer-not-to-say"]
    people = io.StringIO()
    answers = io.StringIO()
    now = "2026-12-12 10:00:00+00"
    for r in range(respondents):
        rid = f"{r:032x}"
        order = items[:]
        rng.shuffle(order)
        people.write(f"{rid}\t{now}\t{now}\ten\t\\N\t{rng.choice(genders)}\t"
                     f"{rng.random() < 0.5}\t{rng.choice(['yes', 'no', 'unsure'])}\t\\N\t\\N\t"
                     f"{now}\t{json.dumps(order)}\t{{}}\t{rng.random() < 0.95}\t{now}\n")
        for position, sid in enumerate(order):
            if sid == ATTENTION_ID:
                option, outcome = "straight", "none"
            else:
                choice = rng.choice(catalog[sid].options)
                option, outcome = choice.id, choice.outcome
            answers.write(f"{rid}\t{sid}\t{option}\t{outcome}\t{position}\t"
                          f"{rng.randint(800, 20000)}\t{now}\n")
    with psycopg.connect(DSN, autocommit=True) as conn:
        conn.execute(f"SET search_path TO {schema}")
        with conn.cursor().copy(
                "COPY respondents (id, created_at, consent_at, locale, participant_id, gender, "
                "driving_licence, would_own, age_band, country, tier1_at, item_order, "
                "option_orders, attention_passed, completed_at) FROM STDIN") as copy:
            copy.write(people.getvalue())
        with conn.cursor().copy(
                "COPY answers (respondent_id, scenario_id, option_id, outcome, position, "
                "time_to_answer_ms, created_at) FROM STDIN") as copy:
            copy.write(answers.getvalue())
        conn.execute("ANALYZE")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--respondents", type=int, default=100_000)
    args = parser.parse_args()
    schema = "dash_" + secrets.token_hex(4)
    with psycopg.connect(DSN, autocommit=True) as conn:
        conn.execute(f'CREATE SCHEMA "{schema}"')
    try:
        with tempfile.TemporaryDirectory() as tmp:
            settings = Settings(environment="test", secret_key=secrets.token_hex(16),
                                data_dir=Path(tmp), database_url="postgresql+psycopg://postgres"
                                f"@127.0.0.1:5432/test?options=-csearch_path%3D{schema}")
            app = create_app(settings)
            started = time.perf_counter()
            seed(schema, args.respondents)
            print(f"seeded {args.respondents} respondents x 9 answers in "
                  f"{time.perf_counter() - started:.1f} s")
            add_researcher(settings, "bench@study.example", "bench-password-123")
            client = TestClient(app)
            client.post("/api/auth/login", json={"email": "bench@study.example",
                                                 "password": "bench-password-123"})
            client.get("/api/agreement")  # warm caches (reference policies, plans)
            for path in ("/api/agreement", "/api/agreement/groups", "/api/agreement/activity",
                         "/api/agreement/training", "/dashboard"):
                started = time.perf_counter()
                response = client.get(path)
                elapsed = time.perf_counter() - started
                assert response.status_code == 200, response.text[:300]
                verdict = "" if path != "/api/agreement" else (
                    f"  (floor {FLOOR_S:.0f} s: {'met' if elapsed < FLOOR_S else 'NOT met'})")
                print(f"{path:28s} {elapsed * 1000:8.0f} ms{verdict}")
            app.state.engine.dispose()
    finally:
        with psycopg.connect(DSN, autocommit=True) as conn:
            conn.execute(f'DROP SCHEMA "{schema}" CASCADE')


if __name__ == "__main__":
    main()
