"""The study's exports as a methods section cites them: the bundle's answers.csv keeps what its
exclusions keep (export.csv keeps every answer), the orders and the language each respondent
saw are exported as stored, and the codebook documents every file and every column."""

from __future__ import annotations

import csv
import io
import json
import re
import zipfile

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select, update

from backend.attention import ATTENTION_CORRECT, ATTENTION_ID
from backend.exports import DECISION_PREFIX, LIST_SEPARATOR
from backend.importer import import_run
from backend.models import Answer, Respondent
from backend.researchers import add_researcher
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import TIER1, answer_current, start
from tests.backend.test_dashboard import EMAIL, PASSWORD, researcher, respond

DILEMMAS = len(default_catalog())
ITEMS = DILEMMAS + 1  # and the attention check


@pytest.fixture
def study(app, settings, recorded_runs):
    """Three passing respondents (one answering in 200 ms), one failing the attention check and
    one who stopped after two answers (``-1+2`` as panel id); returns who is who."""
    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, EMAIL, PASSWORD)
    respond(app, "vehicle")
    respond(app, "pedestrian", gender="male")
    respond(app, "barrier", answer_ms=200)
    respond(app, "vehicle", attention_ok=False)
    quitter = TestClient(app)
    start(quitter, participant_id="-1+2")
    assert quitter.post("/api/tier1", json=TIER1).status_code == 200
    for _ in range(2):  # failing the attention check should it come first
        answer_current(quitter, lambda item: next(
            o["id"] for o in item["options"] if o["id"] != ATTENTION_CORRECT))
    with app.state.sessions() as session:
        respondents = session.scalars(select(Respondent)).all()
        finished = [r for r in respondents if r.completed_at is not None]
        return {"passed": {r.id for r in finished if r.attention_passed},
                "failed": {r.id for r in finished if not r.attention_passed},
                "incomplete": {r.id for r in respondents if r.completed_at is None},
                "fast": {a.respondent_id for a in session.scalars(
                    select(Answer).where(Answer.time_to_answer_ms < 1000))}}


