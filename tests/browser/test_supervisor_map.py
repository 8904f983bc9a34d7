"""The supervisor's fleet friction map with seeded data: pieces by μ, trucks, an untreated spot."""

from __future__ import annotations

import math

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, log_in, screenshot
from tests.browser.seed import ICE_COLOR, Seeded, spot_centre

pytestmark = pytest.mark.browser


def _summary(page: Page) -> dict:
    return page.evaluate("window.fm.summary()")


def test_map_shows_pieces_trucks_and_the_untreated_spot(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    seeded = seeded_with_route
    log_in(page, live_server, seeded.users["supervisor"])
    page.goto(live_server.url("/map?window=day"))  # the seeded runs are 20 min old
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    expect(page.get_by_label("Show data from")).to_have_value("day")

    summary = _summary(page)
    # road pieces of the seeded route, coloured by μ: dry ones and icy ones
    assert summary["pieces"] >= 20
    assert ICE_COLOR in summary["piece_colors"]
    assert "#1a9850" in summary["piece_colors"]
    # both trucks at their last position, with the applicator state
    expect(page.locator(".leaflet-marker-pane .truck-icon")).to_have_count(2)
    expect(page.locator("#trucks li")).to_have_count(2)
    # one untreated spot, in the list with its length and truck
    spots = page.locator("#spots li")
    expect(spots).to_have_count(1)
    expect(spots.first).to_contain_text("Plow 12")
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("1")
    # treatment segments (the auto curve of the route) are drawn
    assert summary["segments"] >= 1

    screenshot(page, "supervisor-map")

    zoom_before = page.evaluate("fm.map.getZoom()")
    spots.first.locator("button.item").click()
    expect(page.locator("body")).to_have_attribute("data-zoomed-spot", "0")
    page.wait_for_function("() => !fm.map._animatingZoom")
    lat, lon = spot_centre(seeded)
    centre = page.evaluate("(() => { const c = fm.map.getCenter(); return [c.lat, c.lng]; })()")
    assert page.evaluate("fm.map.getZoom()") > zoom_before
    # the map is centred on the spot (within 30 m)
    dy = (centre[0] - lat) * 111_200
    dx = (centre[1] - lon) * 111_200 * math.cos(math.radians(lat))
    assert math.hypot(dx, dy) < 30
