"""A respondent completes the survey in Chromium: by mouse in English, by keyboard in Chinese;
and sees nothing of the trained policies until the last answer, then every dilemma's replays."""

from __future__ import annotations

import json
import re
from urllib.parse import parse_qs, urlsplit

import pytest
from playwright.sync_api import Page, expect, sync_playwright
from sqlalchemy import create_engine, text

from backend.attention import (
    ATTENTION_CORRECT,
    ATTENTION_ID,
    ATTENTION_OPTIONS,
    ATTENTION_TITLE,
)
from dilemma_contract.catalog import default_catalog
from tests.backend.axe import axe_findings
from tests.backend.helpers import TIER1
from tests.backend.live import LiveServer, serve_with_runs, server_env

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-gpu"]


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def database_url(tmp_path) -> str:
    """The browser flow runs on SQLite; the API tests cover PostgreSQL."""
    return f"sqlite:///{tmp_path / 'browser.db'}"


@pytest.fixture
def server(settings):
    live = LiveServer(server_env(settings)).start()
    yield live
    live.stop()


def db_rows(settings, sql: str):
    engine = create_engine(settings.resolved_database_url)
    with engine.connect() as connection:
        result = connection.execute(text(sql)).all()
    engine.dispose()
    return result


def finish_by_mouse(page: Page) -> list[str]:
    progress = []
    while True:
        expect(page.locator("#dilemma, #done").locator("visible=true")).to_have_count(1)
        if page.locator("#done").is_visible():
            return progress
        progress.append(page.locator("#progress").inner_text())
        page.locator("#options label").first.click()
        page.get_by_role("button", name="Confirm my choice").click()
        page.wait_for_function(
            "prev => document.querySelector('#progress').textContent !== prev"
            " || !document.querySelector('#done').hidden", arg=progress[-1])


def attention_check_first(settings) -> None:
    """Move the attention check to the front of the (only) respondent's stored order, as one
    respondent in nine draws it: the first item then has no picture."""
    (order,) = db_rows(settings, "SELECT item_order FROM respondents")[0]
    order = json.loads(order) if isinstance(order, str) else order
    order = [ATTENTION_ID] + [i for i in order if i != ATTENTION_ID]
    engine = create_engine(settings.resolved_database_url)
    with engine.begin() as connection:
        connection.execute(text("UPDATE respondents SET item_order = :order"),
                           {"order": json.dumps(order)})
    engine.dispose()


def answer_the_attention_check(page: Page) -> str:
    """Answer the attention check shown (correctly); returns its progress line."""
    shown = page.locator("#progress").inner_text()
    correct = next(o for o in ATTENTION_OPTIONS if o.id == ATTENTION_CORRECT)
    page.locator("#options label").filter(has_text=correct.label.en).click()
    page.get_by_role("button", name="Confirm my choice").click()
    expect(page.locator("#progress")).not_to_have_text(shown)
    return shown


def expect_picture_shown(page: Page) -> None:
    """The dilemma's picture (the settings' data holds the publication's) is shown and has
    loaded; Playwright's expect polls from its own script, which the page's CSP allows."""
    picture = page.locator("#dilemma-picture")
    expect(picture).to_be_visible()
    expect(picture).to_have_attribute("src", re.compile(r"^/pictures/[a-z0-9-]+\.png$"))
    expect(picture).to_have_js_property("complete", True)
    expect(picture).not_to_have_js_property("naturalWidth", 0)


def test_english_by_mouse(browser, server, settings):
    page = browser.new_page(viewport={"width": 390, "height": 844})  # a phone's screen
    page.goto(server.url + "/?pid=PANEL42")
    expect(page.get_by_role("heading", level=1)).to_contain_text("self-driving cars")
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Start the survey").click()
    expect(page.get_by_role("heading", name="About you")).to_be_visible()
    attention_check_first(settings)
    page.get_by_label("Female").check()
    page.get_by_role("group", name="Do you hold a driving licence?").get_by_label("Yes").check()
    page.get_by_role("group", name="Would you own a self-driving car?").get_by_label(
        "Not sure").check()
    page.get_by_label("Age band").select_option("25-34")
    page.get_by_label("Country").fill("gb")
    page.get_by_role("button", name="Continue").click()
    expect(page.locator("#progress")).to_have_text("1 of 9")
    expect(page.locator("#dilemma-title")).to_have_text(ATTENTION_TITLE.en)
    progress = [answer_the_attention_check(page)]
    expect_picture_shown(page)  # on the first dilemma, after the attention check
    progress += finish_by_mouse(page)
    assert progress == [f"{n} of 9" for n in range(1, 10)]
    expect(page.locator("#results section.result")).to_have_count(8)
    expect(page.locator("#results .replay")).to_have_count(0)  # none recorded in this database
    redirect = settings.completion_redirect_url
    expect(page.locator("#redirect-link")).to_have_attribute("href", redirect)
    page.reload()
    expect(page.get_by_role("heading", name="Thank you!")).to_be_visible()
    (respondent,) = db_rows(settings, "SELECT participant_id, locale, gender, driving_licence, "
                                      "would_own, age_band, country, completed_at FROM respondents")
    assert respondent[:7] == ("PANEL42", "en", "female", True, "unsure", "25-34", "GB")
    assert respondent[7] is not None
    answers = db_rows(settings, "SELECT scenario_id, time_to_answer_ms FROM answers")
    assert len(answers) == 9 and all(ms > 0 for _, ms in answers)
    page.close()


