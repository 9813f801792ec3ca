"""A dilemma removed from (or renamed in) the catalog while respondents are in the middle of the
survey: it is skipped, and they can still finish."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

import backend.study_catalog
from backend.app import create_app
from backend.attention import ATTENTION_ID
from backend.models import Respondent
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import TIER1, answer_current, start


def stored_order(app) -> list[str]:
    with app.state.sessions() as session:
        return session.scalar(select(Respondent.item_order))


@pytest.fixture
def retire(settings, monkeypatch):
    """``retire(scenario_id)``: the app restarted with a catalog lacking that dilemma."""
    apps = []

    def restarted(scenario_id: str):
        catalog = {k: v for k, v in default_catalog().items() if k != scenario_id}
        monkeypatch.setattr(backend.study_catalog, "hand_built", lambda: catalog)
        apps.append(create_app(settings))
        return apps[-1]

    yield restarted
    for app in apps:
        app.state.engine.dispose()


def answer_all(client: TestClient) -> int:
    answered = 0
    while not client.get("/api/next").json()["done"]:
        answer_current(client)
        answered += 1
    return answered


@pytest.mark.parametrize("answered_before", [1, "all but the retired one"])
def test_a_retired_dilemma_is_skipped_and_the_survey_finishes(app, client, retire,
                                                              answered_before):
    start(client)
    assert client.post("/api/tier1", json=TIER1).status_code == 200
    order = stored_order(app)
    retired = next(i for i in reversed(order) if i != ATTENTION_ID)
    stop_at = 1 if answered_before == 1 else order.index(retired)
    for _ in range(stop_at):
        answer_current(client)

    restarted = TestClient(retire(retired), cookies=client.cookies)
    session = restarted.get("/api/session")
    assert session.status_code == 200, session.text
    assert session.json()["total"] == len(order) - 1
    answered = answer_all(restarted)
    assert answered == len(order) - 1 - stop_at
    assert restarted.get("/api/session").json()["stage"] == "done"
    results = restarted.get("/api/results")
    assert results.status_code == 200, results.text
    assert retired not in {r["scenario_id"] for r in results.json()["results"]}
    assert stored_order(app) == order, "the stored order is kept as it was drawn"
