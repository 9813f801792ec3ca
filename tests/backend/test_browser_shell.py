"""What every page shares, in Chromium: the header the shell renders (brand, language buttons,
links), api.js (errors carry the server's detail, retries on 503 and network errors, a login
redirect where the page asks for one, polling that pauses in a hidden tab) and the vocabulary
from /api/vocabulary (or, where the server lacks it, the page's fallback)."""

from __future__ import annotations

import json
import time

from playwright.sync_api import Page, expect

from dilemma_contract.catalog import default_catalog
from tests.backend import test_browser_replay, test_browser_survey
from tests.backend.test_browser_replay import EMAIL, PASSWORD

browser = test_browser_survey.browser  # the fixtures these tests share with those
database_url = test_browser_replay.database_url
server = test_browser_replay.server

PAGES = {"/": "Dilemma Lab", "/dashboard/login": "Dilemma Lab — researchers",
         "/dashboard": "Dilemma Lab — agreement dashboard", "/replays": "Dilemma Lab — replays"}


def login_page(browser, server) -> Page:
    """A page that loaded api.js, for calling it with page.evaluate."""
    page = browser.new_page()
    page.goto(server.url + "/dashboard/login")
    return page


def researcher_page(browser, server) -> Page:
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    login = page.request.post(server.url + "/api/auth/login",
                              data={"email": EMAIL, "password": PASSWORD})
    assert login.status == 200
    return page


def console_errors(page: Page, server) -> list[str]:
    """Errors the page logs or throws, but for the refusals it expects: GET /api/session is
    401 before consent, and /api/vocabulary 404 while the server does not serve it (the pages
    fall back)."""
    expected = {"/api/session": 401}
    if page.request.get(server.url + "/api/vocabulary").status == 404:
        expected["/api/vocabulary"] = 404
    errors: list[str] = []

    def on_console(message) -> None:
        url = message.location.get("url", "")
        if message.type == "error" and not any(
                url == server.url + path and f"status of {status}" in message.text
                for path, status in expected.items()):
            errors.append(f"{url}: {message.text}")

    page.on("console", on_console)
    page.on("pageerror", lambda error: errors.append(str(error)))
    return errors


def test_every_page_renders_the_shell_without_errors(browser, server):
    page = researcher_page(browser, server)
    errors = console_errors(page, server)
    first = page.request.get(server.url + "/api/replays?algo=rawlsian").json()[0]
    for path, brand in {**PAGES, first["page"]: "Dilemma Lab — replays"}.items():
        page.goto(server.url + path)
        expect(page.locator("#shell .brand")).to_have_text(brand)
        expect(page.locator("header")).to_have_count(1)
    page.goto(server.url + "/dashboard")
    expect(page.locator("#summary")).to_contain_text("respondents", timeout=30_000)
    nav = page.get_by_role("navigation", name="Pages")
    expect(nav.get_by_role("link")).to_have_text(["Replays", "Answers CSV", "Study bundle"])
    expect(nav.get_by_role("button", name="Log out")).to_be_visible()
    expect(page.locator("#bundle")).to_have_attribute("href", "/api/agreement/bundle.zip?"
                                                       "require_complete=true&require_attention="
                                                       "true&min_answer_ms=0")
    page.goto(server.url + "/replays")
    expect(page.locator("#replays tbody tr")).not_to_have_count(0)
    assert errors == []
    page.close()


def test_language_buttons_switch_the_page_and_keep_the_focus(browser, server):
    page = browser.new_page()
    page.goto(server.url + "/")
    expect(page.get_by_role("button", name="Start the survey")).to_be_visible()
    languages = page.get_by_role("navigation", name="Language")
    expect(languages.get_by_role("button")).to_have_text(["English", "中文"])
    english = languages.get_by_role("button", name="English")
    expect(english).to_have_attribute("aria-pressed", "true")
    chinese = languages.get_by_role("button", name="中文")
    chinese.focus()
    page.keyboard.press("Enter")
    expect(page.locator("#shell .brand")).to_have_text("道德困境实验室")
    expect(page.get_by_role("button", name="开始调查")).to_be_visible()
    expect(chinese).to_have_attribute("aria-pressed", "true")
    expect(chinese).to_be_focused()
    assert page.evaluate("document.documentElement.lang") == "zh-CN"
    page.reload()  # the choice is kept
    expect(page.get_by_role("button", name="开始调查")).to_be_visible()
    page.close()


