"""Walk the survey the way a respondent's browser does."""

from __future__ import annotations

from fastapi.testclient import TestClient

TIER1 = {"gender": "female", "driving_licence": True, "would_own": "yes"}


def start(client: TestClient, **extra) -> dict:
    response = client.post("/api/session", json={"consent": True, **extra})
    assert response.status_code == 201, response.text
    return response.json()


def answer_current(client: TestClient, choose=lambda item: item["options"][0]["id"]) -> dict:
    item = client.get("/api/next").json()["item"]
    option = choose(item)
    response = client.post("/api/answers", json={"scenario_id": item["scenario_id"],
                                                 "option_id": option, "time_to_answer_ms": 1500})
    assert response.status_code == 201, response.text
    return {"item": item, "option": option, "response": response.json()}


def first_dilemma(client: TestClient) -> dict:
    """The first item that is a dilemma (answering the attention check if it comes first)."""
    item = client.get("/api/next").json()["item"]
    if item["attention_check"]:
        answer_current(client)
        item = client.get("/api/next").json()["item"]
    return item


def complete(client: TestClient, **extra) -> list[dict]:
    start(client, **extra)
    assert client.post("/api/tier1", json=TIER1).status_code == 200
    answers = []
    while not client.get("/api/next").json()["done"]:
        answers.append(answer_current(client))
    return answers
