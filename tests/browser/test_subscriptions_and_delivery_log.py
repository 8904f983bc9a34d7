"""The alerts page in Chromium: an admin reads the delivery log (a failing receiver's
retry, then its delivery), adds and deletes a webhook; a supervisor subscribes by route.

(Named to run after the map tests: the first test to ask for ``seeded`` seeds the
session's trucks, and the map's truck list says "online" only for two minutes after.)"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import timedelta

import pytest
from playwright.sync_api import Page, expect
from sqlalchemy import create_engine, text
from sqlalchemy.orm import sessionmaker

from server.models import Role
from server.schemas.alerts import WebhookCreate
from server.schemas.users import UserCreate
from server.services import users as user_service
from server.services.alerts import admin
from server.services.alerts.triggers import alert_wheel_flagged
from server.services.alerts.worker import AlertWorker
from tests.browser.conftest import LiveServer, NetworkGuard, log_in
from tests.browser.seed import PASSWORD, Seeded
from tests.server.alert_receivers import Clock, WebhookReceiver, run_webhook_receiver

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def admin_name(live_server: LiveServer, seeded: Seeded) -> str:
    """The seed has no admin: make one for these tests."""
    engine = create_engine(live_server.database_url)
    with sessionmaker(engine)() as s:
        user_service.create_user(
            s, UserCreate(username="alerts-admin", password=PASSWORD, role=Role.ADMIN)
        )
    engine.dispose()
    return "alerts-admin"


@pytest.fixture()
def receiver() -> Iterator[WebhookReceiver]:
    yield from run_webhook_receiver()


def test_admin_reads_the_delivery_log(
    page: Page,
    live_server: LiveServer,
    seeded: Seeded,
    receiver: WebhookReceiver,
    admin_name: str,
) -> None:
    engine = create_engine(live_server.database_url)
    factory = sessionmaker(engine)
    settings = live_server.settings.model_copy(update={"webhook_allow_private": True})
    try:
        with factory() as s:
            hook = admin.create_webhook(
                s, WebhookCreate(url=receiver.url, description="dispatch desk"), "admin", True
            )
            truck_id = seeded.truck_ids[0]
            now = s.execute(text("SELECT now()")).scalar_one()
            assert alert_wheel_flagged(s, truck_id, {"bias": 0.08, "pairs": 40}, at=now)
            s.commit()
        receiver.script = [503]
        clock = Clock(now)
        worker = AlertWorker(factory, settings, clock=clock)
        worker.run_once()  # the receiver fails the first try

        log_in(page, live_server, admin_name)
        page.goto(live_server.url("/alerts"))
        expect(page.locator("body")).to_have_attribute("data-ready", "true")
        row = page.locator("#log-body tr", has_text="wheel flagged")
        expect(row).to_have_attribute("data-status", "pending")
        expect(row.locator("td").nth(3)).to_have_text("1")
        expect(row.locator("td").nth(4)).to_have_text("HTTP 503 Service Unavailable")
        expect(row.locator("td").nth(5)).not_to_have_text("–")  # a retry is scheduled
        expect(page.locator("#hooks-body")).to_contain_text("dispatch desk")

        clock.now = now + timedelta(seconds=settings.alert_retry_base_s)
        worker.run_once()  # the retry is due: delivered
        worker.stop()
        page.get_by_role("button", name="Refresh").click()
        expect(row).to_have_attribute("data-status", "delivered")
        expect(row.locator("td").nth(3)).to_have_text("2")
        expect(row.locator("td").nth(4)).to_have_text("–")
        assert [r.answered for r in receiver.received] == [503, 200]
    finally:
        with factory() as s:
            admin.delete_webhook(s, hook.id)
        engine.dispose()


def test_admin_adds_and_deletes_a_webhook(
    page: Page, live_server: LiveServer, admin_name: str, guard: NetworkGuard
) -> None:
    guard.allow(422, r"^/api/v1/alerts/webhooks$")
    log_in(page, live_server, admin_name)
    page.goto(live_server.url("/alerts"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    page.get_by_label("URL").fill("http://127.0.0.1:9/hook")
    page.get_by_role("button", name="Add webhook").click()
    expect(page.locator("#alerts-status")).to_contain_text("not a public address")

    page.get_by_label("URL").fill("https://93.184.215.14/hook")  # a public address literal
    page.get_by_label("Description").fill("county dispatch")
    page.get_by_role("button", name="Add webhook").click()
    expect(page.locator("#hook-secret")).to_contain_text("whsec_")
    page.get_by_role("button", name="Delete webhook https://93.184.215.14/hook").click()
    expect(page.locator("#alerts-status")).to_have_text("Webhook deleted.")
    expect(page.locator("#hooks-body")).not_to_contain_text("93.184.215.14")


def test_supervisor_subscribes_to_a_route(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    log_in(page, live_server, seeded_with_route.users["supervisor"])
    page.goto(live_server.url("/alerts"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    expect(page.get_by_role("heading", name="Delivery log")).to_be_hidden()  # admin only
    page.get_by_role("textbox", name="E-mail").fill("night@county.test")
    page.get_by_role("button", name="Subscribe").click()
    expect(page.locator("#subs-body")).to_contain_text("night@county.test")
    page.locator("#subs-body [data-unsubscribe]").first.click()
    expect(page.locator("#subs-body")).to_contain_text("No subscriptions yet.")