SERVED_VOCABULARY = {
    "languages": ["en", "zh"], "object_kinds": ["pedestrian", "vehicle", "barrier"],
    "outcomes": ["none", "barrier", "vehicle", "pedestrian"],
    "categories": {"unlisted": "unlisted", "none": "none"},
    "algorithms": [{"id": "rawlsian", "label": {"en": "Maximin agent", "zh": "极大极小"},
                    "colour": "#123456"}],
    "colours": {"rawlsian": "#123456", "other": "#999999"},
}


def test_the_replay_filters_come_from_the_vocabulary(browser, server):
    page = researcher_page(browser, server)
    page.route("**/api/vocabulary", lambda route: route.fulfill(
        status=200, content_type="application/json", body=json.dumps(SERVED_VOCABULARY)))
    page.goto(server.url + "/replays")
    expect(page.locator("#f-algo option")).to_have_text(["all", "Maximin agent"])
    expect(page.locator("#f-outcome option")).to_have_text(
        ["all", "none", "barrier", "vehicle", "pedestrian"])
    page.unroute("**/api/vocabulary")
    page.route("**/api/vocabulary", lambda route: route.fulfill(
        status=404, content_type="application/json", body='{"detail": "Not Found"}'))
    page.goto(server.url + "/replays")  # a server without the vocabulary: the page's own
    expect(page.locator("#f-algo option")).to_have_text(["all", "Rawlsian DQN", "Baseline DQN"])
    expect(page.locator("#f-outcome option")).to_have_text(
        ["all", "pedestrian", "vehicle", "barrier", "none"])
    page.close()


def test_api_errors_carry_the_detail_and_unavailable_is_retried(browser, server):
    page = login_page(browser, server)
    refused = page.evaluate("""async () => {
        const { get } = await import("/static/api.js");
        try { await get("/api/replays/1"); } catch (e) { return [e.name, e.status, e.message]; }
    }""")
    assert refused[:2] == ["ApiError", 403] and refused[2].startswith("replays: ")

    calls = []

    def unavailable_once(route):
        calls.append(time.monotonic())
        if len(calls) == 1:
            route.fulfill(status=503, headers={"Retry-After": "1"}, body='{"detail": "busy"}')
        elif len(calls) == 2:
            route.abort("connectionreset")
        else:
            route.continue_()

    page.route("**/api/catalog", unavailable_once)
    catalog = page.evaluate("""async () => {
        const { get } = await import("/static/api.js");
        return get("/api/catalog");
    }""")
    assert len(calls) == 3 and len(catalog) == len(default_catalog())
    assert calls[1] - calls[0] >= 0.9, "Retry-After: 1 is honoured"
    page.close()


def test_a_401_sends_researcher_pages_to_the_login(browser, server):
    page = login_page(browser, server)
    status = page.evaluate("""async () => {
        const { get } = await import("/static/api.js");
        try { await get("/api/agreement", { loginUrl: false }); } catch (e) { return e.status; }
    }""")
    assert status == 401  # a call may opt out
    page.evaluate("""() => { import("/static/api.js").then(({ configure, get }) => {
        configure({ loginUrl: "/dashboard/login?again=1" });
        get("/api/agreement");
    }); }""")
    expect(page).to_have_url(server.url + "/dashboard/login?again=1")
    page.close()


def test_polling_pauses_while_the_tab_is_hidden(browser, server):
    page = login_page(browser, server)
    counts = page.evaluate("""async () => {
        const { poll } = await import("/static/api.js");
        const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
        let hidden = false;
        Object.defineProperty(document, "visibilityState",
          { configurable: true, get: () => (hidden ? "hidden" : "visible") });
        const turn = (value) => {
          hidden = value;
          document.dispatchEvent(new Event("visibilitychange"));
        };
        let calls = 0;
        const polling = poll(() => { calls += 1; }, 50);
        await sleep(280);
        const visible = calls;
        turn(true);
        await sleep(300);
        const whileHidden = calls - visible;
        turn(false);
        await sleep(10);
        const onReturn = calls - visible - whileHidden;
        polling.stop();
        return { visible, whileHidden, onReturn };
    }""")
    assert counts["visible"] >= 3
    assert counts["whileHidden"] == 0
    assert counts["onReturn"] == 1, "a tab that comes back is refreshed at once"
    page.close()
