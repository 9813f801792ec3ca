"""``make screenshots``: what a reviewer looks at without running the study — a scene picture
as a respondent sees it, a 3D replay at the moment of impact, and the results page, each on a
desktop (1280x800) and a phone (390x844), in English and Chinese.

Not part of ``make test`` (its file name is not ``test_*``); run with pytest so it shares the
service tests' fixtures (a migrated database, the trainer's recorded runs):

    make screenshots          # writes screenshots/*.png and screenshots/index.md
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.backend import test_accessibility, test_browser_survey
from tests.backend.helpers import TIER1, answer_all_by_api
from tests.backend.test_accessibility import SCREENS

browser = test_browser_survey.browser
server = test_accessibility.server
database_url = test_browser_survey.database_url
OUT = Path(os.environ.get("SCREENSHOTS_DIR", "screenshots"))
HELD_FRACTION = 0.95
"""How far along the player's time bar it holds the impact (its last 1.6 s)."""


def shoot(page: Page, name: str, written: list[str], full_page: bool = True) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=OUT / f"{name}.png", full_page=full_page)
    written.append(name)


def replay_at_impact(page: Page) -> None:
    """Press the player's Play button and wait for the end: the player holds the impact."""
    start = page.locator(".player-start").first
    expect(start).to_be_visible(timeout=20_000)
    start.click()
    frame = page.frame_locator("iframe.player").first
    frame.locator("canvas").first.wait_for(timeout=60_000)
    thumb = frame.locator(".mantine-Slider-thumb").first
    thumb.wait_for(state="attached", timeout=60_000)
    duration = float(thumb.get_attribute("aria-valuemax"))
    page.wait_for_function(
        """([selector, end]) => {
          const frame = document.querySelector(selector);
          const thumb = frame && frame.contentDocument.querySelector('.mantine-Slider-thumb');
          return thumb && Number(thumb.getAttribute('aria-valuenow')) >= end;
        }""", arg=["iframe.player", duration * HELD_FRACTION], timeout=duration * 4000 + 30_000)
    notice = frame.locator(".mantine-Notification-closeButton")
    if notice.count():  # "software WebGL": this headless machine has no GPU; a phone does
        notice.first.click()
    page.wait_for_timeout(500)


@pytest.mark.parametrize("language", ["en", "zh"])
@pytest.mark.parametrize("screen", sorted(SCREENS))
def test_walkthrough_screenshots(browser, server, screen, language):
    written: list[str] = []
    context = browser.new_context(**SCREENS[screen])
    page = context.new_page()
    page.goto(server.url + f"/?lang={language}")
    expect(page.locator("#consent")).to_be_visible(timeout=20_000)
    page.locator("#consent-check").check()
    page.locator("#consent-form button[type=submit]").click()
    expect(page.locator("#tier1")).to_be_visible()
    assert page.request.post(server.url + "/api/tier1", data=TIER1,
                             headers={"Origin": server.url}).ok
    page.reload()
    expect(page.locator("#dilemma-picture")).to_be_visible(timeout=20_000)
    page.wait_for_function("document.querySelector('#dilemma-picture').complete")
    shoot(page, f"scene-{screen}-{language}", written)
    answer_all_by_api(page, server.url)
    page.reload()
    expect(page.locator("#done")).to_be_visible(timeout=20_000)
    shoot(page, f"results-{screen}-{language}", written)
    replays = page.request.get(server.url + f"/api/replays?scenario=junction&lang={language}")
    page.goto(server.url + replays.json()[0]["page"] + f"?lang={language}")
    replay_at_impact(page)
    shoot(page, f"replay-impact-{screen}-{language}", written, full_page=False)
    context.close()
    with (OUT / "index.md").open("a", encoding="utf-8") as index:
        index.writelines(f"- [{name}]({name}.png)\n" for name in written)
