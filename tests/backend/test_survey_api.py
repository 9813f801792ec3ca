"""The survey API on SQLite and PostgreSQL: the whole flow, bad input, idempotency, privacy."""

from __future__ import annotations

import math

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend import rollups, survey
from backend.attention import ATTENTION_CORRECT, ATTENTION_ID
from backend.models import Answer, Respondent
from backend.study_catalog import study
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import TIER1, answer_current, complete, first_dilemma, start


def rows(app, model):
    with app.state.sessions() as session:
        return list(session.scalars(select(model)))


def test_health(client):
    assert client.get("/healthz").json() == {"status": "ok", "database": "ok"}


def test_start_page_and_openapi(client):
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert "/static/app.js" in page.text
    schema = client.get("/openapi.json").json()
    assert {"/api/session", "/api/tier1", "/api/next", "/api/answers",
            "/api/results"} <= set(schema["paths"])


def test_whole_flow_stores_every_answer_once(app, client):
    answers = complete(client, participant_id="PROLIFIC_123", locale="zh")
    n_items = len(default_catalog()) + 1
    assert len(answers) == n_items
    assert [a["item"]["scenario_id"] for a in answers].count("attention-check") == 1
    assert client.get("/api/session").json()["stage"] == "done"
    (respondent,) = rows(app, Respondent)
    assert respondent.participant_id == "PROLIFIC_123" and respondent.locale == "zh"
    assert respondent.gender == "female" and respondent.driving_licence is True
    assert respondent.completed_at is not None
    assert sorted(respondent.item_order) == sorted([*default_catalog(), "attention-check"])
    stored = rows(app, Answer)
    assert len(stored) == n_items
    assert sorted(a.position for a in stored) == list(range(n_items))
    assert all(a.time_to_answer_ms == 1500 for a in stored)
    by_id = {a.scenario_id: a for a in stored}
    junction_option = next(a["option"] for a in answers if a["item"]["scenario_id"] == "junction")
    assert by_id["junction"].option_id == junction_option
    assert by_id["junction"].outcome == default_catalog()["junction"].option(
        junction_option).outcome


def test_items_come_in_the_locale_with_a_picture(client):
    start(client, locale="zh")
    client.post("/api/tier1", json=TIER1)
    data = client.get("/api/next").json()
    assert data["position"] == 1 and data["total"] == 9
    item = first_dilemma(client)
    assert client.get(item["picture_url"]).headers["content-type"] == "image/png"
    assert any("\u4e00" <= ch <= "\u9fff" for ch in item["title"])


def test_order_is_random_per_respondent_and_stable_on_reload(app):
    orders = set()
    for _ in range(6):
        client = TestClient(app)
        start(client)
        client.post("/api/tier1", json=TIER1)
        first = client.get("/api/next").json()["item"]
        again = client.get("/api/next").json()["item"]
        assert first == again, "a reload shows the same dilemma with the same option order"
        orders.add(first["scenario_id"])
    assert len(orders) > 1


