"""The supervisor map's time window (refused in the form, never stale numbers), truck
markers and list, and the phone layout (issue 13), in Debian's Chromium."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, Route, expect

from tests.browser.conftest import LiveServer, log_in
from tests.browser.seed import Seeded

pytestmark = pytest.mark.browser


def _open(page: Page, server: LiveServer, seeded: Seeded, width: int, height: int) -> None:
    page.set_viewport_size({"width": width, "height": height})
    log_in(page, server, seeded.users["supervisor"])
    page.goto(server.url("/map?window=day"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")


def test_a_reversed_or_empty_storm_is_refused_in_the_form(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open(page, live_server, seeded_with_route, 1440, 900)
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("1")
    loads = page.locator("body").get_attribute("data-loads")
    page.get_by_label("Show data from").select_option("storm")
    page.get_by_label("Storm from").fill("2026-01-05T10:00")
    page.get_by_label("to", exact=True).fill("2026-01-05T08:00")
    page.get_by_role("button", name="Show this storm").click()
    error = page.get_by_role("alert")
    expect(error).to_have_text("The storm must end after it starts.")
    page.get_by_label("Storm from").fill("")
    page.get_by_role("button", name="Show this storm").click()
    expect(error).to_have_text("Give the storm's start and its end.")
    # nothing was asked of the server (the guard fails the test on any 422), nothing changed
    assert page.locator("body").get_attribute("data-loads") == loads
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("1")
    page.get_by_label("Storm from").fill("2026-01-05T06:00")
    page.get_by_role("button", name="Show this storm").click()
    expect(error).to_be_hidden()
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("0")


def test_a_new_window_never_shows_the_old_windows_numbers(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open(page, live_server, seeded_with_route, 1440, 900)
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("1")
    held: list[Route] = []
    page.route("**/api/v1/maps/figures*", lambda route: held.append(route))
    page.get_by_label("Show data from").select_option("hour")
    page.wait_for_function("document.querySelector('#window-text').textContent.length > 0")
    page.wait_for_timeout(300)
    assert held, "the figures of the new window were not asked for"
    # while the new window's figures are on their way, the old ones are gone
    for fig in ("km_driven", "km_below", "treated_share", "untreated_spots"):
        expect(page.locator(f'[data-fig="{fig}"]')).to_have_text("…")
    expect(page.locator("#spots")).to_have_text("Loading…")
    for route in held:
        route.continue_()
    page.unroute("**/api/v1/maps/figures*")
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("1")


@pytest.mark.parametrize(("width", "height"), [(1920, 1080), (1440, 900), (768, 1024)])
def test_trucks_are_labelled_with_speed_route_and_liveness(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded, width: int, height: int
) -> None:
    _open(page, live_server, seeded_with_route, width, height)
    labels = page.locator(".leaflet-marker-pane .truck-label")
    expect(labels).to_have_count(2)
    assert sorted(labels.all_inner_texts()) == sorted(seeded_with_route.truck_names)
    item = page.locator("#trucks li", has_text="Plow 12")
    expect(item).to_contain_text("mph")  # 10 m/s: 22 mph
    expect(item).to_contain_text("22 mph")
    # liveness is the truck's report age in real time (online within 2 min, stale within
    # 15): the seed's age depends on the suite's order, so the page is held to the API's
    (truck,) = [
        t
        for t in page.request.get(live_server.url("/api/v1/trucks")).json()
        if t["name"] == "Plow 12"
    ]
    age_s = truck["state"]["last_report_age_s"]
    expect(item.locator(".live")).to_have_text(
        "online" if age_s <= 110 else "stale" if 130 <= age_s <= 890 else re.compile(".*")
    )
    expect(item).to_contain_text("applicator")
    # the truck the route was made for lists a route (an assignment, not the truck's own
    # route_id; other browser tests assign it more routes, so not by name)
    assigned = page.locator("#trucks li", has_text=seeded_with_route.truck_names[0])
    expect(assigned).not_to_contain_text("no route")
    scale = page.locator(".leaflet-control-scale-line")
    expect(scale).to_have_count(1)  # the scale bar speaks the page's units too
    expect(scale).to_have_text(re.compile(r"^\d+ (ft|mi)$"))


def test_phone_header_and_log_out_fit(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open(page, live_server, seeded_with_route, 390, 844)
    header = page.locator("header.app-header")
    assert header.evaluate("e => e.scrollWidth <= e.clientWidth")
    out = page.get_by_role("button", name="Log out").bounding_box()
    assert out is not None and out["x"] >= 0 and out["x"] + out["width"] <= 390
    assert page.evaluate("document.documentElement.scrollWidth") <= 390
    box = page.locator("#map").bounding_box()
    assert box is not None and box["height"] >= 300 and box["width"] >= 380
    # the legend starts folded so that it does not cover the map; a tap opens it
    legend = page.locator(".legend")
    folded = legend.bounding_box()
    assert folded is not None and folded["height"] * folded["width"] < 0.1 * box["height"] * 380
    expect(legend.locator("[data-class=ice]")).to_be_hidden()
    legend.get_by_text("Road friction μ").click()
    expect(legend.locator("[data-class=ice]")).to_be_visible()
