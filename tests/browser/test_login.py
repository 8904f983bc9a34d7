"""Log-in page: a user logs in and lands where they were going; mistakes are said plainly."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard
from tests.browser.seed import PASSWORD, Seeded

pytestmark = pytest.mark.browser


def test_log_in_goes_where_the_user_was_heading(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    run_id = seeded.run_ids[0]
    page.goto(live_server.url(f"/runs/{run_id}"))
    expect(page).to_have_url(live_server.url(f"/login?next=%2Fruns%2F{run_id}"))
    page.get_by_label("User name").fill(seeded.users["supervisor"])
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Log in").click()
    expect(page).to_have_url(live_server.url(f"/runs/{run_id}"))
    expect(page.locator(".role-badge")).to_have_text("supervisor")
    expect(page.locator("body")).to_have_attribute("data-ready", "true")


def test_wrong_password_is_said_in_plain_words(
    page: Page, live_server: LiveServer, seeded: Seeded, guard: NetworkGuard
) -> None:
    guard.allow(401, r"^/api/v1/auth/login$")
    page.goto(live_server.url("/login"))
    page.get_by_label("User name").fill(seeded.users["operator"])
    page.get_by_label("Password").fill("not-the-password")
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_role("alert")).to_have_text(
        "The user name or password is not right. Check them and try again."
    )
    expect(page).to_have_url(live_server.url("/login"))
