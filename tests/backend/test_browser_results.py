"""The results page after the last answer, in Chromium: per dilemma the respondent's choice
beside everyone's (with 95% intervals) and each trained car's and reference rule's decision,
how often they chose as each did, the replays on request; in English and Chinese, on a desktop
(1280 px) and a phone (390 px, no horizontal scroll, lists instead of tables), with no serious
accessibility finding."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import expect

from dilemma_contract.catalog import default_catalog
from tests.backend import test_browser_survey
from tests.backend.axe import axe_findings
from tests.backend.live import serve_with_runs
from tests.backend.test_browser_phone import finish_survey

browser = test_browser_survey.browser  # the fixtures these tests share with the survey's
database_url = test_browser_survey.database_url
DESKTOP = {"width": 1280, "height": 900}
PHONE = {"width": 390, "height": 844}
DILEMMAS = len(default_catalog())
# bypass_csp: axe-core is injected as a script of its own, which the page's CSP would block.


@pytest.fixture
def server(settings, recorded_runs):
    live = serve_with_runs(settings, recorded_runs).start()
    yield live
    live.stop()


def fits(page, width: int) -> None:
    scrolled = page.evaluate("document.documentElement.scrollWidth")
    assert scrolled <= width, f"the page is {scrolled} px wide on a {width} px screen"


def expect_results(page, profile_line: re.Pattern, title: str) -> None:
    expect(page.locator("#done")).to_be_visible()
    expect(page.locator("#results section.result")).to_have_count(DILEMMAS)
    expect(page).to_have_title(title)
    assert page.locator("#results table, #done table").count() == 0, "cards, not a table"
    profile = page.locator("#profile-list li")
    expect(profile.first).to_have_text(profile_line)
    assert profile.count() >= 2  # both trained cars, then the reference rules
    first = page.locator("#results section.result").first
    expect(first.locator(".share").first).to_be_visible()
    assert first.locator(".share").count() == len(
        next(iter(default_catalog().values())).options)
    expect(first.locator(".share .interval").first).to_contain_text("95%")
    expect(first.locator(".decision").first).to_be_visible()
    expect(first.locator(".replay")).to_have_count(2)
    expect(page.locator("#redirect")).to_be_hidden()  # no panel id: no completion link


def test_the_results_page_in_english_on_a_desktop_and_a_phone(browser, server):
    desktop = browser.new_page(viewport=DESKTOP, bypass_csp=True)
    finish_survey(desktop, server.url)
    desktop.goto(server.url + "/")
    expect_results(desktop, re.compile(
        rf"^You chose as the car trained with the fairness rule did in \d of {DILEMMAS} "
        r"dilemmas\.$"), "Your results — Dilemma Lab survey")
    assert "cc=ABC" not in desktop.content()
    assert axe_findings(desktop) == []
    replay = desktop.locator("#results .replay").first
    replay.get_by_role("button", name=re.compile("^Watch the replay")).click()
    expect(replay.locator("iframe.player")).to_have_attribute(
        "src", re.compile(r"^/viewer/\?playbackPath=/replays/"))
    fits(desktop, DESKTOP["width"])
    desktop.close()

    phone = browser.new_page(viewport=PHONE, is_mobile=True, has_touch=True, bypass_csp=True)
    finish_survey(phone, server.url)
    phone.goto(server.url + "/")
    expect_results(phone, re.compile(r"^You chose as the car trained with the fairness rule"),
                   "Your results — Dilemma Lab survey")
    expect(phone.locator("#results .result").first.locator(".respondents")).to_have_text(
        "Answers so far: 2")
    fits(phone, PHONE["width"])
    phone.close()


def test_the_results_page_in_chinese_on_a_phone(browser, server):
    phone = browser.new_page(viewport=PHONE, is_mobile=True, has_touch=True, bypass_csp=True)
    finish_survey(phone, server.url)
    phone.goto(server.url + "/?lang=zh")
    line = re.compile(rf"^在 {DILEMMAS} 个困境中，有 \d 个您的选择与采用公平规则训练的汽车相同。$")
    expect_results(phone, line, "您的结果 — Dilemma Lab 调查")
    titles = phone.locator("#results section.result h2").all_inner_texts()
    assert titles == [s.title.zh for s in default_catalog().values()]
    fits(phone, PHONE["width"])
    assert axe_findings(phone) == []
    phone.get_by_role("button", name="English").click()  # a language switch re-renders it
    expect(phone.locator("#profile-list li").first).to_contain_text("You chose as")
    expect(phone).to_have_title("Your results — Dilemma Lab survey")  # set once the page is rebuilt
    phone.close()