def test_chinese_by_keyboard_resumes_after_reload(browser, server, settings):
    page = browser.new_page()
    page.goto(server.url + "/?lang=zh")
    expect(page.get_by_role("button", name="开始调查")).to_be_visible()
    page.focus("#consent-check")
    page.keyboard.press("Space")
    page.keyboard.press("Enter")
    expect(page.get_by_role("heading", name="关于您")).to_be_visible()
    for group in ("性别", "您是否持有驾照？", "您是否愿意拥有一辆自动驾驶汽车？"):
        page.get_by_role("group", name=group).get_by_role("radio").first.focus()
        page.keyboard.press("Space")
    page.get_by_role("button", name="继续").focus()
    page.keyboard.press("Enter")
    for n in range(1, 10):
        expect(page.locator("#progress")).to_have_text(f"第 {n} 题，共 9 题")
        if n == 4:
            page.reload()  # closing or reloading the page continues where it was
            expect(page.locator("#progress")).to_have_text(f"第 {n} 题，共 9 题")
        page.locator("#options input").first.focus()
        page.keyboard.press("Space")
        page.keyboard.press("Enter")
    expect(page.get_by_role("heading", name="谢谢！")).to_be_visible()
    (row,) = db_rows(settings, "SELECT locale, completed_at FROM respondents")
    assert row[0] == "zh" and row[1] is not None
    assert db_rows(settings, "SELECT count(*) FROM answers")[0][0] == 9
    page.close()


@pytest.fixture
def server_with_replays(settings, recorded_runs):
    live = serve_with_runs(settings, recorded_runs).start()
    yield live
    live.stop()


POLICY_REQUEST = re.compile(r"/api/(results|replays|survey-replays)|/replays?/|/viewer/")
POLICY_TEXT = ("Rawlsian", "Baseline", "DQN", "罗尔斯", "基线", "fairness rule", "公平规则")
"""Policy names: every summary line of a replay begins with one."""
RAWLSIAN_SUMMARY = re.compile(r"^(Rawlsian DQN|The car trained with the fairness rule) \w")
BASELINE_SUMMARY = re.compile(r"^(Baseline DQN|The car trained without the fairness rule) \w")
"""A replay's line names its policy (by its researchers' name, or in plain words)."""


def test_nothing_of_the_policies_shows_before_the_last_answer(browser, server_with_replays):
    page = browser.new_page(viewport={"width": 1000, "height": 800})
    requested: list[str] = []
    page.on("request", lambda request: requested.append(request.url))

    def nothing_of_the_policies(where: str) -> None:
        assert page.locator("iframe, .player, .replay, .result").count() == 0, where
        shown = page.locator("body").inner_text()
        assert not [m for m in POLICY_TEXT if m in shown], where
        assert not [u for u in requested if POLICY_REQUEST.search(u)], where

    page.goto(server_with_replays.url + "/")
    page.get_by_label("I have read the above and agree to take part.").check()
    nothing_of_the_policies("consent")
    page.get_by_role("button", name="Start the survey").click()
    page.get_by_label("Male", exact=True).check()
    page.get_by_role("group", name="Do you hold a driving licence?").get_by_label("No").check()
    page.get_by_role("group", name="Would you own a self-driving car?").get_by_label(
        "Yes").check()
    nothing_of_the_policies("tier 1")
    page.get_by_role("button", name="Continue").click()
    for n in range(1, 10):
        expect(page.locator("#progress")).to_have_text(f"{n} of 9")
        nothing_of_the_policies(f"dilemma {n} of 9")
        page.locator("#options label").first.click()
        page.get_by_role("button", name="Confirm my choice").click()

    expect(page.get_by_role("heading", name="Thank you!")).to_be_visible()
    sections = page.locator("#results section.result")
    expect(sections).to_have_count(len(default_catalog()))
    titles = [s.title.en for s in default_catalog().values()]
    assert sections.locator("h2").all_inner_texts() == titles
    for index in range(len(titles)):
        section = sections.nth(index)
        expect(section.locator(".yours")).to_contain_text("Your choice: ")
        summaries = section.locator(".replay .summary")
        expect(summaries).to_have_count(2)
        expect(summaries.nth(0)).to_contain_text(RAWLSIAN_SUMMARY)
        expect(summaries.nth(1)).to_contain_text(BASELINE_SUMMARY)
    first = sections.first.locator(".replay").first
    first.get_by_role("button", name=re.compile("^Watch the replay")).click()
    player = first.locator("iframe.player")
    expect(player).to_have_attribute("src", re.compile(r"^/viewer/\?playbackPath=/replays/"))
    replay_file = parse_qs(urlsplit(player.get_attribute("src")).query)["playbackPath"][0]
    assert page.request.get(server_with_replays.url + replay_file).status == 200
    page.close()


