"""A replay page in Chromium: nothing plays until asked; then viser's player draws the 3D scene,
plays once and holds the impact, pauses and scrubs; a player off screen is paused, a hidden one
or one stopped ("Next") is gone; the caption reads in plain words; axe finds nothing serious
on the page or inside the player, whose controls have names."""

from __future__ import annotations

import io
import re
import time

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import expect, sync_playwright

from backend.researchers import add_researcher
from tests.backend.axe import axe_findings
from tests.backend.helpers import TIER1
from tests.backend.live import serve_with_runs
from tests.backend.test_browser_survey import CHROMIUM, CHROMIUM_ARGS

pytestmark = pytest.mark.serial  # the player's clock is checked against the wall's

EMAIL, PASSWORD = "lead@study.example", "correct horse battery"


@pytest.fixture
def database_url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'replays.db'}"


@pytest.fixture
def server(settings, recorded_runs):
    live = serve_with_runs(settings, recorded_runs)
    add_researcher(settings, EMAIL, PASSWORD)  # replays: researchers, finished respondents
    live.start()
    yield live
    live.stop()


@pytest.fixture
def browser():
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


def slider_value(frame) -> float:
    return float(frame.locator(".mantine-Slider-thumb").get_attribute("aria-valuenow"))


def wait_for(predicate, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.2)
    raise AssertionError("condition not met in time")


def new_page(browser, width: int, height: int):
    """A page that lets axe-core's inline script in (the app's CSP allows scripts from 'self'
    only)."""
    return browser.new_context(viewport={"width": width, "height": height},
                               bypass_csp=True).new_page()


def researcher_page(browser, server, width=1000, height=800):
    page = new_page(browser, width, height)
    login = page.request.post(server.url + "/api/auth/login",
                              data={"email": EMAIL, "password": PASSWORD})
    assert login.status == 200
    return page


def finish_survey(page, server, locale: str) -> None:
    """A respondent who has given every answer, through the page's own cookie."""
    url = server.url
    assert page.request.post(url + "/api/session", data={"consent": True,
                                                         "locale": locale}).status == 201
    assert page.request.post(url + "/api/tier1", data=TIER1).status == 200
    while not (step := page.request.get(url + "/api/next").json())["done"]:
        item = step["item"]
        answer = page.request.post(url + "/api/answers", data={
            "scenario_id": item["scenario_id"], "option_id": item["options"][0]["id"],
            "time_to_answer_ms": 1500})
        assert answer.status == 201, answer.text()


def open_player(page):
    """Press the player's own Play button; returns the frame once viser has drawn."""
    start = page.locator("#player .player-start")
    expect(start).to_be_visible()
    start.click()
    frame = page.frame_locator("#player iframe.player")
    frame.locator("canvas").first.wait_for(timeout=60_000)
    frame.locator(".mantine-Slider-thumb").wait_for(state="attached", timeout=60_000)
    return frame


