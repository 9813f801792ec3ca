"""The panel's return in Chromium: a respondent who came with ?pid= gets a prominent button
at the top of the results (and, with COMPLETION_REDIRECT_AUTO_S, is sent back by itself); one
without a panel id sees no completion link or code at all."""

from __future__ import annotations

import pytest
from playwright.sync_api import expect

from tests.backend import test_browser_survey
from tests.backend.helpers import TIER1, answer_all_by_api
from tests.backend.live import LiveServer, server_env

browser = test_browser_survey.browser  # the fixtures these tests share with the survey's
database_url = test_browser_survey.database_url
server = test_browser_survey.server
AUTO_S = 2


def finish(page, base: str, pid: str | None) -> None:
    """Consent on the page (with the panel's ?pid= when given), then every answer through the
    API with the page's cookie."""
    page.goto(base + (f"/?pid={pid}" if pid else "/"))
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Start the survey").click()
    expect(page.locator("#tier1")).to_be_visible()
    api, origin = page.request, {"Origin": base}
    assert api.post(base + "/api/tier1", data=TIER1, headers=origin).ok
    answer_all_by_api(page, base)
    page.goto(base + "/")


@pytest.fixture
def returning_server(settings):
    live = LiveServer({**server_env(settings),
                       "COMPLETION_REDIRECT_AUTO_S": str(AUTO_S)}).start()
    yield live
    live.stop()


def test_a_panel_respondent_gets_the_button_first_and_is_sent_back(browser, returning_server,
                                                                    settings):
    page = browser.new_page(viewport={"width": 390, "height": 844})
    page.route("https://panel.example/**", lambda route: route.fulfill(
        status=200, content_type="text/html", body="<title>panel</title>credited"))
    finish(page, returning_server.url, "PANEL-9")
    button = page.get_by_role("link", name="Return to the panel to get credit")
    expect(button).to_be_visible()
    expect(button).to_have_attribute("href", settings.completion_redirect_url)
    top = page.locator("#redirect").bounding_box()["y"]
    assert top < page.locator("#profile").bounding_box()["y"], "the button comes first"
    assert top < 844, "the button is on the first screen"
    expect(page.locator("#redirect-countdown")).to_contain_text("taken back to the panel")
    page.wait_for_url("https://panel.example/**", timeout=(AUTO_S + 8) * 1000)
    page.close()


def test_without_a_panel_id_there_is_no_completion_link(browser, server):
    page = browser.new_page()
    finish(page, server.url, None)
    expect(page.locator("#done")).to_be_visible()
    expect(page.locator("#results section.result").first).to_be_visible()
    expect(page.locator("#redirect")).to_be_hidden()
    assert page.get_by_role("link", name="Return to the panel to get credit").count() == 0
    assert "panel.example" not in page.content() and "cc=ABC" not in page.content()
    page.close()


def test_with_a_panel_id_and_no_automatic_return_the_page_stays(browser, server, settings):
    page = browser.new_page()
    finish(page, server.url, "PANEL-10")
    expect(page.locator("#redirect-link")).to_have_attribute(
        "href", settings.completion_redirect_url)
    expect(page.locator("#redirect-countdown")).to_be_hidden()
    page.close()