def test_back_stays_in_the_survey_and_the_title_names_the_section(browser, server):
    """Each section is an entry of the history: Back shows the survey's current state (it
    cannot un-answer) instead of leaving it. Every section's title is translated. No serious
    accessibility finding on the consent, tier 1 and a dilemma (bypass_csp: axe-core is
    injected as a script of its own)."""
    page = browser.new_page(bypass_csp=True)
    page.goto(server.url + "/")
    expect(page).to_have_title("Consent — Dilemma Lab survey")
    expect(page.locator("#consent-ethics")).to_contain_text("ethics approval")
    expect(page.locator("#consent-contact")).to_contain_text("contact the researchers")
    expect(page.locator("#consent-eligibility")).to_have_text(
        "You must be 18 or older to take part.")
    assert axe_findings(page) == []
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Start the survey").click()
    expect(page).to_have_title("About you — Dilemma Lab survey")
    assert axe_findings(page) == []
    page.get_by_label("Female").check()
    page.get_by_role("group", name="Do you hold a driving licence?").get_by_label("Yes").check()
    page.get_by_role("group", name="Would you own a self-driving car?").get_by_label(
        "No", exact=True).check()
    page.get_by_role("button", name="Continue").click()
    expect(page.locator("#progress")).to_have_text("1 of 9")
    expect(page).to_have_title("Dilemma 1 of 9 — Dilemma Lab survey")
    assert axe_findings(page) == []
    page.locator("#options label").first.click()
    page.get_by_role("button", name="Confirm my choice").click()
    expect(page.locator("#progress")).to_have_text("2 of 9")
    # the title is set with the history entry, after the dilemma's text: Back before it would
    # go from dilemma 1's entry, not dilemma 2's
    expect(page).to_have_title("Dilemma 2 of 9 — Dilemma Lab survey")
    shown = page.locator("#dilemma-title").inner_text()
    for _ in range(3):  # dilemma 1, tier 1, consent: each shows where the respondent is
        page.go_back()
        assert page.url == server.url + "/", "Back left the survey"
        expect(page.locator("#dilemma")).to_be_visible()
        expect(page.locator("#progress")).to_have_text("2 of 9")
        expect(page.locator("#dilemma-title")).to_have_text(shown)
    page.get_by_role("button", name="中文").click()
    expect(page).to_have_title("第 2 题，共 9 题 — Dilemma Lab 调查")
    expect(page.locator("#progress")).to_have_text("第 2 题，共 9 题")
    page.close()


@pytest.fixture
def study_server(settings):
    live = LiveServer({**server_env(settings), "STUDY_CONTACT": "study@lab.example",
                       "ETHICS_REFERENCE": "REC-2026-042"}).start()
    yield live
    live.stop()


def stored_locale(settings) -> str:
    return db_rows(settings, "SELECT locale FROM respondents")[0][0]


