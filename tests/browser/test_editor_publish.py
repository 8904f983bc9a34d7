"""The route editor's publish gate, unsaved-change guard, message placement, table fit and
point-mark icons (issue 13), in Debian's Chromium at the sizes operators use."""

from __future__ import annotations

import re

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, log_in, screenshot
from tests.browser.seed import Seeded
from tests.browser.test_route_editor import _route_point_px, _rows

pytestmark = pytest.mark.browser

SIZES = [(1920, 1080), (1440, 900), (768, 1024), (800, 480), (390, 844)]


def _new_route(
    page: Page, server: LiveServer, seeded: Seeded, name: str, marks: list[tuple[str, float, float]]
) -> int:
    """A route from the first run, driven by the first truck, with manual ``marks``."""
    r = page.request.post(
        server.url("/api/v1/routes/from-run"),
        data={"run_id": seeded.run_ids[0], "name": name, "truck_ids": [seeded.truck_ids[0]]},
    )
    assert r.status == 201, r.text()
    rid = int(r.json()["id"])
    for kind, a, b in marks:
        s = page.request.post(
            server.url(f"/api/v1/routes/{rid}/segments"),
            data={"kind": kind, "start_m": a, "end_m": b},
        )
        assert s.status == 201, s.text()
    return rid


def _truck_package(server: LiveServer, seeded: Seeded) -> dict:
    """The first truck's route package, fetched as the truck does (its own token)."""
    r = httpx.get(
        server.url("/api/v1/routes/packages/mine"),
        headers={"Authorization": f"Bearer {seeded.tokens[0]}"},
    )
    assert r.status_code == 200, r.text
    return r.json()


