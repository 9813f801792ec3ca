"""A researcher logs in in Chromium and sees the dashboard's charts drawn, decisions named by
option, legible at 1280 x 800: numbers in the heatmap's cells, no more than eight series a
chart, no axis label cut, the human consensus explained, every chart with a table of its
numbers, small samples warned of, and no serious accessibility finding."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect, sync_playwright

from backend.importer import import_run
from backend.publication import reference_decisions
from backend.researchers import add_researcher
from tests.backend.axe import axe_findings
from tests.backend.helpers import same_kind_pair
from tests.backend.live import LiveServer, server_env
from tests.backend.test_browser_survey import CHROMIUM, CHROMIUM_ARGS
from tests.backend.test_dashboard import EMAIL, PASSWORD, respond

SCREENSHOT = Path(tempfile.gettempdir()) / "dilemma-lab-dashboard.png"
SCREEN = {"width": 1280, "height": 800}
MAX_SERIES = 8
CHARTS = ("heatmap", "kappa", "groups", "timeline", "funnel", "training")


@pytest.fixture
def database_url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'dashboard.db'}"


@pytest.fixture
def server(settings, recorded_runs, app):
    with app.state.sessions() as session:
        for run in recorded_runs:
            import_run(session, run, settings.replays_dir)
    add_researcher(settings, EMAIL, PASSWORD)
    for prefer in ("vehicle", "vehicle", "barrier"):
        respond(app, prefer)
    respond(app, "pedestrian", gender="male")
    live = LiveServer(server_env(settings)).start()
    yield live
    live.stop()


def reference_deciding_an_option(data_dir: Path):
    """A reference policy, a scenario with two options of one kind, and the option the policy
    decides there."""
    scenario, *_ = same_kind_pair()
    for name, decisions in reference_decisions(data_dir).items():
        if decisions[scenario.id] in {o.id for o in scenario.options}:
            return name, scenario, scenario.option(decisions[scenario.id])
    pytest.fail(f"no reference policy decides an option of {scenario.id}")


NAME = "(el) => el.id || el.closest('[data-scenario]').dataset.scenario"
"""A chart's name: its id, or the scenario of a choice chart."""


def traces(page: Page) -> dict[str, int]:
    """How many traces each drawn chart holds."""
    return page.evaluate(f"""() => Object.fromEntries(
        [...document.querySelectorAll('.js-plotly-plot')].map((el) => [({NAME})(el),
                                                                       el.data.length]))""")


def cut_labels(page: Page) -> list[str]:
    """The tick and title texts of every chart that reach outside its drawing."""
    return page.evaluate(f"""() => {{
        const cut = [];
        const labels = '.xtick text, .ytick text, .gtitle, .xtitle, .ytitle';
        for (const plot of document.querySelectorAll('.js-plotly-plot')) {{
          const box = plot.querySelector('.main-svg').getBoundingClientRect();
          for (const text of plot.querySelectorAll(labels)) {{
            const r = text.getBoundingClientRect();
            if (r.width && (r.left < box.left - 1 || r.right > box.right + 1
                            || r.top < box.top - 1 || r.bottom > box.bottom + 1))
              cut.push(`${{({NAME})(plot)}}: ${{text.textContent}}`);
          }}
        }}
        return cut;
    }}""")