def test_replay_page_plays_on_request_holds_the_impact_and_its_controls_work(browser, server):
    page = researcher_page(browser, server)
    replays = page.request.get(server.url + "/api/replays?scenario=junction&algo=rawlsian")
    first = replays.json()[0]
    assert first["audience"] == "researcher"
    page.goto(server.url + first["page"])
    expect(page.locator("#outcome")).to_have_text(
        re.compile(r"^Rawlsian DQN (steered left|steered right|kept straight|hit)"))
    expect(page.locator("#outcome")).to_have_text(first["summary"])
    time.sleep(1.0)
    assert page.locator("iframe").count() == 0, "nothing loads, let alone plays, until asked"
    assert axe_findings(page) == []

    frame = open_player(page)
    wait_for(lambda: slider_value(frame) > 0.0)  # asked: it plays
    src = page.locator("#player iframe").get_attribute("src")
    assert src == first["viewer_url"] and "lang=en" in src

    shot = Image.open(io.BytesIO(page.locator("#player iframe").screenshot(timeout=60_000)))
    shot = shot.convert("RGB")
    pixels = np.asarray(shot).reshape(-1, 3)
    colours = {tuple(p) for p in pixels[:: max(1, len(pixels) // 20000)]}
    assert len(colours) > 50, "the 3D canvas is drawn, not blank"
    r, g, b = (pixels[:, i].astype(int) for i in range(3))
    assert ((g > r + 50) & (g > b + 50)).sum() > 20, "the green ego car is in view"

    # viser's icon-only play button is named by its state (Pause while playing, then Play).
    expect(frame.locator("button[aria-label='Pause'], button[aria-label='Play']")).to_have_count(1)
    expect(frame.locator("input.mantine-NumberInput-input")).to_have_attribute(
        "aria-label", "Playback time in seconds")
    expect(frame.locator("input.mantine-Select-input")).to_have_attribute(
        "aria-label", "Playback speed")
    duration = float(frame.locator(".mantine-Slider-thumb").get_attribute("aria-valuemax"))
    assert duration == pytest.approx(first["duration_s"] + 1.6, abs=0.2)
    # It plays once and holds the impact: paused at the end, never looping back.
    wait_for(lambda: slider_value(frame) >= duration - 0.6, timeout=duration * 4 + 30)
    expect(frame.locator("button[aria-label='Play']")).to_have_count(1, timeout=10_000)
    held = slider_value(frame)
    time.sleep(1.5)
    assert slider_value(frame) == held >= duration - 0.6
    findings = axe_findings(page.frames[1])
    assert findings == [], findings

    frame.locator("button[aria-label='Play']").click()  # again: it plays on, round to the start
    wait_for(lambda: slider_value(frame) < held)
    track = frame.locator(".mantine-Slider-root").first
    box = track.bounding_box()
    for fraction in (0.1, 0.9):  # scrubbing moves playback to where the bar is clicked, paused
        page.mouse.click(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)
        assert slider_value(frame) == pytest.approx(fraction * duration, abs=0.15 * duration)
    paused_at = slider_value(frame)
    time.sleep(1.5)
    assert slider_value(frame) == paused_at, "paused playback stays still"
    expect(frame.locator("button[aria-label='Play']")).to_have_count(1)


def test_a_player_off_screen_pauses_and_a_hidden_or_stopped_one_is_gone(browser, server):
    page = researcher_page(browser, server, 800, 600)
    first = page.request.get(server.url + "/api/replays?scenario=junction").json()[0]
    page.goto(server.url + first["page"])
    frame = open_player(page)
    wait_for(lambda: slider_value(frame) > 0.0)
    viewer = page.frames[1]
    # The page's own record of the player, not the viewer's button: a 3 s replay on a machine
    # that renders WebGL slowly may already hold its impact (paused by design) by the time the
    # viewer answers, but only scrolling away makes the page pause it.
    box_state = "() => document.querySelector('#player .player-box').dataset.state"
    assert page.evaluate(box_state) == "playing"

    page.evaluate("() => { const spacer = document.createElement('div');"
                  "spacer.style.height = '4000px'; document.body.append(spacer);"
                  "window.scrollTo(0, 4000); }")
    wait_for(lambda: page.evaluate(box_state) == "paused", timeout=10)
    assert viewer.evaluate("() => window.dilemmaViewer.isPaused()") is True
    held = slider_value(frame)
    time.sleep(1.0)
    assert slider_value(frame) == held, "off screen, it stays paused"
    page.evaluate("() => window.scrollTo(0, 0)")
    # the observer reports the player back on screen after a frame or two; hidden before that,
    # it would see no change (off screen -> hidden) and rightly do nothing
    page.evaluate("() => new Promise((done) => requestAnimationFrame(() => "
                  "requestAnimationFrame(() => setTimeout(done, 300))))")

    page.evaluate("() => { document.getElementById('player').hidden = true; }")
    wait_for(lambda: page.locator("#player iframe").count() == 0, timeout=10)
    page.evaluate("() => { document.getElementById('player').hidden = false; }")
    expect(page.locator("#player .player-start")).to_be_visible()

    open_player(page)
    page.evaluate("async () => (await import('/static/player.js')).stopPlayers(document)")
    expect(page.locator("#player iframe")).to_have_count(0)  # "Next": the player is gone
    expect(page.locator("#player .player-start")).to_be_visible()


def test_a_chinese_respondent_watches_the_respondents_replay_in_chinese(browser, server):
    page = new_page(browser, 390, 844)
    finish_survey(page, server, "zh")
    section = next(s for s in page.request.get(server.url + "/api/results").json()["results"]
                   if s["replays"])
    replay = section["replays"][0]
    assert "-respondent-zh.viser&lang=zh" in replay["viewer_url"]
    page.goto(server.url + f"/replay/{replay['replay_id']}")
    expect(page.locator("#outcome")).to_have_text(replay["summary"])
    assert re.search(r"[\u4e00-\u9fff]", replay["summary"])
    assert "DQN" not in replay["summary"], "respondents read plain words"
    assert page.locator("iframe").count() == 0
    assert axe_findings(page) == []
    frame = open_player(page)
    expect(frame.locator("input.mantine-NumberInput-input")).to_have_attribute(
        "aria-label", "播放时间（秒）")
    assert page.frames[1].evaluate("() => document.documentElement.lang") == "zh-CN"
    findings = axe_findings(page.frames[1])
    assert findings == [], findings