def _open(page: Page, server: LiveServer, route_id: int) -> None:
    page.goto(server.url(f"/editor?route={route_id}"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")


def test_saving_is_not_publishing_and_the_editor_says_what_differs(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    page.set_viewport_size({"width": 1440, "height": 900})
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url("/editor"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    rid = _new_route(page, live_server, seeded, "Publish gate", [])
    _open(page, live_server, rid)
    expect(page.locator("#published-info")).to_have_text(
        "Not published: trucks do not have this route."
    )
    assert not any(r["id"] == rid for r in _truck_package(live_server, seeded)["routes"])

    page.get_by_role("button", name="Publish to trucks").click()
    expect(page.get_by_role("status")).to_contain_text("route version 1")
    expect(page.locator("#published-info")).to_contain_text("Version 1, published")
    expect(page.locator("#published-info")).to_contain_text(f"by {seeded.users['operator']}")
    expect(page.locator("#fetched-info")).to_contain_text(
        f"Not yet fetched by {seeded.truck_names[0]}"
    )
    (route,) = [r for r in _truck_package(live_server, seeded)["routes"] if r["id"] == rid]
    assert route["version"] == 1 and route["published_by"] == seeded.users["operator"]
    _open(page, live_server, rid)  # the truck's request is recorded
    expect(page.locator("#fetched-info")).to_contain_text(f"Fetched by {seeded.truck_names[0]}")

    # a stop sign saved: unpublished changes, the truck's package unchanged
    page.get_by_role("button", name="Stop sign").click()
    page.mouse.click(*_route_point_px(page, 100))
    expect(_rows(page, "stop_sign")).to_have_count(1)
    page.locator(".side").evaluate("e => e.scrollTo(0, 0)")
    page.get_by_role("button", name="Save").click()
    status = page.get_by_role("status")
    expect(status).to_have_text("Saved 1 change.")
    # the message is in sight, right above the Save button the operator just pressed
    sbox, bbox = status.bounding_box(), page.locator("#save").bounding_box()
    assert sbox is not None and bbox is not None
    assert sbox["y"] >= 0 and sbox["y"] + sbox["height"] <= 900
    assert 0 <= bbox["y"] - (sbox["y"] + sbox["height"]) <= 80
    expect(page.locator("body")).to_have_attribute("data-unpublished", "true")
    expect(page.locator("#changes-count")).to_have_text("(1)")
    # 85-115 m along the route, in feet (the default US customary units)
    expect(page.locator("#changes li")).to_have_text(
        [re.compile(r"^Stop sign at (27\d|28\d)–(37\d|38\d) ft added\.$")]
    )
    (route,) = [r for r in _truck_package(live_server, seeded)["routes"] if r["id"] == rid]
    assert route["version"] == 1
    assert "stop_sign" not in [s["kind"] for s in route["segments"]]
    page.evaluate(
        "void fmEditor.map.fitBounds(fmEditor.state.route.line.latlngs, {animate: false})"
    )
    screenshot(page, "editor-unpublished-changes")

    page.get_by_role("button", name="Publish to trucks").click()
    expect(page.get_by_role("status")).to_contain_text("route version 2")
    expect(page.locator("#changes-box")).to_be_hidden()
    expect(page.locator("body")).to_have_attribute("data-unpublished", "false")
    (route,) = [r for r in _truck_package(live_server, seeded)["routes"] if r["id"] == rid]
    assert route["version"] == 2 and "stop_sign" in [s["kind"] for s in route["segments"]]


def test_opening_another_route_with_unsaved_marks_asks_first(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    page.set_viewport_size({"width": 1440, "height": 900})
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url("/editor"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    first = _new_route(page, live_server, seeded, "Unsaved guard A", [])
    second = _new_route(page, live_server, seeded, "Unsaved guard B", [])
    _open(page, live_server, first)
    page.get_by_role("button", name="Custom").click()
    page.mouse.click(*_route_point_px(page, 200))
    expect(_rows(page, "custom")).to_have_count(1)

    dialog = page.get_by_role("dialog")
    page.get_by_label("Open a route").select_option(str(second))
    expect(dialog).to_be_visible()
    expect(dialog).to_contain_text("“Unsaved guard A” has 1 unsaved change")
    dialog.get_by_role("button", name="Stay on this route").click()
    expect(dialog).to_be_hidden()
    expect(page.get_by_label("Open a route")).to_have_value(str(first))
    expect(_rows(page, "custom")).to_have_count(1)
    expect(page.locator("#dirty")).to_have_text("Unsaved changes.")

    page.get_by_label("Open a route").select_option(str(second))
    dialog.get_by_role("button", name="Save, then open").click()
    expect(page.locator("body")).to_have_attribute("data-route-id", str(second))
    saved = page.request.get(live_server.url(f"/api/v1/routes/{first}")).json()
    assert [s["kind"] for s in saved["segments"] if s["source"] == "manual"] == ["custom"]

    expect(page.get_by_role("button", name="Custom")).to_have_attribute("aria-pressed", "true")
    page.mouse.click(*_route_point_px(page, 300))
    expect(_rows(page, "custom")).to_have_count(1)
    page.get_by_label("Open a route").select_option(str(first))
    dialog.get_by_role("button", name="Discard them and open").click()
    expect(page.locator("body")).to_have_attribute("data-route-id", str(first))
    other = page.request.get(live_server.url(f"/api/v1/routes/{second}")).json()
    assert [s for s in other["segments"] if s["source"] == "manual"] == []


@pytest.mark.parametrize(("width", "height"), SIZES)
def test_segment_table_fits_and_point_marks_have_icons(
    page: Page, live_server: LiveServer, seeded: Seeded, width: int, height: int
) -> None:
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url("/editor"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    name = f"Marks {width}x{height}"
    marks = [("stop_sign", 90, 120), ("traffic_light", 400, 430), ("bridge", 700, 780)]
    rid = _new_route(page, live_server, seeded, name, [*marks, ("intersection", 1100, 1130)])
    page.set_viewport_size({"width": width, "height": height})
    _open(page, live_server, rid)
    side = page.locator(".side")
    assert side.evaluate("e => e.scrollWidth <= e.clientWidth"), "the panel scrolls sideways"
    sbox = side.bounding_box()
    assert sbox is not None
    removes = page.locator("#segments button.seg-delete")
    assert removes.count() >= 4
    for i in range(removes.count()):
        b = removes.nth(i).bounding_box()
        assert b is not None and b["width"] >= 40
        assert b["x"] >= sbox["x"] and b["x"] + b["width"] <= sbox["x"] + sbox["width"] + 0.5

    # whole-route zoom: each point mark has its own icon, all four different and visible
    page.evaluate(
        "void fmEditor.map.fitBounds(fmEditor.state.route.line.latlngs, {animate: false})"
    )
    mbox = page.locator("#map").bounding_box()
    assert mbox is not None
    shapes = set()
    for kind in ("stop_sign", "traffic_light", "bridge", "intersection"):
        icon = page.locator(f".mark-icon.mark-{kind}")
        expect(icon).to_have_count(1)
        b = icon.bounding_box()
        assert b is not None and b["width"] >= 24 and b["height"] >= 24
        assert mbox["x"] <= b["x"] and b["x"] + b["width"] <= mbox["x"] + mbox["width"]
        shapes.add(icon.inner_html())
    assert len(shapes) == 4