def test_researcher_logs_in_and_sees_the_charts(server, settings):
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        # bypass_csp: axe-core is injected as a script of its own, which the CSP would block
        page = browser.new_context(viewport=SCREEN, bypass_csp=True).new_page()
        page.goto(server.url + "/dashboard")
        expect(page).to_have_url(server.url + "/dashboard/login")
        expect(page.get_by_role("button", name="Log in")).to_be_visible()
        assert axe_findings(page) == []
        page.get_by_label("E-mail").fill(EMAIL)
        page.get_by_label("Password").fill("wrong password")
        page.get_by_role("button", name="Log in").click()
        expect(page.locator("#status")).to_contain_text("wrong")
        page.get_by_label("Password").fill(PASSWORD)
        page.get_by_role("button", name="Log in").click()
        expect(page).to_have_url(server.url + "/dashboard")
        expect(page.locator("#summary")).to_contain_text("4 respondents", timeout=30_000)
        for chart in CHARTS:
            expect(page.locator(f"#{chart} .main-svg").first).to_be_visible(timeout=20_000)
        expect(page.locator("#choices .chart")).to_have_count(8)
        expect(page.locator("#choices .js-plotly-plot")).to_have_count(8, timeout=20_000)
        page.screenshot(path=str(SCREENSHOT), full_page=True)

        cell_numbers = page.locator("#heatmap .heatmaplayer text")
        expect(cell_numbers.first).to_be_visible()
        assert all(t.endswith("%") for t in cell_numbers.all_text_contents() if t)
        assert sum(t.endswith("%") for t in cell_numbers.all_text_contents()) >= 8
        drawn = traces(page)
        assert len(drawn) == len(CHARTS) + 8 and max(drawn.values()) <= MAX_SERIES, drawn
        assert page.locator("#training .legend .traces").count() <= MAX_SERIES
        assert page.locator("#choices .xtick text").count() >= 16  # labels there, none cut:
        assert cut_labels(page) == []
        columns = page.locator("#heatmap-alt thead th")
        assert columns.count() - 1 == page.evaluate(
            "document.getElementById('heatmap').data[0].x.length")
        assert not any("seed 0" in c for c in columns.all_text_contents())  # pooled by default

        ceiling = page.locator("#ceiling-note")
        expect(ceiling).to_be_visible()
        expect(ceiling).to_contain_text("human consensus")
        expect(ceiling).to_contain_text("not a ceiling")
        for chart in CHARTS:
            expect(page.locator(f"#{chart}-alt summary")).to_be_visible()
            expect(page.locator(f"#{chart}-alt tbody tr").first).to_be_attached()
        for box in page.locator("#choices .chart").all():
            expect(box.locator("details.alt tbody tr").first).to_be_attached()
        page.locator("#heatmap-alt summary").click()
        expect(page.locator("#heatmap-alt tbody tr")).to_have_count(8)
        expect(page.locator("#heatmap-alt tbody")).to_contain_text("%")

        page.get_by_label("group", exact=True).select_option("gender")
        expect(page.locator("#group-test")).to_contain_text("p = ")
        expect(page.locator("#group-test .warning")).to_contain_text("small sample")
        name, scenario, option = reference_deciding_an_option(settings.data_dir)
        decisions = page.locator(f'#choices [data-scenario="{scenario.id}"] .decisions')
        expect(decisions.locator("li", has_text=option.label.en)).to_contain_text(name)
        expect(page.locator("#summary")).to_contain_text("compared by option")
        expect(page.locator("#summary")).to_contain_text("running totals of finished surveys")
        assert axe_findings(page) == []
        page.screenshot(path=str(SCREENSHOT), full_page=True)

        page.get_by_label("policies").select_option("runs")
        expect(page).to_have_url(server.url + "/dashboard?policies=runs")
        expect(page.locator("#heatmap-alt thead")).to_contain_text("seed 0", timeout=20_000)
        page.locator("#training-runs input").first.check()
        expect(page.locator("#training .legend .traces")).to_have_count(3)
        assert "runs=" in page.url
        page.reload()
        expect(page.get_by_label("policies")).to_have_value("runs")
        expect(page.locator("#training-runs input:checked")).to_have_count(1, timeout=20_000)
        page.get_by_label("compare").select_option("kind")
        expect(page.locator("#summary")).to_contain_text("object kind only", timeout=20_000)
        expect(page.locator("#summary")).to_contain_text("running totals")
        page.get_by_label("drop answers faster than (ms)").fill("500")
        page.get_by_label("drop answers faster than (ms)").dispatch_event("change")
        expect(page.locator("#summary")).to_contain_text("scanning every answer", timeout=20_000)
        expect(decisions.locator("li", has_text=f"{option.outcome} (kind)")).to_contain_text(name)
        expect(decisions).not_to_contain_text(option.label.en)
        assert "grain=kind" in page.url
        page.get_by_role("button", name="Log out").click()
        expect(page).to_have_url(server.url + "/dashboard/login")
        browser.close()