def csv_of(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def bundle_of(client: TestClient, **params) -> zipfile.ZipFile:
    response = client.get("/api/agreement/bundle.zip", params=params)
    assert response.status_code == 200
    return zipfile.ZipFile(io.BytesIO(response.content))


def read_csv(bundle: zipfile.ZipFile, name: str) -> list[dict[str, str]]:
    return csv_of(bundle.read(name).decode("utf-8"))


def test_the_bundle_keeps_what_its_exclusions_keep(study, app):
    client = researcher(app)
    everything = csv_of(client.get("/api/agreement/export.csv").text)
    assert len(everything) == 4 * ITEMS + 2  # export.csv: every stored answer, unfiltered
    assert {r["respondent"] for r in everything} == study["passed"] | study["failed"] | study[
        "incomplete"]

    bundle = bundle_of(client)  # the defaults: finished surveys, attention passed
    answers = read_csv(bundle, "answers.csv")
    assert {r["respondent"] for r in answers} == study["passed"]
    assert len(answers) == 3 * ITEMS
    assert answers == [r for r in everything if r["respondent"] in study["passed"]]
    respondents = read_csv(bundle, "respondents.csv")
    assert {r["respondent"] for r in respondents} == study["passed"]
    assert all(r["answers"] == str(ITEMS) for r in respondents)
    manifest = json.loads(bundle.read("manifest.json"))
    assert manifest["exclusions"] == {"require_complete": True, "require_attention": True,
                                      "min_answer_ms": 0}
    assert manifest["respondents"] == {"stored": 5, "kept": 3, "dropped": 2, "dropped_because":
                                       {"incomplete": 1, "attention": 2}}
    assert manifest["answers"] == {"stored": 4 * ITEMS + 2, "kept": 3 * ITEMS,
                                   "dropped": ITEMS + 2,
                                   "dropped_because": {"respondent_excluded": ITEMS + 2,
                                                       "too_fast": 0}}
    assert manifest["dilemma_answers"] == 3 * DILEMMAS
    tables = json.loads(bundle.read("agreement.json"))
    assert tables["agreement"]["respondents"] == 3  # the same respondents as answers.csv
    assert tables["agreement"]["exclusions"] == manifest["exclusions"]

    lenient = bundle_of(client, require_attention=False, require_complete=False,
                        min_answer_ms=1000)
    answers = read_csv(lenient, "answers.csv")
    assert {r["respondent"] for r in answers} == (study["passed"] | study["failed"]
                                                  | study["incomplete"]) - study["fast"]
    assert all(int(r["time_to_answer_ms"]) >= 1000 for r in answers)
    assert {r["respondent"] for r in read_csv(lenient, "respondents.csv")} == {
        r["respondent"] for r in everything}  # a respondent stays, their fast answers go
    manifest = json.loads(lenient.read("manifest.json"))
    assert manifest["respondents"]["dropped"] == 0
    assert manifest["answers"]["dropped_because"] == {"respondent_excluded": 0,
                                                      "too_fast": ITEMS}
    codebook = lenient.read("codebook.md").decode()
    assert "answers faster than 1000 ms are dropped" in codebook
    assert f"{len(answers)} kept of {4 * ITEMS + 2} stored" in codebook


def test_shown_orders_and_language_are_exported_as_stored(study, app):
    client = researcher(app)
    with app.state.sessions() as session:
        respondents = {r.id: r for r in session.scalars(select(Respondent))}
        one, *_ = sorted(study["passed"])
        session.execute(update(Answer).where(Answer.respondent_id == one).values(locale="zh"))
        session.execute(update(Answer).where(Answer.respondent_id != one).values(locale=None))
        session.commit()
    rows = csv_of(client.get("/api/agreement/export.csv").text)
    for row in rows:
        respondent = respondents[row["respondent"]]
        shown = respondent.option_orders[row["scenario_id"]]
        assert row["options_shown"] == LIST_SEPARATOR.join(shown)
        assert row["option_position"] == str(shown.index(row["option_id"]))
        assert row["position"] == str(respondent.item_order.index(row["scenario_id"]))
        assert row["answered_locale"] == ("zh" if row["respondent"] == one else "")
        assert row["locale"] == respondent.locale == "en"
    assert {r["scenario_id"] for r in rows} == set(default_catalog()) | {ATTENTION_ID}
    orders = {r["respondent"]: r["item_order"]
              for r in read_csv(bundle_of(client, require_complete=False,
                                          require_attention=False), "respondents.csv")}
    assert orders == {k: LIST_SEPARATOR.join(r.item_order) for k, r in respondents.items()}
    # the order really varies between respondents, so order effects can be studied
    assert len({r["options_shown"] for r in rows if r["scenario_id"] == "junction"}) > 1 or \
        len(set(orders.values())) > 1


def test_panel_ids_stay_text_in_every_csv(study, app):
    client = researcher(app)
    quitter = next(iter(study["incomplete"]))
    rows = [r for r in csv_of(client.get("/api/agreement/export.csv").text)
            if r["respondent"] == quitter]
    assert rows and {r["participant_id"] for r in rows} == {"'-1+2"}
    respondents = read_csv(bundle_of(client, require_complete=False, require_attention=False),
                           "respondents.csv")
    assert [r["participant_id"] for r in respondents if r["respondent"] == quitter] == ["'-1+2"]


def documented(codebook: str, section: str) -> set[str]:
    """The names in the first column of a section's tables: `| `name` | ...`."""
    body = codebook.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"^\| `([^`]+)` \|", body, flags=re.MULTILINE))


def test_the_codebook_documents_every_file_and_column(study, app):
    bundle = bundle_of(researcher(app))
    codebook = bundle.read("codebook.md").decode()
    files = set(bundle.namelist())
    assert {"answers.csv", "respondents.csv", "catalog.json", "policies.json",
            "agreement.json", "manifest.json", "codebook.md"} <= files
    for name in files:
        assert f"## {name}\n" in codebook, name
    assert set(json.loads(bundle.read("manifest.json"))["files"]) == files
    for name in ("answers.csv", "respondents.csv"):
        header = next(csv.reader(io.StringIO(bundle.read(name).decode())))
        columns = documented(codebook, name)
        for column in header:
            key = f"{DECISION_PREFIX}<policy>" if column.startswith(DECISION_PREFIX) else column
            assert key in columns, f"{name}: {column} is not in the codebook"
    for name, top in (("policies.json", "PolicyEntry"), ("agreement.json", "AgreementTables"),
                      ("manifest.json", "BundleManifest"), ("catalog.json", "Scenario")):
        assert f"#### `{top}`" in codebook.split(f"## {name}\n", 1)[1].split("\n## ", 1)[0]
    tables = json.loads(bundle.read("agreement.json"))
    fields = documented(codebook, "agreement.json")
    assert set(tables) <= fields and set(tables["agreement"]) <= fields
    assert "require_attention" in fields and "min_answer_ms" in fields
    this_bundle = codebook.split("## This bundle\n", 1)[1].split("\n## ", 1)[0]
    assert "did not pass the attention check" in this_bundle
    assert "3 kept of 5 stored" in this_bundle
    assert "export.csv" in this_bundle  # says the plain export is unfiltered
