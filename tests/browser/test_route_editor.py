"""The operator's route editor: a route from a run, auto curves, stop sign and bridge, save,
reload, publish; and a supervisor who cannot save."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard, log_in, screenshot
from tests.browser.seed import Seeded

pytestmark = pytest.mark.browser


def _route_point_px(page: Page, along_m: float) -> tuple[float, float]:
    """Page coordinates of the point ``along_m`` metres along the open route."""
    x, y = page.evaluate(
        """(m) => { const e = fmEditor; const ll = e.state.route.line.pointAt(m);
                    const p = e.map.latLngToContainerPoint(ll); return [p.x, p.y]; }""",
        along_m,
    )
    box = page.locator("#map").bounding_box()
    assert box is not None
    return box["x"] + x, box["y"] + y


def _rows(page: Page, kind: str):  # type: ignore[no-untyped-def]
    return page.locator(f'#segments tbody tr[data-kind="{kind}"]')


def test_operator_builds_a_route_from_a_run_and_publishes_it(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url("/editor"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")

    page.get_by_text("New route…").click()
    page.get_by_label("From a recorded run").select_option(str(seeded.run_ids[0]))
    expect(page.locator("path.run-preview")).to_have_count(1)  # the run's track appears
    page.get_by_label("Name").fill("County Road 12 test")
    page.get_by_role("button", name="Create route from this run").click()
    expect(page.get_by_role("status")).to_contain_text("automatic segment")

    # the 150 m arc of the seeded run is found as an automatic curve segment
    curves = _rows(page, "curve")
    expect(curves).to_have_count(1)
    expect(curves.first).to_have_attribute("data-source", "auto")

    # the route goes to the truck that drove it; publishing gives its package a version
    page.get_by_label("Plow 12").check()
    expect(page.get_by_role("status")).to_contain_text("assigned to 1 truck")
    page.get_by_role("button", name="Publish to trucks").click()
    expect(page.get_by_role("status")).to_contain_text("Published to trucks")
    first_version = int(page.locator("body").get_attribute("data-package-version") or "0")
    assert first_version >= 1

    # a stop sign by a click at 100 m, a bridge by a drag from 420 m to 520 m
    page.get_by_role("button", name="Stop sign").click()
    page.mouse.click(*_route_point_px(page, 100))
    expect(_rows(page, "stop_sign")).to_have_count(1)
    page.get_by_role("button", name="Bridge").click()
    x0, y0 = _route_point_px(page, 420)
    x1, y1 = _route_point_px(page, 520)
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x1, y1, steps=8)
    page.mouse.up()
    bridge = _rows(page, "bridge")
    expect(bridge).to_have_count(1)
    ft = 0.3048  # the pages show US customary units by default
    start_m, end_m = (float(v) * ft for v in bridge.locator("td").nth(1).inner_text().split("–"))
    assert 410 <= start_m <= 430 and 510 <= end_m <= 530

    page.get_by_role("button", name="Save").click()
    expect(page.get_by_role("status")).to_have_text("Saved 2 changes.")

    page.reload()
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    expect(_rows(page, "stop_sign")).to_have_count(1)
    expect(_rows(page, "bridge")).to_have_count(1)
    expect(_rows(page, "curve")).to_have_count(1)
    expect(_rows(page, "stop_sign").first).to_have_attribute("data-id", re.compile(r"^\d+$"))

    # publishing the edited route gives the truck's package a new version
    page.get_by_role("button", name="Publish to trucks").click()
    expect(page.get_by_role("status")).to_contain_text("Published to trucks")
    assert int(page.locator("body").get_attribute("data-package-version") or "0") > first_version
    bridge.get_by_role("button", name=re.compile("^Adjust")).click()  # its handles show
    expect(page.locator(".seg-handle")).to_have_count(2)
    page.wait_for_timeout(600)  # the zoom to the segment has ended
    page.evaluate(
        "void fmEditor.map.fitBounds(fmEditor.state.route.line.latlngs, {animate: false})"
    )
    screenshot(page, "route-editor")


def test_supervisor_cannot_save_an_edit(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded, guard: NetworkGuard
) -> None:
    route_id = seeded_with_route.route_id
    log_in(page, live_server, seeded_with_route.users["supervisor"])
    page.goto(live_server.url(f"/editor?route={route_id}"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    expect(page.get_by_role("note")).to_contain_text("you can look at routes")
    expect(page.get_by_role("button", name="Save")).to_be_disabled()
    expect(page.get_by_role("button", name="Stop sign")).to_be_disabled()
    checkbox = page.locator("#segments input.seg-enabled").first
    expect(checkbox).to_be_checked()
    expect(checkbox).to_be_disabled()

    # even with the page's controls forced open, the server refuses, and the page says so
    guard.allow(403, rf"^/api/v1/routes/{route_id}/segments/\d+$")
    page.evaluate(
        """() => document.querySelectorAll('#save, .seg-enabled')
                   .forEach(e => { e.disabled = false; })"""
    )
    checkbox.uncheck()
    page.get_by_role("button", name="Save").click()
    expect(page.get_by_role("status")).to_contain_text("not allowed to do this")
    expect(page.get_by_role("status")).to_contain_text("supervisor")
    expect(page.locator("#dirty")).to_have_text("Unsaved changes.")  # the edit stays on the page
    # the server kept the segment as it was
    fresh = page.context.new_page()
    fresh.goto(live_server.url(f"/editor?route={route_id}"))
    expect(fresh.locator("body")).to_have_attribute("data-ready", "true")
    expect(fresh.locator("#segments input.seg-enabled").first).to_be_checked()


def test_operator_draws_a_route_then_adjusts_and_removes_a_segment(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url("/editor"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    page.get_by_text("New route…").click()
    page.get_by_label("Name").fill("Drawn by hand")
    page.get_by_role("button", name="Draw the route on the map").click()
    box = page.locator("#map").bounding_box()
    assert box is not None
    for fx, fy in ((0.2, 0.5), (0.5, 0.5), (0.8, 0.45)):
        page.mouse.click(box["x"] + fx * box["width"], box["y"] + fy * box["height"])
    page.get_by_role("button", name="Finish drawing and create").click()
    expect(page.get_by_role("status")).to_have_text("Route “Drawn by hand” created.")
    expect(page.locator("#segments tbody tr[data-kind]")).to_have_count(0)  # no auto segments

    page.get_by_role("button", name="Custom").click()
    length = page.evaluate("fmEditor.state.route.line.length_m")
    page.mouse.click(*_route_point_px(page, length / 2))
    custom = _rows(page, "custom")
    expect(custom).to_have_count(1)
    page.get_by_label("from", exact=True).fill("10")
    page.get_by_label("from", exact=True).press("Tab")
    page.get_by_label("to", exact=True).fill("60")
    page.get_by_label("to", exact=True).press("Tab")
    expect(custom.locator("td").nth(1)).to_have_text("10–60")  # feet, as typed
    page.get_by_role("button", name="Save").click()
    expect(page.get_by_role("status")).to_have_text("Saved 1 change.")
    page.reload()
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    expect(_rows(page, "custom").locator("td").nth(1)).to_have_text("10–60")

    _rows(page, "custom").get_by_role("button", name=re.compile("^Remove")).click()
    expect(page.locator("#dirty")).to_have_text("Unsaved changes.")
    page.get_by_role("button", name="Save").click()
    expect(page.get_by_role("status")).to_have_text("Saved 1 change.")
    page.reload()
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    expect(_rows(page, "custom")).to_have_count(0)