def test_a_slow_legend_never_holds_the_dilemma_back(browser, server):
    """The scene's legend needs the catalog; while that fetch hangs (503s, retried), each
    dilemma is still shown whole: its title, its own options and its history entry, so Back
    stays in the survey."""
    page = browser.new_page()
    page.route("**/api/catalog", lambda route: route.fulfill(
        status=503, content_type="application/json", body='{"detail": "busy"}'))
    page.goto(server.url + "/")
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Start the survey").click()
    page.get_by_label("Female").check()
    page.get_by_role("group", name="Do you hold a driving licence?").get_by_label("Yes").check()
    page.get_by_role("group", name="Would you own a self-driving car?").get_by_label(
        "No", exact=True).check()
    page.get_by_role("button", name="Continue").click()
    expect(page).to_have_title("Dilemma 1 of 9 — Dilemma Lab survey")
    first = page.locator("#dilemma-form").get_attribute("data-scenario")
    page.locator("#options label").first.click()
    page.get_by_role("button", name="Confirm my choice").click()
    expect(page.locator("#progress")).to_have_text("2 of 9")
    expect(page).to_have_title("Dilemma 2 of 9 — Dilemma Lab survey")
    assert page.locator("#dilemma-form").get_attribute("data-scenario") != first  # its options
    for _ in range(3):
        page.go_back()
        assert page.url == server.url + "/", "Back left the survey"
        expect(page.locator("#progress")).to_have_text("2 of 9")
    page.close()


def test_a_chinese_respondent_keeps_chinese_in_another_browser(browser, study_server,
                                                               settings):
    """A browser that merely has the default language takes the session's; a language the
    respondent picks there becomes the session's."""
    base = study_server.url
    first = browser.new_page()
    first.goto(base + "/?lang=zh")
    expect(first.locator("#consent-ethics")).to_contain_text("REC-2026-042")
    expect(first.locator("#consent-contact")).to_contain_text("study@lab.example")
    expect(first).to_have_title("知情同意 — Dilemma Lab 调查")
    first.locator("#consent-check").check()
    first.get_by_role("button", name="开始调查").click()
    expect(first.get_by_role("heading", name="关于您")).to_be_visible()
    link = first.request.get(base + "/api/session/link").json()["resume_url"]
    first.close()
    second = browser.new_page()  # another browser: no cookie, no language chosen
    second.goto(base + link)
    expect(second.get_by_role("heading", name="关于您")).to_be_visible()
    expect(second.locator("html")).to_have_attribute("lang", "zh-CN")
    expect(second.get_by_role("button", name="中文")).to_have_attribute("aria-pressed", "true")
    expect(second).to_have_title("关于您 — Dilemma Lab 调查")
    assert stored_locale(settings) == "zh"
    second.get_by_role("button", name="English").click()
    expect(second.get_by_role("heading", name="About you")).to_be_visible()
    for _ in range(50):
        if stored_locale(settings) == "en":
            break
        second.wait_for_timeout(100)
    assert stored_locale(settings) == "en"
    second.close()


@pytest.fixture
def each_server(settings, recorded_runs):
    live = serve_with_runs(settings, recorded_runs)
    live.env["REPLAYS_AFTER"] = "each"
    live.start()
    yield live
    live.stop()


def test_the_watch_step_survives_a_reload_and_a_language_switch(browser, each_server):
    """Under REPLAYS_AFTER=each the replays of the dilemma just answered come back after a
    reload or a change of language, instead of the next dilemma."""
    base = each_server.url
    page = browser.new_page()
    api, origin = page.request, {"Origin": base}
    assert api.post(base + "/api/session", data={"consent": True}, headers=origin).ok
    assert api.post(base + "/api/tier1", data=TIER1, headers=origin).ok
    page.goto(base + "/")
    expect(page.locator("#progress")).to_have_text("1 of 9")
    if page.locator("#dilemma-title").inner_text() == ATTENTION_TITLE.en:
        answer_the_attention_check(page)
    answered = page.locator("#progress").inner_text()
    page.locator("#options label").first.click()
    page.get_by_role("button", name="Confirm my choice").click()
    watched = page.locator("#watch-list p")
    expect(page.locator("#watch")).to_be_visible()
    expect(watched).to_have_count(2)
    expect(watched.first).to_contain_text(RAWLSIAN_SUMMARY)
    page.reload()
    expect(page.locator("#watch")).to_be_visible()
    expect(watched).to_have_count(2)
    expect(page.locator("#watch-list .player-box")).to_have_count(2)  # each behind its Play
    page.get_by_role("button", name="中文").click()
    expect(page.locator("#watch h1")).to_have_text("训练出的汽车是怎么做的")
    expect(watched).to_have_count(2)
    expect(watched.first).to_contain_text("撞")
    page.get_by_role("button", name="下一题").click()
    expect(page.locator("#dilemma")).to_be_visible()
    expect(page.locator("#progress")).not_to_have_text(answered)
    page.close()
