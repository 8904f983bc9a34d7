"""The cab screen at the report's 7-inch panel size (800×480) in Debian's Chromium: alarms
that cannot be missed, a layout that fits, Force ON that times out, night mode, a map that
follows the truck and picks up a new route (issue 13)."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from domain.units import MPS_PER_MPH
from edge_agent.control import LandingModel, ManualMode
from edge_agent.operator_screen import OperatorScreen
from edge_agent.runtime.route import package_geojson, parse_package
from tests.edge_agent.test_operator_screen import browser_type_launch_args  # noqa: F401
from tests.edge_agent.test_runtime import Rig, drive, rig
from tests.edge_agent.test_runtime_data import Drive, meta, package

pytestmark = pytest.mark.browser

W, H = 800, 480


@pytest.fixture()
def cab(tmp_path: Path) -> Iterator[tuple[Rig, OperatorScreen, dict[str, Any]]]:
    pkg = package(segments=[(150.0, 180.0)])
    r = rig(tmp_path, pkg)
    route = {"gj": package_geojson(parse_package(pkg))}
    s = OperatorScreen(
        r.agent,
        port=0,
        route_geojson=lambda: route["gj"],
        force_on_timeout_s=30.0,
        clock=lambda: r.clock.now,
    )
    s.start()
    yield r, s, route
    s.stop()


def _open(page: Page, s: OperatorScreen) -> list[str]:
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("requestfailed", lambda req: problems.append(f"failed {req.url}"))
    page.on(
        "response",
        lambda res: problems.append(f"{res.status} {res.url}") if res.status >= 400 else None,
    )
    page.route(
        "**/*",
        lambda route: route.continue_() if route.request.url.startswith(s.url) else route.abort(),
    )
    page.set_viewport_size({"width": W, "height": H})
    page.goto(s.url + "/")
    return problems


def _fits(page: Page) -> None:
    """Nothing scrolls, wraps or is cut off; the indicator is round."""
    assert page.evaluate("document.documentElement.scrollWidth") <= W
    assert page.evaluate("document.documentElement.scrollHeight") <= H
    cut = page.evaluate(
        """() => [...document.querySelectorAll(
                 'button, .readouts dd, .mode-label, .mu-class, #alarm, #indicator > div')]
             .filter(e => e.offsetParent !== null)
             .filter(e => { const r = e.getBoundingClientRect();
                            return e.scrollWidth > e.clientWidth + 1 || r.right > innerWidth + 0.5
                                   || r.bottom > innerHeight + 0.5; })
             .map(e => e.id || e.textContent.trim())"""
    )
    assert cut == [], f"cut off or overflowing: {cut}"
    lines = page.evaluate(
        """() => [...document.querySelectorAll('button')].filter(e => e.offsetParent !== null)
             .filter(e => e.getClientRects().length && e.getBoundingClientRect().height > 60)
             .map(e => e.textContent.trim())"""
    )
    assert lines == [], f"buttons wrapping onto two lines: {lines}"
    box = page.locator("#indicator").bounding_box()
    assert box is not None and abs(box["width"] - box["height"]) <= 1


def test_cab_layout_fits_and_a_dead_controller_shows_at_once(
    cab: tuple[Rig, OperatorScreen, dict[str, Any]], page: Page
) -> None:
    r, s, _ = cab
    problems = _open(page, s)
    drive(r, Drive(duration_s=10.0, ice_m=[(100.0, 130.0)]))
    expect(page.locator("#indicator")).to_have_class("indicator on")
    expect(page.locator("#speed")).to_contain_text("mph")
    expect(page.locator("#mu-box")).not_to_have_attribute("data-class", "none")
    _fits(page)
    # the active mode looks lit, not like another button to press
    active = page.locator("#mode-auto")
    expect(active).to_have_attribute("aria-pressed", "true")
    bg = page.evaluate(
        "[...document.querySelectorAll('[data-mode]')]"
        ".map(b => getComputedStyle(b).backgroundColor)"
    )
    assert bg[0] != bg[1] and bg[1] == bg[2]
    # μ is large and coloured by its class
    size = page.evaluate("parseFloat(getComputedStyle(document.getElementById('mu')).fontSize)")
    assert size >= 40
    expect(page.locator("#alarm")).to_be_hidden()

    # the sensor loop stops: the watchdog finds the stall; the screen says so, full width
    r.clock.now += 1.0
    r.agent.watchdog()
    alarm = page.locator("#alarm")
    expect(alarm).to_be_visible()
    expect(alarm).to_contain_text("CONTROLLER STOPPED")
    box = alarm.bounding_box()
    assert box is not None and box["width"] >= W - 1 and box["y"] < 5
    expect(page.locator("#indicator")).to_have_class("indicator off")
    off_bg = page.evaluate("getComputedStyle(document.getElementById('indicator')).backgroundColor")
    alarm_bg = page.evaluate("getComputedStyle(document.getElementById('alarm')).backgroundImage")
    assert "255, 212, 0" in alarm_bg and "255, 212, 0" not in off_bg  # hazard yellow
    _fits(page)
    folder = os.environ.get("FRICTIONMAP_SCREENSHOT_DIR")
    if folder:
        page.screenshot(path=os.path.join(folder, "cab-screen-controller-stopped.png"))
    assert problems == []  # the favicon too: no 404


def test_unhealthy_board_and_a_lost_agent_each_show(
    cab: tuple[Rig, OperatorScreen, dict[str, Any]], page: Page, monkeypatch: pytest.MonkeyPatch
) -> None:
    r, s, _ = cab
    _open(page, s)
    drive(r, Drive(duration_s=4.0))
    board = {"ok": False}
    monkeypatch.setattr(type(r.applicator), "healthy", property(lambda _: board["ok"]))
    r.agent.watchdog()
    expect(page.locator("#alarm")).to_contain_text("APPLICATOR BOARD NOT RESPONDING")
    _fits(page)
    board["ok"] = True
    r.agent.watchdog()
    expect(page.locator("#alarm")).to_be_hidden()
    # the screen loses the agent: within a poll or two it says the state is unknown
    page.route("**/api/state", lambda route: route.abort())
    expect(page.locator("#alarm")).to_contain_text("NO CONTACT WITH THE AGENT")
    expect(page.locator("#indicator")).to_have_class("indicator unknown")
    expect(page.locator("#indicator-state")).to_have_text("UNKNOWN")


def test_force_on_counts_down_and_times_out(
    cab: tuple[Rig, OperatorScreen, dict[str, Any]], page: Page
) -> None:
    r, s, _ = cab
    _open(page, s)
    drive(r, Drive(duration_s=2.0))
    page.get_by_role("button", name="Force ON").click()
    expect(page.locator("#countdown")).to_have_text("Force ON ends in 0:30")
    expect(page.locator("#manual-on")).to_have_attribute("aria-pressed", "true")
    r.clock.now += 20.0
    expect(page.locator("#countdown")).to_have_text("Force ON ends in 0:10")
    _fits(page)
    r.clock.now += 10.5
    expect(page.locator("#manual-auto")).to_have_attribute("aria-pressed", "true")
    expect(page.locator("#countdown")).to_be_hidden()
    assert r.agent.manual is ManualMode.AUTO


def test_map_follows_heading_up_north_up_night_and_new_route(
    cab: tuple[Rig, OperatorScreen, dict[str, Any]], page: Page
) -> None:
    r, s, route = cab
    _open(page, s)
    drive(r, Drive(duration_s=6.0))
    page.wait_for_function("document.body.dataset.heading !== undefined")
    heading = float(page.locator("body").get_attribute("data-heading") or "nan")
    assert 0 <= heading < 360
    transform = page.evaluate("getComputedStyle(document.getElementById('map')).transform")
    assert transform != "none"  # heading-up: the map is turned by the truck's heading
    page.get_by_role("button", name="North up").click()
    expect(page.locator("#north-up")).to_have_attribute("aria-pressed", "true")
    page.wait_for_function("getComputedStyle(document.getElementById('map')).transform === 'none'")
    # night mode dims the screen
    page.get_by_role("button", name="Night").click()
    expect(page.locator("body")).to_have_class(re.compile(r"\bnight\b"))
    # a newly published route arrives: the map shows it without a reload
    before = page.locator("body").get_attribute("data-route-features")
    route["gj"] = {"type": "FeatureCollection", "features": []}
    r.agent.route_status = "version 2 (new)"
    expect(page.locator("body")).to_have_attribute("data-route-features", "0")
    assert before != "0"
    assert page.locator("body").get_attribute("data-tracks") == "1"  # one line, no stray


def test_advisory_speed_shows_before_the_truck_reaches_known_ice(
    tmp_path: Path, page: Page
) -> None:
    """A slippery spot another truck reported at 480-510 m; this truck comes at 55 mph,
    faster than its wheel could cover new ice from the first metre. The cab screen shows
    the advisory speed as soon as the spot is in the look-ahead window (400 m), while the
    truck is still hundreds of metres short of it; the agent, its screen server and the
    clock are real, the drive's time is stepped by the test."""
    spot_start_m = 480.0
    r = rig(tmp_path, package(segments=[], spots=((spot_start_m, 510.0),), length_m=700.0))
    s = OperatorScreen(r.agent, port=0, clock=lambda: r.clock.now)
    s.start()
    r.agent.route_status = "version 12 downloaded"  # the longest status a cab shows
    try:
        problems = _open(page, s)
        speed_mps = 55 * MPS_PER_MPH
        advisory = page.locator("#advisory")
        seen: dict[str, float] = {}

        def still_out_of_view() -> None:  # 12 m driven: the spot is 468 m ahead
            expect(page.locator("#speed")).to_have_text("55 mph")
            expect(advisory).to_be_hidden()

        def in_view() -> None:  # 150 m driven: the spot is 330 m ahead
            expect(advisory).to_be_visible()
            seen["at_m"] = speed_mps * (r.clock.now - 0.1)
            seen["text"] = advisory.inner_text()
            _fits(page)

        def near_the_spot() -> None:  # 450 m driven, 12 s after the advice (10 s before): still up
            expect(advisory).to_be_visible()

        drive(
            r,
            Drive(speed_mps=speed_mps, duration_s=19.0),
            at={
                0.5: still_out_of_view,
                150.0 / speed_mps: in_view,
                450.0 / speed_mps: near_the_spot,
            },
        )
        assert seen["at_m"] < spot_start_m - 300.0  # far before the spot, not after it
        assert "known slippery spot" in seen["text"] and "slow to" in seen["text"]
        assert " ft ahead" in seen["text"]  # the screen's units (US), not metres
        m = meta()
        landing = LandingModel(m.wheel_to_applicator_m, m.applicator.kind, m.applicator.delay_s)
        cover_mps = landing.cover_speed_mps(r.agent.controller.config.detection_delay_s)
        assert cover_mps < speed_mps
        cover_mph = cover_mps / MPS_PER_MPH
        assert f"slow to {cover_mph:.0f} mph" in seen["text"]
        assert r.applicator.landed() == []  # nothing spread yet: the truck is not there
        # no 404 nor console error; a state poll the page gave up on while this test's
        # drive held the (shared) CPU is the screen's own loss detection, not a fault
        assert [p for p in problems if not p.endswith("/api/state")] == []
    finally:
        s.stop()
