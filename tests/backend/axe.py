"""axe-core (vendored under ``vendor/``, never fetched) run inside a Playwright page: the
accessibility findings a respondent with a screen reader or a keyboard would run into."""

from __future__ import annotations

from pathlib import Path

from playwright.sync_api import Frame, Page

AXE_SCRIPT = Path(__file__).parent / "vendor" / "axe-4.14.1.min.js"
BLOCKING_IMPACTS = ("serious", "critical")


def axe_findings(target: Page | Frame, impacts: tuple[str, ...] = BLOCKING_IMPACTS) -> list[str]:
    """One line per violation of ``impacts`` on the current page (or frame): rule, impact and
    the first offending element, so a failing assertion says what to fix."""
    if not target.evaluate("() => typeof window.axe !== 'undefined'"):
        # Evaluated through the DevTools protocol, not as a <script> element: the pages' content
        # security policy (script-src 'self') refuses inline scripts, and must stay as served.
        target.evaluate(AXE_SCRIPT.read_text(encoding="utf-8") + "\n;true")
    result = target.evaluate("async () => await window.axe.run(document, "
                             "{resultTypes: ['violations']})")
    return [f"{v['id']} ({v['impact']}): {v['help']} at {v['nodes'][0]['target']}"
            for v in result["violations"] if v["impact"] in impacts]
