"""The supervisor map's "where material landed" layer, slippery spots grouped by place with
their passes, a supervisor's acknowledgement, and piece tooltips that agree with the list."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, log_in, screenshot
from tests.browser.seed import Seeded

pytestmark = pytest.mark.browser

SIZES = [(1920, 1080), (1440, 900), (768, 1024), (390, 844)]


def _open_map(page: Page, server: LiveServer, seeded: Seeded, width: int, height: int) -> None:
    page.set_viewport_size({"width": width, "height": height})
    log_in(page, server, seeded.users["supervisor"])
    page.goto(server.url("/map?window=day"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")


@pytest.mark.parametrize(("width", "height"), SIZES)
def test_treated_layer_and_places_with_their_passes(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded, width: int, height: int
) -> None:
    _open_map(page, live_server, seeded_with_route, width, height)
    # the seeded run treated its second icy stretch: material landed there, drawn
    assert page.evaluate("fm.summary().treated") >= 1
    treated = page.evaluate(
        "fetch('/api/v1/maps/treated?since=' + fm.state.range.since.toISOString())"
        ".then(r => r.json())"
    )
    lengths = [f["properties"]["length_m"] for f in treated["features"]]
    assert lengths and max(lengths) > 100  # the 100 m stretch and its 30 m margins
    # one open place, with its one pass, in the list and the figure
    places = page.locator("#spots > li")
    expect(places).to_have_count(1)
    expect(places.first).to_have_class("place open")
    expect(places.first.locator("details.passes summary")).to_have_text("1 pass")
    expect(page.locator("#spots-count")).to_have_text("(1 open)")
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("1")
    # the list fits the panel: the Acknowledge button is not cut off
    side = page.locator(".side").bounding_box()
    ack = places.first.get_by_role("button", name="Acknowledge").bounding_box()
    assert side and ack and ack["x"] + ack["width"] <= side["x"] + side["width"] + 0.5


def test_piece_tooltips_agree_with_the_spot_list(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open_map(page, live_server, seeded_with_route, 1440, 900)
    page.evaluate("void fm.map.setZoom(15, {animate: false})")
    page.wait_for_function("fm.summary().pieces >= 20")
    texts = page.evaluate("fm.pieceTexts()")
    icy = [t["text"] for t in texts if t["mu"] is not None and t["mu"] < 0.2]
    in_spot = [t for t in icy if "in slippery spot 1: not treated" in t]
    landed = [t for t in icy if t.endswith("material landed here")]
    assert in_spot and landed, icy
    assert len(in_spot) + len(landed) == len(icy)  # no icy piece claims more than the list


def test_a_supervisor_acknowledges_a_spot(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open_map(page, live_server, seeded_with_route, 1440, 900)
    place = page.locator("#spots > li").first
    place.get_by_label("Note for spot 1").fill("sent Plow 7 back")
    place.get_by_role("button", name="Acknowledge").click()
    expect(page.get_by_role("status")).to_have_text("Spot acknowledged.")
    expect(page.locator("#spots > li").first.locator(".acked")).to_contain_text(
        f"Acknowledged by {seeded_with_route.users['supervisor']}"
    )
    expect(page.locator("#spots > li").first.locator(".acked")).to_contain_text("sent Plow 7 back")
    page.locator("#spots > li").first.locator("details.passes summary").click()
    screenshot(page, "map-treated-and-places")
