"""Answers that arrive together are stored together (backend.answer_batches): one statement
and one commit for many respondents, each answer stored once and in its turn, exactly what each
would get alone, and one bad answer does not cost the others theirs."""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import Iterator

import httpx
import psycopg
import pytest
from sqlalchemy import text

from backend import rollups
from backend.async_statements import libpq_url
from backend.attention import ATTENTION_CORRECT, ATTENTION_ID
from backend.study_catalog import study
from tests.backend.conftest import postgres_schema
from tests.backend.helpers import TIER1

RESPONDENTS = 24


@pytest.fixture
def database_url() -> Iterator[str]:
    """PostgreSQL only: batches are its awaited statements' (SQLite answers one at a time)."""
    yield from postgres_schema()


class Respondent:
    """One browser: its own cookie, on the app in this process."""

    def __init__(self, transport: httpx.ASGITransport) -> None:
        self.http = httpx.AsyncClient(transport=transport, base_url="http://testserver")
        self.next: dict | None = None

    async def start(self) -> None:
        assert (await self.http.post("/api/session", json={"consent": True})).status_code == 201
        reply = await self.http.post("/api/tier1", json=TIER1)
        assert reply.status_code == 200, reply.text
        self.next = reply.json()["next"]

    def current(self) -> dict:
        item = self.next["item"]
        return {"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
                "time_to_answer_ms": 900}

    async def answer(self, body: dict | None = None) -> httpx.Response:
        reply = await self.http.post("/api/answers", json=body or self.current())
        if reply.status_code == 201:
            self.next = reply.json()["next"]
        return reply


def surveyed(app, respondents: int, scenario):
    """``respondents`` started (consent and tier 1), then ``scenario(them)``, on one event
    loop; their clients and the app's connections closed after."""
    async def run():
        transport = httpx.ASGITransport(app=app, raise_app_exceptions=False)
        people = [Respondent(transport) for _ in range(respondents)]
        try:
            for person in people:
                await person.start()
            return await scenario(people)
        finally:
            for person in people:
                await person.http.aclose()
            await app.state.answer_statements.close()

    return asyncio.run(run())


def stored_answers(app) -> list[tuple]:
    with app.state.engine.connect() as connection:
        return connection.execute(text(
            "SELECT respondent_id, scenario_id, position, created_at FROM answers")).all()


def test_answers_sent_at_once_share_statements_each_stored_once_in_turn(app):
    async def walk(people):
        rounds = 0
        while not all(p.next["done"] for p in people):
            replies = await asyncio.gather(*(p.answer() for p in people if not p.next["done"]))
            assert all(r.status_code == 201 for r in replies), [r.text for r in replies]
            rounds += 1
        return rounds

    rounds = surveyed(app, RESPONDENTS, walk)
    stored = stored_answers(app)
    assert len(stored) == RESPONDENTS * rounds
    assert len({(rid, sid) for rid, sid, _, _ in stored}) == len(stored), "each once"
    with app.state.engine.connect() as connection:
        orders = dict(connection.execute(text("SELECT id, item_order FROM respondents")).all())
        assert connection.scalar(text(
            "SELECT count(*) FROM respondents WHERE completed_at IS NOT NULL")) == RESPONDENTS
        assert rollups.stored_totals(connection) == rollups.recount(connection, ATTENTION_ID)[0]
        passed = dict(connection.execute(text(
            "SELECT id, attention_passed FROM respondents")).all())
        checks = dict(connection.execute(text(
            "SELECT respondent_id, option_id FROM answers WHERE scenario_id = :a"),
            {"a": ATTENTION_ID}).all())
    assert passed == {rid: option == ATTENTION_CORRECT for rid, option in checks.items()}, \
        "the attention check's result set with its answer"
    for rid, sid, position, _ in stored:
        assert orders[rid][position] == sid, "stored in its turn"
    commits = Counter((position, at) for _, _, position, at in stored
                      if position < rounds - 1)  # the last answers complete alone
    answers = sum(commits.values())
    assert len(commits) <= answers / 2, (
        f"{answers} answers sent {RESPONDENTS} at a time took {len(commits)} statements")


def test_an_answer_sent_twice_at_once_is_stored_once_and_the_second_told(app):
    async def twice(people):
        twin = people[0]
        body = twin.current()
        replies = await asyncio.gather(twin.answer(body), twin.answer(body),
                                       *(p.answer() for p in people[2:]))
        return replies

    replies = surveyed(app, 6, twice)
    assert sorted(r.status_code for r in replies[:2]) == [200, 201]
    first, second = sorted(replies[:2], key=lambda r: r.status_code, reverse=True)
    assert second.json() == {**first.json(), "duplicate": True}
    assert all(r.status_code == 201 for r in replies[2:])
    stored = stored_answers(app)
    assert len(stored) == 5 and len({rid for rid, *_ in stored}) == 5


def test_an_answer_out_of_turn_in_a_batch_gets_the_same_refusal_as_alone(app, settings):
    items = study(settings).items

    async def hasty(people):
        current = people[0].next["item"]["scenario_id"]
        later = next(i for i in items.values() if i.id != current and not i.attention_check)
        body = {"scenario_id": later.id, "option_id": later.options[0].id,
                "time_to_answer_ms": 900}
        together = await asyncio.gather(people[0].answer(body),
                                        *(p.answer() for p in people[1:]))
        return together, await people[0].answer(body), later.id

    together, alone, later = surveyed(app, 6, hasty)
    assert together[0].status_code == alone.status_code == 409
    assert together[0].json() == alone.json()
    assert f"{later!r} is not the current dilemma" in alone.json()["detail"]
    assert all(r.status_code == 201 for r in together[1:])
    assert len(stored_answers(app)) == 5


def test_a_failing_answer_costs_only_its_own_the_others_of_its_batch_are_stored(
        app, settings, caplog):
    refused = "refused by the test"
    with psycopg.connect(libpq_url(settings.resolved_database_url), autocommit=True) as conn:
        conn.execute("CREATE FUNCTION refuse_one() RETURNS trigger LANGUAGE plpgsql AS $$ "
                     "BEGIN IF NEW.time_to_answer_ms = 4321 THEN "
                     f"RAISE EXCEPTION '{refused}'; END IF; RETURN NEW; END $$")
        conn.execute("CREATE TRIGGER refuse_one BEFORE INSERT ON answers "
                     "FOR EACH ROW EXECUTE FUNCTION refuse_one()")

    async def one_bad(people):
        for person in people:  # past a first attention check: all their next are dilemmas
            while person.next["item"]["attention_check"]:
                assert (await person.answer()).status_code == 201
        bad = {**people[0].current(), "time_to_answer_ms": 4321}
        before = len(stored_answers(app))
        return before, await asyncio.gather(people[0].answer(bad),
                                            *(p.answer() for p in people[1:]))

    before, replies = surveyed(app, 8, one_bad)
    assert replies[0].status_code == 500
    assert all(r.status_code == 201 for r in replies[1:]), [r.text for r in replies[1:]]
    assert len(stored_answers(app)) == before + 7, "the seven others, stored"
    failed = [r for r in caplog.records if "failed; each is sent alone" in r.getMessage()]
    assert failed and failed[0].args[0] > 1, "it was batched with others"
