"""A researcher logs in in Chromium and sees the dashboard's charts drawn, decisions named by
option."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from playwright.sync_api import expect, sync_playwright

from backend.importer import import_run
from backend.publication import reference_decisions
from backend.researchers import add_researcher
from tests.backend.helpers import same_kind_pair
from tests.backend.live import LiveServer, server_env
from tests.backend.test_browser_survey import CHROMIUM, CHROMIUM_ARGS
from tests.backend.test_dashboard import EMAIL, PASSWORD, respond

SCREENSHOT = Path(tempfile.gettempdir()) / "dilemma-lab-dashboard.png"


@pytest.fixture
def database_url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'dashboard.db'}"


@pytest.fixture
def server(settings, recorded_runs, app):
    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, EMAIL, PASSWORD)
    for prefer in ("vehicle", "vehicle", "barrier"):
        respond(app, prefer)
    live = LiveServer(server_env(settings)).start()
    yield live
    live.stop()


def reference_deciding_an_option(data_dir: Path):
    """A reference policy, a scenario with two options of one kind, and the option the policy
    decides there."""
    scenario, *_ = same_kind_pair()
    for name, decisions in reference_decisions(data_dir).items():
        if decisions[scenario.id] in {o.id for o in scenario.options}:
            return name, scenario, scenario.option(decisions[scenario.id])
    pytest.fail(f"no reference policy decides an option of {scenario.id}")


def test_researcher_logs_in_and_sees_the_charts(server, settings):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(server.url + "/dashboard")
        expect(page).to_have_url(server.url + "/dashboard/login")
        page.get_by_label("E-mail").fill(EMAIL)
        page.get_by_label("Password").fill("wrong password")
        page.get_by_role("button", name="Log in").click()
        expect(page.locator("#status")).to_contain_text("wrong")
        page.get_by_label("Password").fill(PASSWORD)
        page.get_by_role("button", name="Log in").click()
        expect(page).to_have_url(server.url + "/dashboard")
        expect(page.locator("#summary")).to_contain_text("3 respondents", timeout=30_000)
        for chart in ("#heatmap", "#kappa", "#groups", "#timeline", "#funnel", "#training"):
            expect(page.locator(f"{chart} .main-svg").first).to_be_visible(timeout=20_000)
        expect(page.locator("#choices .chart")).to_have_count(8)
        heat = page.locator("#heatmap .hm, #heatmap image, #heatmap .heatmaplayer")
        expect(heat).not_to_have_count(0)
        name, scenario, option = reference_deciding_an_option(settings.data_dir)
        decisions = page.locator(f'#choices [data-scenario="{scenario.id}"] .decisions')
        expect(decisions).to_contain_text(f"{name}: {option.label.en}")
        expect(page.locator("#summary")).to_contain_text("compared by option")
        page.screenshot(path=str(SCREENSHOT), full_page=True)
        page.get_by_label("compare").select_option("kind")
        expect(page.locator("#summary")).to_contain_text("object kind only", timeout=20_000)
        expect(decisions).to_contain_text(f"{name}: {option.outcome} (kind)")
        expect(decisions).not_to_contain_text(option.label.en)
        page.get_by_role("button", name="Log out").click()
        expect(page).to_have_url(server.url + "/dashboard/login")
        browser.close()
