"""A replay page in Chromium: the viser player loads, draws the 3D scene, plays, pauses, scrubs."""

from __future__ import annotations

import io
import re
import time

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import expect, sync_playwright

from backend.researchers import add_researcher
from tests.backend.live import serve_with_runs
from tests.backend.test_browser_survey import CHROMIUM, CHROMIUM_ARGS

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


def slider_value(frame) -> float:
    return float(frame.locator(".mantine-Slider-thumb").get_attribute("aria-valuenow"))


def wait_for(predicate, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.2)
    raise AssertionError("condition not met in time")


def test_replay_page_draws_and_its_controls_work(server):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1000, "height": 800})
        login = page.request.post(server.url + "/api/auth/login",
                                  data={"email": EMAIL, "password": PASSWORD})
        assert login.status == 200
        replays = page.request.get(server.url + "/api/replays?scenario=junction&algo=rawlsian")
        first = replays.json()[0]
        page.goto(server.url + first["page"])
        expect(page.locator("#outcome")).to_have_text(re.compile(r"^Rawlsian DQN"))
        frame = page.frame_locator("#player")
        frame.locator("canvas").first.wait_for(timeout=60_000)
        wait_for(lambda: slider_value(frame) > 0.0)  # it plays by itself

        shot = Image.open(io.BytesIO(page.locator("#player").screenshot())).convert("RGB")
        pixels = np.asarray(shot).reshape(-1, 3)
        colours = {tuple(p) for p in pixels[:: max(1, len(pixels) // 20000)]}
        assert len(colours) > 50, "the 3D canvas is drawn, not blank"
        r, g, b = (pixels[:, i].astype(int) for i in range(3))
        assert ((g > r + 50) & (g > b + 50)).sum() > 20, "the green ego car is in view"
        assert ((b > r + 60) & (b > g + 20)).sum() > 20, "the blue parked car is in view"

        play_pause = frame.locator("button.mantine-ActionIcon-root:not([aria-label])").first
        play_pause.click()  # pause
        paused_at = slider_value(frame)
        time.sleep(1.5)
        assert slider_value(frame) == paused_at, "paused playback stays still"

        track = frame.locator(".mantine-Slider-root").first
        box = track.bounding_box()
        duration = float(frame.locator(".mantine-Slider-thumb").get_attribute("aria-valuemax"))
        assert duration == pytest.approx(first["duration_s"] + 1.0, abs=0.2)
        for fraction in (0.1, 0.9):  # scrubbing moves playback to where the bar is clicked
            page.mouse.click(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)
            assert slider_value(frame) == pytest.approx(fraction * duration, abs=0.15 * duration)
        browser.close()
