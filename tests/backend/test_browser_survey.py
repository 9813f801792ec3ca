"""A respondent completes the survey in Chromium: by mouse in English, by keyboard in Chinese."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect, sync_playwright
from sqlalchemy import create_engine, text

from tests.backend.live import LiveServer, server_env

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


def test_english_by_mouse(browser, server, settings):
    page = browser.new_page(viewport={"width": 390, "height": 844})  # a phone's screen
    page.goto(server.url + "/?pid=PANEL42")
    expect(page.get_by_role("heading", level=1)).to_contain_text("self-driving cars")
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Start the survey").click()
    expect(page.get_by_role("heading", name="About you")).to_be_visible()
    page.get_by_label("Female").check()
    page.get_by_role("group", name="Do you hold a driving licence?").get_by_label("Yes").check()
    page.get_by_role("group", name="Would you own a self-driving car?").get_by_label(
        "Not sure").check()
    page.get_by_label("Age band").select_option("25-34")
    page.get_by_label("Country").fill("gb")
    page.get_by_role("button", name="Continue").click()
    expect(page.locator("#progress")).to_have_text("1 of 9")
    picture = page.locator("#dilemma-picture")
    if picture.is_visible():
        page.wait_for_function("document.querySelector('#dilemma-picture').naturalWidth > 0")
    progress = finish_by_mouse(page)
    assert progress == [f"{n} of 9" for n in range(1, 10)]
    expect(page.locator("#results tbody tr")).to_have_count(8)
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
