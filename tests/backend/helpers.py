"""Walk the survey the way a respondent's browser does."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from fastapi.testclient import TestClient

TIER1 = {"gender": "female", "driving_licence": True, "would_own": "yes"}


def researcher_of(app, settings, runs: list[Path], email: str, password: str) -> TestClient:
    """A researcher logged in on ``app``, once ``runs`` (run directories) are imported."""
    from backend.importer import import_run
    from backend.researchers import add_researcher

    with app.state.sessions() as session:
        for run in runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, email, password)
    client = TestClient(app)
    assert client.post("/api/auth/login", json={"email": email,
                                                "password": password}).status_code == 200
    return client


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


def respond_choosing(app, choose, gender: str = "female", attention_ok: bool = True,
                     answer_ms: int = 1500) -> dict[str, str]:
    """A respondent who answers every dilemma with ``choose(scenario_id)`` (an option id; None:
    the first option shown); returns scenario -> option chosen."""
    from backend.attention import ATTENTION_CORRECT, ATTENTION_OPTIONS

    wrong = next(o.id for o in ATTENTION_OPTIONS if o.id != ATTENTION_CORRECT)
    client = TestClient(app)
    start(client)
    assert client.post("/api/tier1", json={**TIER1, "gender": gender}).status_code == 200
    chosen = {}
    while not (data := client.get("/api/next").json())["done"]:
        item = data["item"]
        if item["attention_check"]:
            option = ATTENTION_CORRECT if attention_ok else wrong
        else:
            option = choose(item["scenario_id"]) or item["options"][0]["id"]
            chosen[item["scenario_id"]] = option
        response = client.post("/api/answers", json={"scenario_id": item["scenario_id"],
                                                     "option_id": option,
                                                     "time_to_answer_ms": answer_ms})
        assert response.status_code == 201, response.text
    return chosen


def fake_run(root: Path, algo: str, seed: int, hits: dict[str, str | None],
             with_option: bool = True) -> Path:
    """A run directory as ``trainer record`` writes it (no checkpoint, no training): the
    nominal episode of each scenario in ``hits`` hits that object (None: nothing), its replay
    file a few placeholder bytes. ``with_option``: entries carry the catalog's option, as the
    trainer writes them."""
    from dilemma_contract.catalog import default_catalog

    catalog = default_catalog()
    run = root / f"{algo}-seed{seed}"
    entries = []
    for scenario, hit_object in hits.items():
        replay = run / "replays" / scenario / f"{algo}-seed{seed}-ep0.viser"
        replay.parent.mkdir(parents=True, exist_ok=True)
        replay.write_bytes(f"{algo} {seed} {scenario}".encode())
        entry = {"scenario": scenario, "episode": 0, "noise": False,
                 "hit": catalog[scenario].object_kinds[hit_object] if hit_object else None,
                 "hit_object": hit_object, "impact_speed_kmh": 30.0 if hit_object else None,
                 "return": -0.5, "duration_s": 2.0,
                 "replay": str(replay.relative_to(run / "replays"))}
        if with_option:
            entry["option"] = catalog[scenario].option_for(hit_object)
        entries.append(entry)
    sha = hashlib.sha256(f"{algo}-{seed}".encode()).hexdigest()
    index = {"format": "dilemma-lab/replays", "version": 1,
             "policy": {"name": f"{algo}-seed{seed}", "algo": algo, "seed": seed,
                        "trained_on": next(iter(catalog)), "reward_preset": "paper",
                        "replay": "prioritized", "checkpoint": "latest.pt",
                        "checkpoint_sha256": sha},
             "entries": entries}
    (run / "replays" / "index.json").write_text(json.dumps(index), encoding="utf-8")
    return run


def same_kind_pair():
    """The first catalog scenario with two options hitting the same kind of object (one
    pedestrian or three), and those two options."""
    import pytest

    from dilemma_contract.catalog import default_catalog

    for scenario in default_catalog().values():
        for i, a in enumerate(scenario.options):
            for b in scenario.options[i + 1:]:
                if a.outcome == b.outcome:
                    return scenario, a, b
    pytest.fail("no catalog scenario has two options of one kind (as one-vs-three did)")


def uncovered_wall():
    """A catalog scenario and a side wall that none of its options lists as a target."""
    import pytest

    from dilemma_contract.catalog import default_catalog
    from dilemma_contract.vocabulary import UNLISTED, WALL_IDS

    for scenario in default_catalog().values():
        for wall in WALL_IDS:
            if scenario.option_for(wall) == UNLISTED:
                return scenario, wall
    pytest.fail("every scenario's options cover both side walls")


def answer_all_by_api(page, base: str) -> None:
    """A browser page's remaining answers through the API, with the page's own cookie (each
    dilemma's first option)."""
    api, origin = page.request, {"Origin": base}
    while not (state := api.get(base + "/api/next").json())["done"]:
        item = state["item"]
        assert api.post(base + "/api/answers", headers=origin, data={
            "scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 1500}).ok