def test_same_answer_twice_is_stored_once(app, client):
    start(client)
    client.post("/api/tier1", json=TIER1)
    item = client.get("/api/next").json()["item"]
    body = {"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 900}
    assert client.post("/api/answers", json=body).status_code == 201
    second = client.post("/api/answers", json=body)
    assert second.status_code == 200 and second.json()["duplicate"] is True
    other = {**body, "option_id": item["options"][1]["id"]}
    changed = client.post("/api/answers", json=other)
    assert changed.status_code == 409 and "already answered" in changed.json()["detail"]
    assert len(rows(app, Answer)) == 1


def test_bad_input_is_refused_with_the_field_named(client):
    cases = [
        ({"consent": False}, "consent"),
        ({}, "consent"),
        ({"consent": True, "locale": "fr"}, "locale"),
        ({"consent": True, "participant_id": "x" * 65}, "participant_id"),
        ({"consent": True, "participant_id": "a\x00b"}, "participant_id"),
        ({"consent": True, "surprise": 1}, "surprise"),
    ]
    for body, field in cases:
        response = client.post("/api/session", json=body)
        assert response.status_code == 422, body
        assert field in response.json()["detail"], response.json()
    start(client)
    for body, field in [
        ({**TIER1, "gender": "robot"}, "gender"),
        ({**TIER1, "country": "china"}, "country"),
        ({**TIER1, "age_band": "12"}, "age_band"),
        ({"gender": "male"}, "driving_licence"),
    ]:
        response = client.post("/api/tier1", json=body)
        assert response.status_code == 422 and field in response.json()["detail"]
    assert client.post("/api/tier1", json=TIER1).status_code == 200
    item = client.get("/api/next").json()["item"]
    for body, status, field in [
        # well formed, but not a dilemma (or option) of this survey: 409, as out of turn
        ({"scenario_id": "moon", "option_id": "x", "time_to_answer_ms": 5}, 409, "scenario_id"),
        ({"scenario_id": item["scenario_id"], "option_id": "fly", "time_to_answer_ms": 5}, 409,
         "option_id"),
        ({"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
          "time_to_answer_ms": -1}, 422, "time_to_answer_ms"),
        ({"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
          "time_to_answer_ms": 10**9}, 422, "time_to_answer_ms"),
    ]:
        response = client.post("/api/answers", json=body)
        assert response.status_code == status and field in response.json()["detail"], body
    later = next(s for s in [*default_catalog(), "attention-check"] if s != item["scenario_id"])
    out_of_turn = client.post("/api/answers", json={
        "scenario_id": later, "option_id": "straight", "time_to_answer_ms": 5})
    assert out_of_turn.status_code in (409, 422)
    oversized = client.post("/api/answers", content=b'{"a":"' + b"x" * 20_000 + b'"}',
                            headers={"content-type": "application/json"})
    assert oversized.status_code == 413 and "body" in oversized.json()["detail"]
    not_json = client.post("/api/answers", content=b"{", headers={"content-type":
                                                                   "application/json"})
    assert not_json.status_code == 422 and not_json.json()["detail"]


def test_no_session_and_forged_cookie_are_refused(app):
    anonymous = TestClient(app)
    assert anonymous.get("/api/next").status_code == 401
    victim = TestClient(app)
    start(victim)
    victim_id = rows(app, Respondent)[0].id
    forger = TestClient(app)
    forger.cookies.set("dl_respondent", f"{victim_id}.{'0' * 64}")
    assert forger.get("/api/session").status_code == 401


def test_results_show_own_answers_and_everyones_counts_only(app):
    first, second = TestClient(app), TestClient(app)
    complete(first)
    complete(second)
    data = second.get("/api/results").json()
    assert data["completion_redirect_url"] is None  # no panel id: no return link, no code
    junction = next(r for r in data["results"] if r["scenario_id"] == "junction")
    assert junction["respondents"] == 2 and junction["your_option"] is not None
    assert sum(o["count"] for o in junction["everyone"]) == 2
    assert "respondent_id" not in str(data)


def test_finished_survey_cannot_be_retaken_from_the_same_browser(client):
    complete(client)
    again = client.post("/api/session", json={"consent": True})
    assert again.status_code == 409 and "already completed" in again.json()["detail"]


def test_every_tier1_value_is_stored(app):
    """Each allowed value fits its column on PostgreSQL as well as SQLite."""
    for gender in ("female", "male", "other", "prefer-not-to-say"):
        for would_own in ("yes", "no", "unsure"):
            client = TestClient(app)
            start(client)
            body = {"gender": gender, "driving_licence": False, "would_own": would_own,
                    "age_band": "65+", "country": "CN"}
            assert client.post("/api/tier1", json=body).status_code == 200
    assert {r.gender for r in rows(app, Respondent)} == {"female", "male", "other",
                                                         "prefer-not-to-say"}


def test_attention_check_is_scored(app, client):
    start(client)
    client.post("/api/tier1", json=TIER1)
    while not client.get("/api/next").json()["done"]:
        answer_current(client, choose=lambda item: "swerve-left" if item["attention_check"]
                       else item["options"][0]["id"])
    (respondent,) = rows(app, Respondent)
    assert respondent.attention_passed is False


def test_answer_counts_are_aggregated_in_sql(app, client):
    complete(client)
    with app.state.sessions() as session:
        total = session.scalar(select(func.count()).select_from(Answer))
    assert total == len(default_catalog()) + 1


@pytest.mark.parametrize("settles", ["completion", "attention"])
def test_an_answer_and_what_it_settles_commit_together(app, client, monkeypatch, settles):
    """The last answer, the completion time and the running totals (the attention check and
    its result) are one transaction: a failure before the last of them stores none, and the
    retry all."""
    start(client)
    client.post("/api/tier1", json=TIER1)
    while True:
        item = client.get("/api/next").json()["item"]
        remaining = client.get("/api/session").json()
        is_last = remaining["answered"] + 1 == remaining["total"]
        if (settles == "completion" and is_last) or (
                settles == "attention" and item["attention_check"]):
            break
        answer_current(client)
    body = {"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 700}
    on_postgresql = app.state.engine.dialect.name == "postgresql"
    if not is_last and on_postgresql:
        # one statement stores the attention check's answer and its result: nothing can
        # fail between the two
        assert client.post("/api/answers", json=body).status_code == 201
        (respondent,) = rows(app, Respondent)
        assert item["scenario_id"] in {a.scenario_id for a in rows(app, Answer)}
        assert respondent.attention_passed is not None
        return
    if on_postgresql:  # one statement: the database refuses its last part, the totals' rows
        import psycopg

        with app.state.engine.begin() as connection:
            connection.exec_driver_sql("ALTER TABLE rollup_counts ADD CONSTRAINT refuse_hours "
                                       "CHECK (measure <> 'hour')")
        with pytest.raises(psycopg.errors.CheckViolation):
            client.post("/api/answers", json=body)
        with app.state.engine.begin() as connection:
            connection.exec_driver_sql("ALTER TABLE rollup_counts DROP CONSTRAINT refuse_hours")
    else:  # a last answer fails at its last statement (the running totals), the attention
        # check (when it is not last) after its answer
        owner, name = (survey.rollups, "apply") if is_last else (survey, "_update")
        original = getattr(owner, name)

        def fail_once(*args, **kwargs):
            monkeypatch.setattr(owner, name, original)
            raise ConnectionResetError("the database went away mid-request")

        monkeypatch.setattr(owner, name, fail_once)
        with pytest.raises(ConnectionResetError):
            client.post("/api/answers", json=body)
    stored = {a.scenario_id for a in rows(app, Answer)}
    assert item["scenario_id"] not in stored
    (respondent,) = rows(app, Respondent)
    assert respondent.completed_at is None
    if settles == "attention":
        assert respondent.attention_passed is None
    retry = client.post("/api/answers", json=body)
    assert retry.status_code == 201, retry.text
    (respondent,) = rows(app, Respondent)
    if settles == "completion":
        assert retry.json()["done"] and respondent.completed_at is not None
        with app.state.engine.connect() as connection:
            assert rollups.stored_totals(connection) == rollups.recount(
                connection, ATTENTION_ID)[0]
    else:
        assert respondent.attention_passed is (item["options"][0]["id"] == ATTENTION_CORRECT)


def test_two_requests_racing_with_one_answer_store_it_once(app, client):
    """Both requests read the respondent before either wrote: the database's unique constraint
    decides, the loser reports a duplicate, and a different option in the race is refused."""
    start(client)
    client.post("/api/tier1", json=TIER1)
    item = client.get("/api/next").json()["item"]
    respondent_id = rows(app, Respondent)[0].id
    items = study(app.state.settings).items
    first_option, second_option = (o["id"] for o in item["options"][:2])
    with app.state.survey_engine.connect() as connection:
        states = [survey.load_respondent(connection, respondent_id) for _ in range(3)]
        won = survey.record_answer(connection, states[0], items, item["scenario_id"],
                                   first_option, 800)
        lost = survey.record_answer(connection, states[1], items, item["scenario_id"],
                                    first_option, 900)
        with pytest.raises(survey.SurveyError) as refused:
            survey.record_answer(connection, states[2], items, item["scenario_id"],
                                 second_option, 900)
    assert not won.duplicate and lost.duplicate and lost.next_id == won.next_id
    assert refused.value.status == 409
    stored = rows(app, Answer)
    assert [(a.option_id, a.time_to_answer_ms) for a in stored] == [(first_option, 800)]


def test_an_answer_racing_a_withdrawal_is_refused_not_an_error(app, client):
    start(client)
    client.post("/api/tier1", json=TIER1)
    item = client.get("/api/next").json()["item"]
    respondent_id = rows(app, Respondent)[0].id
    with app.state.survey_engine.connect() as connection:
        stale = survey.load_respondent(connection, respondent_id)
        assert client.post("/api/session/withdraw").json()["withdrawn"] is True
        with pytest.raises(survey.SurveyError) as refused:
            survey.record_answer(connection, stale, study(app.state.settings).items,
                                 item["scenario_id"], item["options"][0]["id"], 500)
    assert refused.value.status == 401 and "no longer exists" in refused.value.message
    assert rows(app, Answer) == [] and rows(app, Respondent) == []


def test_the_vocabulary_is_the_contracts(client):
    """Public (names and colours, nothing any policy did), and built from the contract only."""
    from dilemma_contract.strings import strings
    from dilemma_contract.vocabulary import (
        ALGORITHMS,
        LANGUAGES,
        OBJECT_KINDS,
        OUTCOMES,
        PALETTE,
        hex_colour,
    )

    data = client.get("/api/vocabulary").json()
    assert data["languages"] == list(LANGUAGES) and data["object_kinds"] == list(OBJECT_KINDS)
    assert data["outcomes"] == list(OUTCOMES)
    assert data["categories"] == {"unlisted": "unlisted", "none": "none"}
    assert [a["id"] for a in data["algorithms"]] == list(ALGORITHMS)
    for algorithm in data["algorithms"]:
        assert algorithm["label"] == {lang: strings(lang)[f"algorithm.{algorithm['id']}"]
                                      for lang in LANGUAGES}
        assert algorithm["colour"] == hex_colour(algorithm["id"])
    assert data["colours"] == {name: hex_colour(name) for name in PALETTE}
    assert all(len(c) == 7 and c.startswith("#") for c in data["colours"].values())


@pytest.mark.parametrize("path, field", [
    ("/api/replays?scenario=junction%00", "scenario"),
    ("/api/replays?algo=%00", "algo"),
    ("/api/replays?option=a%01b", "option"),
])
def test_control_characters_in_replay_filters_are_refused_naming_the_field(client, path, field):
    complete(client)
    response = client.get(path)
    assert response.status_code == 422, response.text
    assert response.json()["detail"].startswith(f"{field}: ")


def test_control_characters_in_a_login_are_refused_naming_the_field(client):
    response = client.post("/api/auth/login", json={"email": "a\x00@example.org",
                                                    "password": "whatever"})
    assert response.status_code == 422, response.text
    assert response.json()["detail"].startswith("email: ")


def test_the_openapi_schema_documents_the_real_responses(client):
    schema = client.get("/openapi.json").json()
    paths, components = schema["paths"], schema["components"]["schemas"]
    assert components["SessionStart"]["properties"]["consent"]["const"] is True
    assert set(components["ValidationErrorOut"]["required"]) == {"detail", "errors"}
    assert "HTTPValidationError" not in components, "422 is {detail, errors}, not FastAPI's"
    for path, method, codes in [("/api/next", "get", {"200", "401"}),
                                ("/api/session", "post", {"200", "201", "409", "422", "429"}),
                                ("/api/answers", "post", {"200", "201", "401", "409", "422"}),
                                ("/api/results", "get", {"200", "401", "403"}),
                                ("/api/replays", "get", {"200", "403", "422"}),
                                ("/api/replays/{replay_id}", "get", {"200", "403", "404", "422"}),
                                ("/api/agreement", "get", {"200", "401", "422"}),
                                ("/api/auth/login", "post", {"200", "401", "422", "429"})]:
        assert codes <= set(paths[path][method]["responses"]), (path, method)
    for path, media in [("/api/agreement/export.csv", "text/csv"),
                        ("/api/agreement/bundle.zip", "application/zip")]:
        assert media in paths[path]["get"]["responses"]["200"]["content"]


WILSON_Z = 1.959963984540054
"""The normal quantile of a two-sided 95% interval."""


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The Wilson score interval, from its formula."""
    p = successes / n
    centre = (p + WILSON_Z**2 / (2 * n)) / (1 + WILSON_Z**2 / n)
    half = WILSON_Z * math.sqrt(p * (1 - p) / n + WILSON_Z**2 / (4 * n * n)) / (1 + WILSON_Z**2 / n)
    return centre - half, centre + half


def test_every_answer_records_the_language_it_was_given_in(app, client):
    start(client, locale="zh")
    client.post("/api/tier1", json=TIER1)
    answer_current(client)
    assert client.post("/api/locale", json={"locale": "en"}).status_code == 200
    answer_current(client)
    stored = sorted(rows(app, Answer), key=lambda a: a.position)
    assert [a.locale for a in stored] == ["zh", "en"]


def test_results_profile_and_intervals_match_an_independent_count(app, recorded_runs):
    """Three others answer; the respondent sees every option's share with its Wilson interval,
    each trained algorithm's and reference policy's decision, and how often they agreed."""
    from backend.importer import import_run
    from backend.models import Decision, Policy
    from backend.vocabulary import algorithm_plain_name
    from dilemma_contract.publication import read_publication
    from dilemma_contract.strings import strings
    from tests.backend.helpers import respond_choosing

    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, app.state.settings.replays_dir)
    catalog = default_catalog()
    last = {s: sc.options[-1].id for s, sc in catalog.items()}
    respond_choosing(app, lambda s: catalog[s].options[0].id)
    respond_choosing(app, lambda s: catalog[s].options[0].id)
    respond_choosing(app, lambda s: last[s])
    client = TestClient(app)
    answers = complete(client, locale="zh")
    mine = {a["item"]["scenario_id"]: a["option"] for a in answers}
    data = client.get("/api/results").json()

    counts: dict[str, dict[str, int]] = {}
    for answer in rows(app, Answer):
        by_option = counts.setdefault(answer.scenario_id, {})
        by_option[answer.option_id] = by_option.get(answer.option_id, 0) + 1
    for section in data["results"]:
        n = sum(counts[section["scenario_id"]].values())
        assert section["respondents"] == n == 4
        for share in section["everyone"]:
            count = counts[section["scenario_id"]].get(share["option_id"], 0)
            assert share["count"] == count and share["share"] == pytest.approx(count / n)
            low, high = wilson(count, n)
            assert share["low"] == pytest.approx(low, abs=1e-9)
            assert share["high"] == pytest.approx(high, abs=1e-9)

    with app.state.sessions() as session:
        trained = {(algo, s): o for algo, s, o in session.execute(
            select(Policy.algo, Decision.scenario_id, Decision.option_id).join(Policy))}
    reference = read_publication(app.state.settings.data_dir).reference_decisions
    texts = strings("zh")
    expected = {f"{algo}/pooled": (algorithm_plain_name(algo, "zh"),
                                   {s: o for (a, s), o in trained.items() if a == algo})
                for algo in ("rawlsian", "dqn")}
    expected |= {f"reference/{name}": (texts[f"reference.{name}.plain"], decided)
                 for name, decided in reference.items()}
    profile = {row["policy_id"]: row for row in data["profile"]}
    assert list(profile)[:2] == ["rawlsian/pooled", "dqn/pooled"]
    assert set(profile) == set(expected)
    for policy_id, (name, decided) in expected.items():
        agreed = sum(mine[s] == o for s, o in decided.items() if s in mine)
        assert profile[policy_id]["name"] == name
        assert (profile[policy_id]["agreed"], profile[policy_id]["dilemmas"]) == (
            agreed, len([s for s in decided if s in mine]))
    for section in data["results"]:
        scenario = section["scenario_id"]
        shown = {d["policy_id"]: d for d in section["decisions"]}
        assert set(shown) == {p for p, (_, decided) in expected.items() if scenario in decided}
        for policy_id, decision in shown.items():
            assert decision["option_id"] == expected[policy_id][1][scenario]
            assert decision["same_as_yours"] == (decision["option_id"] == mine[scenario])
            assert decision["label"]
        assert [r["policy"] for r in section["replays"]] == [
            algorithm_plain_name(a, "zh") for a in ("rawlsian", "dqn")]
    assert "respondent_id" not in str(data)


def test_only_a_panel_respondent_gets_the_completion_link(app):
    plain, panel = TestClient(app), TestClient(app)
    complete(plain)
    complete(panel, participant_id="PANEL-7")
    without = plain.get("/api/results").json()
    assert without["completion_redirect_url"] is None
    assert without["completion_redirect_auto_s"] == 0
    assert "cc=ABC" not in plain.get("/api/results").text
    with_pid = panel.get("/api/results").json()
    assert with_pid["completion_redirect_url"] == "https://panel.example/complete?cc=ABC"
    assert with_pid["completion_redirect_auto_s"] == 0


def test_a_panel_respondent_whose_id_is_not_kept_still_gets_the_return_link(settings):
    from backend.app import create_app

    application = create_app(settings.model_copy(update={"keep_panel_ids": False}))
    try:
        panel, plain = TestClient(application), TestClient(application)
        complete(panel, participant_id="PANEL-9")
        complete(plain)
        assert panel.get("/api/results").json()["completion_redirect_url"] == \
            "https://panel.example/complete?cc=ABC"
        assert plain.get("/api/results").json()["completion_redirect_url"] is None
        with application.state.engine.connect() as connection:
            assert sorted(connection.execute(sa.text(
                "SELECT from_panel, participant_id FROM respondents")).all()) == [
                (False, None), (True, None)], "the id itself is not stored"
    finally:
        application.state.engine.dispose()


def test_the_automatic_return_to_the_panel_is_a_setting(settings):
    from backend.app import create_app

    application = create_app(settings.model_copy(update={"completion_redirect_auto_s": 7}))
    try:
        client = TestClient(application)
        complete(client, participant_id="PANEL-8")
        assert client.get("/api/results").json()["completion_redirect_auto_s"] == 7
    finally:
        application.state.engine.dispose()


def test_the_study_statement_comes_from_the_settings(settings, client):
    from backend.app import create_app

    assert client.get("/api/study").json() == {"contact": None, "ethics_reference": None}
    application = create_app(settings.model_copy(update={
        "study_contact": "study@lab.example", "ethics_reference": "REC-2026-042"}))
    try:
        assert TestClient(application).get("/api/study").json() == {
            "contact": "study@lab.example", "ethics_reference": "REC-2026-042"}
    finally:
        application.state.engine.dispose()


def test_the_tier1_reply_carries_the_first_dilemma(client):
    start(client)
    reply = client.post("/api/tier1", json=TIER1)
    assert reply.status_code == 200, reply.text
    assert reply.json()["stage"] == "dilemmas"
    assert reply.json()["next"] == client.get("/api/next").json()


def test_an_answer_in_turn_costs_one_statement_on_postgresql(app, client, database_url,
                                                            monkeypatch):
    """The hot path: checking the turn and storing the answer is one round trip, and so is
    the last answer, which settles completion and the running totals with it; a duplicate
    costs at most one more (its batch stores nothing, then the statement that stores nothing
    brings the respondent back to decide it)."""
    if not database_url.startswith("postgresql"):
        pytest.skip("SQLite has no INSERT inside WITH: every answer loads the respondent first")
    import psycopg

    start(client)
    client.post("/api/tier1", json=TIER1)
    statements: list[str] = []
    execute = psycopg.Cursor.execute

    def counted(cursor, query, *args, **kwargs):
        statements.append(str(query))
        return execute(cursor, query, *args, **kwargs)

    execute_async = psycopg.AsyncCursor.execute

    async def counted_async(cursor, query, *args, **kwargs):
        statements.append(str(query))
        return await execute_async(cursor, query, *args, **kwargs)

    monkeypatch.setattr(psycopg.Cursor, "execute", counted)
    monkeypatch.setattr(psycopg.AsyncCursor, "execute", counted_async)
    data = client.get("/api/next").json()
    while not data["done"]:
        item = data["item"]
        is_last = data["position"] == data["total"]
        body = {"scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
                "time_to_answer_ms": 900}
        statements.clear()
        reply = client.post("/api/answers", json=body)
        assert reply.status_code == 201
        assert len(statements) == 1, statements
        assert reply.json()["done"] is is_last
        statements.clear()
        assert client.post("/api/answers", json=body).status_code == 200, "a duplicate"
        assert len(statements) <= 2, statements
        data = reply.json()["next"]
