"""The harness itself: live server, Chromium, and the network guard."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard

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


def test_external_requests_are_blocked(
    page: Page, live_server: LiveServer, guard: NetworkGuard
) -> None:
    page.goto(live_server.url("/login"))
    page.evaluate("fetch('https://tile.openstreetmap.org/1/1/1.png').catch(() => {})")
    page.wait_for_timeout(300)
    assert guard.blocked == ["https://tile.openstreetmap.org/1/1/1.png"]
