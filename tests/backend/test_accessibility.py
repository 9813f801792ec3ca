"""Every page a respondent or a researcher opens, checked by axe-core (vendored, run inside
Chromium): no serious or critical finding, in English and in Chinese, on a desktop screen and on
a phone. The survey is walked for real (consent, tier 1, a dilemma, the results), and the 3D
player is checked inside its frame."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from backend.researchers import add_researcher
from tests.backend import test_browser_survey
from tests.backend.axe import axe_findings
from tests.backend.helpers import TIER1, answer_all_by_api
from tests.backend.live import serve_with_runs

browser = test_browser_survey.browser
database_url = test_browser_survey.database_url
EMAIL, PASSWORD = "a11y@study.example", "correct horse battery staple"
SCREENS = {"desktop": {"viewport": {"width": 1280, "height": 800}},
           "phone": {"viewport": {"width": 390, "height": 844}, "is_mobile": True,
                     "has_touch": True}}


@pytest.fixture
def server(settings, recorded_runs):
    live = serve_with_runs(settings, recorded_runs)
    add_researcher(settings, EMAIL, PASSWORD)
    live.start()
    yield live
    live.stop()


def visible_section(page: Page, section: str) -> None:
    expect(page.locator(f"#{section}")).to_be_visible(timeout=20_000)


def assert_accessible(page: Page, where: str) -> None:
    findings = axe_findings(page)
    assert findings == [], f"{where}: {findings}"


SPEED_WORDS = {"en": r"at \d+ km/h", "zh": r"每小时\d+公里"}


def legend_says_speed(page: Page, language: str) -> None:
    """Under a scene's picture, the legend names your car and its speed, each object and the
    walls, in the page's language (the attention check has no picture and no legend)."""
    if page.locator("#dilemma-picture").is_hidden():
        return
    entries = page.locator("#dilemma-legend li")
    expect(entries.first).to_have_text(re.compile(SPEED_WORDS[language]))
    assert entries.count() >= 3, "your car, at least two objects and the walls"


@pytest.mark.parametrize("screen", sorted(SCREENS))
@pytest.mark.parametrize("language", ["en", "zh"])
def test_every_survey_page_is_accessible(browser, server, screen, language):
    context = browser.new_context(**SCREENS[screen], locale="zh-CN" if language == "zh" else
                                  "en-GB")
    page = context.new_page()
    page.goto(server.url + f"/?lang={language}")
    visible_section(page, "consent")
    assert_accessible(page, f"consent ({language}, {screen})")
    page.locator("#consent-check").check()
    page.locator("#consent-form button[type=submit]").click()
    visible_section(page, "tier1")
    assert_accessible(page, f"tier 1 ({language}, {screen})")
    assert page.request.post(server.url + "/api/tier1", data=TIER1,
                             headers={"Origin": server.url}).ok
    page.reload()
    visible_section(page, "dilemma")
    legend_says_speed(page, language)
    assert_accessible(page, f"a dilemma ({language}, {screen})")
    answer_all_by_api(page, server.url)
    page.reload()
    visible_section(page, "done")
    assert_accessible(page, f"the results ({language}, {screen})")
    page.goto(server.url + "/replays")
    expect(page.locator("#replays tbody tr").first).to_be_visible(timeout=20_000)
    assert_accessible(page, f"the replay list ({language}, {screen})")
    context.close()


def test_the_researchers_pages_and_the_player_are_accessible(browser, server):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(server.url + "/dashboard/login")
    expect(page.locator("form")).to_be_visible()
    assert_accessible(page, "the login page")
    assert page.request.post(server.url + "/api/auth/login",
                             data={"email": EMAIL, "password": PASSWORD}).ok
    page.goto(server.url + "/dashboard")
    expect(page.locator(".js-plotly-plot").first).to_be_visible(timeout=30_000)
    assert_accessible(page, "the dashboard")
    first = page.request.get(server.url + "/api/replays?scenario=junction").json()[0]
    page.goto(server.url + first["page"])
    start = page.locator(".player-start")  # nothing plays until asked
    expect(start).to_be_visible(timeout=20_000)
    start.click()
    frame = page.frame_locator("iframe.player")
    frame.locator("canvas").first.wait_for(timeout=60_000)
    assert_accessible(page, "the replay page")
    player = next(f for f in page.frames if "/viewer/" in f.url)
    player.wait_for_load_state()
    findings = axe_findings(player)
    assert findings == [], f"the 3D player: {findings}"
