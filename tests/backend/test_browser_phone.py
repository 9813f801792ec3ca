"""The survey on a phone and for keyboard users, in Chromium: the done page fits a 390 px screen
(the long private link wraps instead of widening the page) and the focus ring stands out from
the background by the 3:1 WCAG asks of a focus indicator."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.backend import test_browser_survey
from tests.backend.helpers import TIER1, answer_all_by_api

browser = test_browser_survey.browser  # the fixtures these tests share with the survey's
database_url = test_browser_survey.database_url
server = test_browser_survey.server
PHONE = {"width": 390, "height": 844}
FOCUS_CONTRAST = 3.0


def finish_survey(page, base: str) -> None:
    """Every answer through the API, with the page's own cookie."""
    api = page.request
    origin = {"Origin": base}
    assert api.post(base + "/api/session", data={"consent": True}, headers=origin).ok
    assert api.post(base + "/api/tier1", data=TIER1, headers=origin).ok
    answer_all_by_api(page, base)


def test_the_done_page_fits_a_phone_screen(browser, server):
    page = browser.new_page(viewport=PHONE, is_mobile=True, has_touch=True)
    finish_survey(page, server.url)
    page.goto(server.url + "/")
    link = page.locator("#resume-link")
    expect(link).to_contain_text("resume=")
    assert len(link.inner_text()) > PHONE["width"] // 8, "a link longer than the screen is wide"
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= PHONE["width"], f"the page is {width} px wide on a {PHONE['width']} px screen"


def relative_luminance(rgb: list[float]) -> float:
    def linear(channel: float) -> float:
        c = channel / 255
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4
    r, g, b = (linear(c) for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def test_the_focus_ring_contrasts_with_the_background(browser, server):
    page = browser.new_page()
    page.goto(server.url + "/")
    page.keyboard.press("Tab")
    colours = page.evaluate("""() => {
        const rgb = (s) => s.match(/[\\d.]+/g).map(Number);
        const focused = document.activeElement;
        return {ring: rgb(getComputedStyle(focused).outlineColor),
                width: parseFloat(getComputedStyle(focused).outlineWidth),
                background: rgb(getComputedStyle(document.body).backgroundColor)};
    }""")
    assert colours["width"] >= 2
    lighter, darker = sorted((relative_luminance(colours["ring"]),
                              relative_luminance(colours["background"])), reverse=True)
    assert (lighter + 0.05) / (darker + 0.05) >= FOCUS_CONTRAST
