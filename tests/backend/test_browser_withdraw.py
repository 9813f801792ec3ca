"""Withdrawing in Chromium: the page says the answers are gone and shows nothing of them."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.backend import test_browser_survey
from tests.backend.test_browser_phone import finish_survey

browser = test_browser_survey.browser  # the fixtures these tests share with the survey's
database_url = test_browser_survey.database_url
server = test_browser_survey.server


def test_withdrawing_says_what_happened_and_clears_the_page(browser, server, settings):
    page = browser.new_page()
    finish_survey(page, server.url)
    page.goto(server.url + "/")
    expect(page.locator("#done")).to_be_visible()
    expect(page.locator("#results")).not_to_be_empty()
    page.once("dialog", lambda dialog: dialog.accept())
    page.locator("#withdraw-button").click()
    expect(page.locator("#withdrawn")).to_be_visible()
    expect(page.locator("#withdrawn h1")).to_have_text("Your answers are withdrawn")
    expect(page.locator("#done")).to_be_hidden()
    assert page.locator("#results > *").count() == 0
    assert "saved" not in page.locator("main").inner_text()
    rows = test_browser_survey.db_rows(settings, "SELECT count(*) FROM answers")
    assert rows[0][0] == 0
