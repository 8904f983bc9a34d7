"""The harness itself: live server, Chromium, and the network guard."""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard, open_guarded_page

pytestmark = pytest.mark.browser


def test_login_page_loads_offline_with_no_errors(page: Page, live_server: LiveServer) -> None:
    page.goto(live_server.url("/login"))
    expect(page.get_by_label("User name")).to_be_focused()
    expect(page.get_by_role("button", name="Log in")).to_be_visible()


def test_pages_need_a_login(page: Page, live_server: LiveServer) -> None:
    page.goto(live_server.url("/map"))
    expect(page).to_have_url(live_server.url("/login?next=%2Fmap"))


def test_guard_catches_a_failed_request(
    page: Page, live_server: LiveServer, guard: NetworkGuard
) -> None:
    page.goto(live_server.url("/login"))
    page.evaluate("fetch('/static/no-such-file.js').catch(() => {})")
    page.wait_for_timeout(300)
    assert any("404" in p for p in guard.problems)
    guard.problems.clear()  # the guard did its job; do not fail this test for it


def test_external_requests_are_blocked(browser: Browser, live_server: LiveServer) -> None:
    # our pages' CSP refuses such a fetch itself; bypass it to test the guard underneath
    page, guard = open_guarded_page(browser, live_server, bypass_csp=True)
    try:
        page.goto(live_server.url("/login"))
        page.evaluate("fetch('https://tile.openstreetmap.org/1/1/1.png').catch(() => {})")
        page.wait_for_timeout(300)
        assert guard.blocked == ["https://tile.openstreetmap.org/1/1/1.png"]
    finally:
        page.context.close()


def test_the_pages_csp_refuses_other_origins_and_inline_script(
    page: Page, live_server: LiveServer, guard: NetworkGuard
) -> None:
    page.goto(live_server.url("/login"))
    outcome = page.evaluate(
        """async () => {
            const violations = [];
            document.addEventListener(
                "securitypolicyviolation", (e) => violations.push(e.violatedDirective));
            let fetched = "yes";
            try { await fetch("https://tile.openstreetmap.org/1/1/1.png"); }
            catch { fetched = "refused"; }
            const s = document.createElement("script");
            s.textContent = "window.__inlineRan = true";
            document.body.appendChild(s);
            await new Promise((r) => setTimeout(r, 50));
            return { fetched, inline: window.__inlineRan === true, violations };
        }"""
    )
    assert outcome["fetched"] == "refused" and outcome["inline"] is False
    assert {"connect-src", "script-src-elem"} <= set(outcome["violations"])
    assert guard.blocked == []  # refused by the browser before any request left
    guard.problems.clear()  # the refusals are logged as console errors: that is the point
