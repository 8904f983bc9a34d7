"""The public map (/public) and the feed's HTML pages in Chromium, anonymous, at a desktop
and a phone width: it draws the feed's road conditions, lists the untreated spot, names
no truck, and has no console error or failed request.

With FRICTIONMAP_SCREENSHOT_DIR set it saves the screenshots of docs/ogc.md.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page

from server.settings import Settings
from tests.browser.conftest import LiveServer, open_guarded_page, run_live_server
from tests.browser.seed import Seeded, seed, seed_route
from tests.postgis import PostgisServer, fresh_database

pytestmark = pytest.mark.browser

WIDTHS = {"desktop": (1920, 1080), "phone": (390, 844)}


@pytest.fixture(scope="module")
def public_server(
    postgis_server: PostgisServer, template_db: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[LiveServer, Seeded]]:
    """A server with the public feed on, 10 min delay (the seeded runs are 20 min old)."""
    for url in fresh_database(postgis_server, template_db):
        settings = Settings(
            database_url=url,
            data_dir=tmp_path_factory.mktemp("public-data"),
            secret_key="public-test-secret",
            tile_url="",
            public_feed=True,
            public_feed_delay_s=600,
        )
        for server in run_live_server(settings):
            seeded = seed(url, server.base_url)
            seed_route(server.base_url, seeded)
            yield server, seeded


def _shot(page: Page, name: str) -> None:
    folder = os.environ.get("FRICTIONMAP_SCREENSHOT_DIR")
    if folder:
        page.screenshot(path=os.path.join(folder, f"{name}.png"))


@pytest.mark.parametrize("size", list(WIDTHS))
def test_public_map_draws_the_feed_without_log_in(
    browser: Browser, public_server: tuple[LiveServer, Seeded], size: str
) -> None:
    server, seeded = public_server
    width, height = WIDTHS[size]
    page, guard = open_guarded_page(browser, server, viewport={"width": width, "height": height})
    feed_requests: list[str] = []
    page.on("request", lambda r: feed_requests.append(r.url))
    try:
        page.goto(server.url("/public"))
        page.wait_for_function(
            "() => Number(document.getElementById('map').dataset.roads || 0) > 0", timeout=20_000
        )
        roads = int(page.locator("#map").get_attribute("data-roads") or 0)
        assert roads > 0
        assert page.locator(".leaflet-overlay-pane path, .leaflet-overlay-pane canvas").count()
        legend = page.locator("#legend li").all_inner_texts()
        assert [t.split(" ")[0] for t in legend] == ["good", "reduced", "slippery", "ice"]
        spots = page.locator("#spots li button")
        assert spots.count() == 1 and "untreated" in spots.first.inner_text()
        assert re.search(r", \d+ ft, untreated", spots.first.inner_text())  # US units default
        assert re.fullmatch(
            r"\d+ (ft|mi)", page.locator(".leaflet-control-scale-line").inner_text()
        )
        text = page.locator("body").inner_text()
        for name in seeded.truck_names:
            assert name not in text and name not in page.content()
        data = [u for u in feed_requests if "/api/" in u or "/ogc/" in u]
        assert data and all("/ogc/" in u for u in data), data  # only the feed
        box = page.locator("#map").bounding_box()
        assert box and box["width"] <= width and box["height"] > 200
        assert page.evaluate("document.documentElement.scrollWidth") <= width
        spots.first.click()  # zooms to the spot; no errors
        page.wait_for_timeout(300)
        _shot(page, f"ogc-public-map-{size}")
        guard.check()
    finally:
        page.context.close()


@pytest.mark.parametrize("size", list(WIDTHS))
def test_feed_html_pages_render_without_errors(
    browser: Browser, public_server: tuple[LiveServer, Seeded], size: str
) -> None:
    server, _ = public_server
    width, height = WIDTHS[size]
    page, guard = open_guarded_page(browser, server, viewport={"width": width, "height": height})
    try:
        page.goto(server.url("/ogc/collections"))  # a browser's Accept gets HTML
        assert page.locator("h1").inner_text() == "Collections"
        assert page.locator("table.ogc-table tbody tr").count() == 3
        if size == "desktop":
            _shot(page, "ogc-collections")
        page.get_by_role("link", name="items").first.click()
        page.wait_for_url("**/road_conditions/items**")
        rows = page.locator("table.ogc-table tbody tr")
        assert rows.count() > 0
        assert "ice" in page.locator("table.ogc-table").inner_text()
        if size == "desktop":
            _shot(page, "ogc-road-conditions-items")
        # wide tables scroll in their box; the page itself never scrolls sideways
        assert page.evaluate("document.documentElement.scrollWidth") <= width
        page.locator("table.ogc-table tbody tr a").first.click()
        assert "mu_class" in page.locator("dl.ogc-facts").inner_text()
        guard.check()
    finally:
        page.context.close()
