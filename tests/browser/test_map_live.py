"""The supervisor map beyond the first view: live refresh, far zoom, sharing, tablet width."""

from __future__ import annotations

import json
import re
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import LiveServer, log_in
from tests.browser.seed import Seeded, upload_run

pytestmark = pytest.mark.browser


def _open_map(page: Page, server: LiveServer, seeded: Seeded, query: str = "") -> None:
    """The map over the last 24 hours (the seeded runs are 20 min old; a shift may be newer)."""
    log_in(page, server, seeded.users["supervisor"])
    page.goto(server.url("/map?window=day" + query))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")


def _truck_lon(page: Page, name: str) -> float:
    return float(page.evaluate(f"fm.state.trucks.find(t => t.name === {json.dumps(name)}).lon"))


def test_live_refresh_moves_a_truck_without_reloading(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    seeded = seeded_with_route
    _open_map(page, live_server, seeded, "&refresh_s=2")
    page.evaluate("window.__sameDocument = true")
    lon_before = _truck_lon(page, "Plow 7")
    # Plow 7 reports again, 200 m further east, on a new run
    start = datetime.now(UTC) - timedelta(seconds=30)
    lat = float(page.evaluate("fm.state.trucks.find(t => t.name === 'Plow 7').lat"))
    obs = [
        {
            "t": (start + timedelta(seconds=i)).isoformat(),
            "lat": lat,
            "lon": lon_before + 0.0026 * (i + 1) / 10,
            "mu": 0.7,
            "heading_deg": 90.0,
            "applicator_on": True,
            "applicator_reason": "manual",
        }
        for i in range(10)
    ]
    upload_run(live_server.base_url, seeded.tokens[1], "run-102", obs)
    page.wait_for_function(
        f"() => fm.state.trucks.find(t => t.name === 'Plow 7').lon > {lon_before + 0.002}",
        timeout=8000,
    )
    assert page.evaluate("window.__sameDocument") is True  # refreshed in place
    plow7 = page.locator("#trucks li", has_text="Plow 7")
    expect(plow7).to_contain_text("applicator on")
    expect(page.locator(".truck-icon .body.on")).to_have_count(1)


def test_far_zoom_draws_vector_tiles_instead_of_pieces(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open_map(page, live_server, seeded_with_route)
    assert page.evaluate("fm.summary().pieces") > 0
    assert page.evaluate("fm.summary().treated") >= 1  # close up: GeoJSON /maps/treated
    with page.expect_response(re.compile(r"/api/v1/maps/tiles/\d+/\d+/\d+\.mvt")) as tile:
        page.evaluate("void fm.map.setZoom(10, {animate: false})")
    assert tile.value.status == 200
    assert "layers=treated%2Cpieces" in tile.value.url
    page.wait_for_function("() => fm.summary().tiles && fm.summary().pieces === 0")
    # far out, where material landed comes in the tiles' treated layer and is drawn
    page.wait_for_function("() => fm.summary().treated_in_tiles >= 1")
    assert page.evaluate("fm.summary().treated") == 0  # no GeoJSON copy on top
    # readings 20 min old are drawn near full strength (the tiles give Unix seconds)
    assert page.evaluate("fm.state.tileDrawn.maxOpacity") > 0.85
    # the layer switch hides it in the tiles too: redrawn without it, then with it again
    switch = page.get_by_label("Where material landed")
    for on in (False, True):
        page.evaluate("fm.state.tileDrawn = {pieces: 0, treated: 0}")
        page.locator(".leaflet-control-layers").hover()
        switch.set_checked(on)
        page.wait_for_function("() => fm.state.tileDrawn.pieces > 0")  # the tiles redrawn
        drawn = page.evaluate("fm.summary().treated_in_tiles")
        assert (drawn >= 1) if on else (drawn == 0), (on, drawn)
    page.evaluate("void fm.map.setZoom(16, {animate: false})")
    page.wait_for_function("() => !fm.summary().tiles && fm.summary().pieces > 0")


def test_snapshot_and_exports_download(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded, tmp_path: Path
) -> None:
    _open_map(page, live_server, seeded_with_route)
    with page.expect_download() as download:
        page.get_by_role("link", name="Snapshot of this map (HTML file)").click()
    snapshot = tmp_path / download.value.suggested_filename
    download.value.save_as(snapshot)
    html = snapshot.read_text(encoding="utf-8")
    # every asset is inside the file: no URL points at our server (or anywhere)
    assets = re.findall(r'<(?:script[^>]*\ssrc|link[^>]*\shref)="([^"]+)"', html)
    assert not [u for u in assets if not u.startswith("data:")], assets
    assert "leaflet" in html and "<style>" in html

    with page.expect_download() as download:
        page.locator("#map-exports").get_by_role("link", name="GeoJSON").click()
    exported = tmp_path / "map.geojson"
    download.value.save_as(exported)
    assert json.loads(exported.read_text())["features"]

    # the snapshot opened as a file with no server to reach (every http request fails, as on
    # another machine or with the server stopped): Leaflet, inlined, draws the spot
    offline = page.context.browser.new_context()  # type: ignore[union-attr]
    offline.route(
        "**/*",
        lambda r: r.continue_() if r.request.url.startswith(("file:", "data:")) else r.abort(),
    )
    view = offline.new_page()
    errors: list[str] = []
    view.on("pageerror", lambda e: errors.append(str(e)))
    view.on("requestfailed", lambda r: errors.append(f"failed {r.url}"))
    view.goto(snapshot.as_uri())
    view.wait_for_function("() => typeof L === 'object'")
    expect(view.locator('path[stroke="#d7191c"]')).to_have_count(1)
    expect(view.locator(".leaflet-marker-icon")).to_have_count(2)  # the two trucks
    assert errors == []
    offline.close()


@pytest.mark.parametrize("path", ["/map", "/editor"])
def test_tablet_portrait_puts_the_panel_under_the_map(
    page: Page, live_server: LiveServer, seeded: Seeded, path: str
) -> None:
    page.set_viewport_size({"width": 810, "height": 1080})
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url(path))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    map_box = page.locator("#map").bounding_box()
    side_box = page.locator(".side").bounding_box()
    assert map_box and side_box
    assert side_box["y"] >= map_box["y"] + map_box["height"] - 1
    assert map_box["width"] > 780
    assert page.evaluate("document.documentElement.scrollWidth") <= 810
    # keyboard: the skip link is the first stop and leads to the panel
    page.keyboard.press("Tab")
    expect(page.locator(".skip-link")).to_be_focused()


def test_time_window_and_a_trucks_trail(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    _open_map(page, live_server, seeded_with_route)
    expect(page.locator("#spots li")).to_have_count(1)
    # a storm that ended before the seeded runs: no spot, no figures
    page.get_by_label("Show data from").select_option("storm")
    day_ago = (datetime.now() - timedelta(days=1)).strftime("%Y-%m-%dT%H:%M")
    two_h_ago = (datetime.now() - timedelta(hours=2)).strftime("%Y-%m-%dT%H:%M")
    page.get_by_label("Storm from").fill(day_ago)
    page.get_by_label("to", exact=True).fill(two_h_ago)
    page.get_by_role("button", name="Show this storm").click()
    expect(page.locator("#spots li")).to_have_count(0)
    expect(page.locator('[data-fig="untreated_spots"]')).to_have_text("0")
    # back to the last hour: the spot is there again
    page.get_by_label("Show data from").select_option("hour")
    expect(page.locator("#spots li")).to_have_count(1)
    expect(page.locator("#window-text")).to_contain_text("to now")
    # a truck's trail: its latest run in the window
    page.locator("#trucks li", has_text="Plow 12").get_by_role("button").click()
    page.wait_for_function("() => fm.summary().trail === 1")


def test_live_refresh_with_nothing_new_is_answered_304(
    browser: Browser, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    """Refreshes of a live window ask the same question (its start moves in 5-minute steps),
    so the browser revalidates its copy of the pieces by ETag and the server answers 304.

    Its own browser context: the network guard's request routing turns the browser's
    HTTP cache off (Playwright), so here every request is checked to stay on the server."""
    context = browser.new_context(viewport={"width": 1366, "height": 850})
    try:
        page = context.new_page()
        elsewhere: list[str] = []
        page.on(
            "request",
            lambda r: (
                None
                if r.url.startswith((live_server.base_url, "data:", "blob:"))
                else elsewhere.append(r.url)
            ),
        )
        # what went over the wire, as Chromium's network log has it (a fetch() of a
        # revalidated copy reads 200 from the cache; the wire had the 304)
        cdp = context.new_cdp_session(page)
        cdp.send("Network.enable")
        urls: dict[str, str] = {}
        cdp.on(
            "Network.requestWillBeSent",
            lambda e: urls.__setitem__(e["requestId"], e["request"]["url"]),
        )
        sent: dict[str, str | None] = {}

        def on_sent(event: dict) -> None:
            headers = {k.lower(): v for k, v in event["headers"].items()}
            sent[event["requestId"]] = headers.get("if-none-match")

        cdp.on("Network.requestWillBeSentExtraInfo", on_sent)
        pieces: list[tuple[int, str | None]] = []

        def on_wire_response(event: dict) -> None:
            if "/api/v1/maps/pieces" in urls.get(event["requestId"], ""):
                pieces.append((int(event["statusCode"]), sent.get(event["requestId"])))

        cdp.on("Network.responseReceivedExtraInfo", on_wire_response)
        # the page's clock stands still inside one 5-minute step (timers still run), so
        # every refresh falls in the step of the first load
        now = datetime.now(UTC).replace(second=0, microsecond=0)
        page.clock.set_fixed_time(now.replace(minute=now.minute - now.minute % 5, second=30))
        _open_map(page, live_server, seeded_with_route, "&refresh_s=2")
        page.wait_for_function("() => Number(document.body.dataset.loads) >= 3", timeout=15000)
        assert pieces[0] == (200, None)
        revalidated = [status for status, tag in pieces[1:] if tag]
        assert revalidated and all(status == 304 for status in revalidated), pieces
        assert page.evaluate("fm.summary().pieces") > 0  # drawn from the browser's copy
        since = page.evaluate("fm.state.range.since.toISOString()")
        assert since.endswith(":00.000Z") and int(since[14:16]) % 5 == 0
        assert not elsewhere
    finally:
        context.close()
