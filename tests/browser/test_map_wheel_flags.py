"""The supervisor map shows the wheels cross-calibration flags (issue 18), in Chromium.

A server of its own (its database holds four trucks that drove one route, one of them
with a wheel reading 0.08 high), so the other map tests' fleets stay as they are.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime, timedelta

import httpx
import pytest
from playwright.sync_api import Browser, expect

from server.db import make_engine, make_session_factory
from server.models import Role
from server.services import map_refresh
from server.services.alerts.worker import AlertWorker
from server.settings import Settings
from tests.browser.conftest import LiveServer, log_in, open_guarded_page, run_live_server
from tests.postgis import PostgisServer, fresh_database
from tests.server.calibration_fleet import Wheel, drive_round
from tests.server.fleet import PASSWORD, Accounts
from tests.server.map_seed import route_line

pytestmark = pytest.mark.browser

START = datetime.now(UTC).replace(minute=0, second=0, microsecond=0) - timedelta(hours=8)
WHEELS = [Wheel("plow-a"), Wheel("plow-b"), Wheel("plow-c"), Wheel("plow-d", bias_mu=0.08)]


@pytest.fixture(scope="module")
def calibrated_server(
    postgis_server: PostgisServer, template_db: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[LiveServer, dict[str, int]]]:
    for url in fresh_database(postgis_server, template_db):
        settings = Settings(
            database_url=url,
            data_dir=tmp_path_factory.mktemp("wheel-flags"),
            secret_key="wheel-flags-secret",
            tile_url="",
            alert_interval_s=0,  # no wall-clock worker: the fixture steps one below
        )
        engine = make_engine(url, pool_size=2)
        with make_session_factory(engine)() as session:
            accounts = Accounts(session, settings.secret_key)
            accounts.user(Role.SUPERVISOR)
            headers = {w.name: accounts.headers(Role.TRUCK, w.name) for w in WHEELS}
            operator = accounts.headers(Role.OPERATOR)
            ids = dict(accounts.truck_ids)
        engine.dispose()
        for server in run_live_server(settings):
            with httpx.Client(base_url=server.base_url, timeout=60) as client:
                line = {"type": "LineString", "coordinates": route_line()}
                r = client.post(
                    "/api/v1/routes", json={"name": "shared", "geometry": line}, headers=operator
                )
                assert r.status_code == 201, r.text
                for k in range(3):
                    drive_round(client, headers, WHEELS, START + timedelta(hours=k), k)
            # the alert worker's hourly wheel check, stepped once on a driven clock
            engine = make_engine(url, pool_size=2)
            factory = make_session_factory(engine)
            with factory() as session:
                map_refresh.refresh_pending(session, settings.mu_threshold)
                session.commit()
            worker = AlertWorker(factory, settings, clock=lambda: START + timedelta(hours=4))
            assert worker.run_once()[0] == 1
            worker.stop()
            engine.dispose()
            yield server, ids


def test_the_flagged_wheel_is_marked_on_the_map_and_listed(
    browser: Browser, calibrated_server: tuple[LiveServer, dict[str, int]]
) -> None:
    server, ids = calibrated_server
    page, guard = open_guarded_page(browser, server)
    try:
        log_in(page, server, "supervisor-user", PASSWORD)
        page.goto(server.url("/map?window=day"))
        expect(page.locator("body")).to_have_attribute("data-wheel-flags", "1", timeout=30_000)
        panel = page.get_by_role("list", name="Wheels flagged")
        expect(panel.locator("li")).to_have_count(1)
        expect(panel.locator("li")).to_contain_text("plow-d")
        expect(panel.locator("li")).to_contain_text("bias +0.08")
        expect(page.locator("#wheel-flags-none")).to_be_hidden()
        # the truck list entry and the marker of plow-d, and only of plow-d
        entry = page.locator(f'#trucks button[data-truck="{ids["plow-d"]}"]')
        expect(entry.locator(".wheel-flag")).to_contain_text("wheel flagged")
        expect(page.locator("#trucks .wheel-flag")).to_have_count(1)
        expect(page.locator('.truck-icon.wheel-flagged[title="plow-d"]')).to_have_count(1)
        expect(page.locator(".truck-icon.wheel-flagged")).to_have_count(1)
        # the worker's alert is on the map too, where the supervisor looks
        alerts = page.get_by_role("list", name="Recent alerts")
        wheel = alerts.locator('li[data-kind="wheel_flagged"]')
        expect(wheel).to_have_count(1)
        expect(wheel).to_contain_text("Wheel flagged")
        expect(wheel).to_contain_text("plow-d")
        expect(alerts.locator("li")).to_have_count(5)  # the newest five, of every kind
        expect(page.locator("#alerts-none")).to_be_hidden()
        guard.check()
    finally:
        page.context.close()
