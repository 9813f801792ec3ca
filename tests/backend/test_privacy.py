"""What the consent page says is stored is what is stored: panel ids (kept or not, as the study
chooses), the keyed address hash of the session-start limit, and repeated panel ids flagged on
the dashboard."""

from __future__ import annotations

import csv
import io
import json

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.api.pages import FRONTEND_DIR
from backend.app import create_app
from backend.models import Respondent
from backend.researchers import add_researcher
from dilemma_contract.strings import I18N_DIR
from tests.backend.helpers import complete, start

EMAIL, PASSWORD = "privacy@study.example", "privacy-password-1"


def consent_strings(lang: str) -> dict[str, str]:
    strings = json.loads((I18N_DIR / f"{lang}.json").read_text(encoding="utf-8"))
    return {k: v for k, v in strings.items() if k.startswith("consent.")}


def stored_panel_ids(app) -> list[str | None]:
    with app.state.sessions() as session:
        return list(session.scalars(select(Respondent.participant_id).order_by(
            Respondent.created_at)))


def test_the_consent_says_what_is_stored_and_for_how_long_in_every_language():
    en, zh = consent_strings("en"), consent_strings("zh")
    assert set(en) == set(zh)
    text = " ".join(en.values())
    assert "only by a random number" not in text
    assert "panel" in en["consent.collected.body"]
    assert "hash of your network address" in en["consent.anonymous.body"]
    assert "ten minutes" in en["consent.anonymous.body"]
    assert "until you delete them" in en["consent.kept.body"]
    assert "平台" in zh["consent.collected.body"] and "十分钟" in zh["consent.anonymous.body"]
    page = (FRONTEND_DIR / "index.html").read_text(encoding="utf-8")
    shown = {key for key in en if f'data-i18n="{key}"' in page}
    assert shown == set(en), "every consent string is on the page, and only those"


@pytest.mark.parametrize("pid", ["ann.lee@panel.example", "wave.2.cohort-7", "名字 42",
                                 "x" * 64])
def test_an_odd_panel_id_does_not_block_the_start_and_is_stored(app, client, pid):
    start(client, participant_id=pid)
    assert stored_panel_ids(app) == [pid]


@pytest.mark.parametrize("pid", ["a\nb", "tab\there", "nul\x00", "", "x" * 65, "=1+1",
                                 "@SUM(A1)"])
def test_a_panel_id_with_control_characters_or_a_formula_is_refused(client, pid):
    response = client.post("/api/session", json={"consent": True, "participant_id": pid})
    assert response.status_code == 422 and "participant_id" in response.json()["detail"]


def test_a_study_may_choose_not_to_keep_panel_ids(settings):
    app = create_app(settings.model_copy(update={"keep_panel_ids": False}))
    try:
        start(TestClient(app), participant_id="PROLIFIC-123")
        assert stored_panel_ids(app) == [None]
    finally:
        app.state.engine.dispose()


def test_the_activity_report_counts_panel_ids_used_more_than_once(app, settings):
    for pid in ("p-1", "p-1", "p-2", "p-3", "p-3", "p-3", None):
        start(TestClient(app), **({"participant_id": pid} if pid else {}))
    add_researcher(settings, EMAIL, PASSWORD)
    researcher = TestClient(app)
    assert researcher.post("/api/auth/login",
                           json={"email": EMAIL, "password": PASSWORD}).status_code == 200
    assert researcher.get("/api/agreement/activity").json()["repeated_panel_ids"] == 2
    assert "repeated_panel_ids" in (FRONTEND_DIR / "dashboard.js").read_text()


def test_a_panel_id_a_spreadsheet_would_run_is_exported_as_text(app, settings):
    complete(TestClient(app), participant_id="-2+3*cmd")
    complete(TestClient(app), participant_id="plain-7")
    add_researcher(settings, EMAIL, PASSWORD)
    researcher = TestClient(app)
    assert researcher.post("/api/auth/login",
                           json={"email": EMAIL, "password": PASSWORD}).status_code == 200
    rows = list(csv.DictReader(io.StringIO(researcher.get("/api/agreement/export.csv").text)))
    assert {r["participant_id"] for r in rows} == {"'-2+3*cmd", "plain-7"}
