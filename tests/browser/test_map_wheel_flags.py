"""The supervisor map shows the wheels cross-calibration flags (issue 18), in Chromium, and
an admin accepts (and withdraws) a flagged wheel's correction there.

A server of its own (its database holds four trucks that drove one route, one of them
with a wheel reading 0.08 high), so the other map tests' fleets stay as they are.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect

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


@dataclass(frozen=True)
class Calibrated:
    server: LiveServer
    ids: dict[str, int]
    """truck name → id"""
    admin: dict[str, str]
    """an admin's API headers, to ask the API what the page did"""


@pytest.fixture(scope="module")
def calibrated_server(
    postgis_server: PostgisServer, template_db: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Calibrated]:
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
            accounts.user(Role.ADMIN)
            admin = accounts.headers(Role.ADMIN)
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
            yield Calibrated(server, ids, admin)


def test_the_flagged_wheel_is_marked_on_the_map_and_listed(
    browser: Browser, calibrated_server: Calibrated
) -> None:
    server, ids = calibrated_server.server, calibrated_server.ids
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


SIZES = [(1366, 850), (800, 480)]
"""the dispatch desk, and the cab's 800 × 480 screen"""


def _open_map(browser: Browser, server: LiveServer, user: str, size: tuple[int, int]) -> Page:
    page, guard = open_guarded_page(browser, server, viewport={"width": size[0], "height": size[1]})
    page.guard = guard  # type: ignore[attr-defined]
    log_in(page, server, user, PASSWORD)
    page.goto(server.url("/map?window=day"))
    expect(page.locator("body")).to_have_attribute("data-wheel-flags", "1", timeout=30_000)
    return page


def _corrections(c: Calibrated) -> list[dict]:
    with httpx.Client(base_url=c.server.base_url, timeout=30) as client:
        r = client.get(
            "/api/v1/fleet/calibration/corrections",
            params={"truck_id": c.ids["plow-d"]},
            headers=c.admin,
        )
        assert r.status_code == 200, r.text
        return r.json()  # type: ignore[no-any-return]


def _shot(page: Page, name: str) -> None:
    folder = os.environ.get("FRICTIONMAP_SCREENSHOT_DIR")
    if folder:
        page.get_by_role("list", name="Wheels flagged").scroll_into_view_if_needed()
        page.screenshot(path=os.path.join(folder, f"{name}.png"))


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_an_admin_accepts_and_withdraws_a_correction_from_the_panel(
    browser: Browser, calibrated_server: Calibrated, size: tuple[int, int]
) -> None:
    c = calibrated_server
    before = len(_corrections(c))
    page = _open_map(browser, c.server, "admin-user", size)
    try:
        item = page.get_by_role("list", name="Wheels flagged").locator("li")
        expect(item).to_have_count(1)
        expect(item).to_contain_text("No correction accepted.")
        accept = item.get_by_role("button", name="Accept correction")
        expect(accept).to_be_visible()
        expect(item.get_by_role("button", name="Withdraw")).to_have_count(0)
        accept.scroll_into_view_if_needed()
        accept.click()

        expect(item).to_contain_text("Correction accepted: calibration id ")
        page.wait_for_function(
            "() => document.querySelector('#wheel-flags li').dataset.correction !== ''"
        )
        shown_id = item.get_attribute("data-correction")
        assert shown_id and "fleet-" in shown_id
        expect(item).to_contain_text(f"calibration id {shown_id} ")
        expect(item.get_by_role("status")).to_have_text(
            f"Accepted: plow-d gets calibration id {shown_id}."
        )
        expect(item.get_by_role("button", name="Accept correction")).to_have_count(0)
        _shot(page, f"wheel-correction-accepted-{size[0]}x{size[1]}")
        # the API agrees: a new correction, the one shown, by the admin, not withdrawn
        history = _corrections(c)
        assert len(history) == before + 1
        newest = history[0]
        assert newest["calibration_id"] == shown_id
        assert newest["accepted_by"] == "admin-user" and newest["revoked_at"] is None
        assert newest["truck_id"] == c.ids["plow-d"]
        assert newest["offset_mu"] < -0.04  # undoes a wheel reading 0.08 high

        # withdrawn again (the other tests of this server see no correction)
        withdraw = item.get_by_role("button", name="Withdraw")
        withdraw.scroll_into_view_if_needed()
        withdraw.click()
        expect(item).to_contain_text("No correction accepted.")
        expect(item.get_by_role("status")).to_have_text("Withdrawn: plow-d drops the correction.")
        expect(item.get_by_role("button", name="Accept correction")).to_be_visible()
        assert _corrections(c)[0]["revoked_by"] == "admin-user"
        # nothing overflows sideways at either size
        assert page.evaluate("() => document.documentElement.scrollWidth <= window.innerWidth")
        page.guard.check()  # type: ignore[attr-defined]
    finally:
        page.context.close()


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_a_supervisor_sees_the_correction_but_no_button(
    browser: Browser, calibrated_server: Calibrated, size: tuple[int, int]
) -> None:
    page = _open_map(browser, calibrated_server.server, "supervisor-user", size)
    try:
        item = page.get_by_role("list", name="Wheels flagged").locator("li")
        expect(item).to_have_count(1)
        expect(item).to_contain_text("plow-d")
        expect(item).to_contain_text("No correction accepted.")
        expect(page.locator("#wheel-flags button")).to_have_count(0)
        page.guard.check()  # type: ignore[attr-defined]
    finally:
        page.context.close()
