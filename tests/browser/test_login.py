"""Log-in page: a user logs in and lands where they were going; mistakes are said plainly."""

from __future__ import annotations

from urllib.parse import unquote

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard, log_in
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


def test_log_out_button_ends_the_session(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    log_in(page, live_server, seeded.users["supervisor"])
    page.goto(live_server.url("/map?window=day"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    saved = page.context.cookies()
    page.get_by_role("button", name="Log out").click()
    expect(page).to_have_url(live_server.url("/login"))
    page.wait_for_load_state("networkidle")  # let the log-in page's modules finish loading
    # the cookie saved before log-out, put back, opens nothing any more
    page.context.add_cookies(saved)  # type: ignore[arg-type]
    page.goto(live_server.url("/map"))
    expect(page).to_have_url(live_server.url("/login?next=%2Fmap"))
    assert page.request.get(live_server.url("/api/v1/auth/me")).status == 401


NEXT_VARIANTS = [
    "/%5Cevil.example",
    "/%5C%5Cevil.example",
    "/%09/evil.example",
    "/%0D%0A/evil.example",
    "//evil.example",
    "https://evil.example",
]


def test_log_in_never_leaves_the_origin(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    for raw in NEXT_VARIANTS:
        page.goto(live_server.url(f"/login?next={raw}"))
        expect(page).to_have_url(live_server.url("/login"))  # the server drops the bad next
        page.wait_for_load_state("networkidle")
    # and the page's own check, as the browser resolves each one
    decoded = [unquote(raw) for raw in NEXT_VARIANTS] + ["/\\\\evil.example", "/\t/evil"]
    landed = page.evaluate(
        "async (raws) => { const m = await import('/static/js/login.js');"
        " return raws.map((r) => m.safeNext(r)); }",
        decoded,
    )
    assert landed == ["/map"] * len(decoded)
    ok = page.evaluate(
        "async () => (await import('/static/js/login.js')).safeNext('/runs/3?x=1#top')"
    )
    assert ok == "/runs/3?x=1#top"
    page.get_by_label("User name").fill(seeded.users["operator"])
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Log in").click()
    expect(page).to_have_url(live_server.url("/map"))
