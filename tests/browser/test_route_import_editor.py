"""The editor's "Import file": a DOT's GPX with elevation becomes a route with its grade;
a file that is no route says why."""

from __future__ import annotations

import gpxpy.gpx
import numpy as np
import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard, log_in
from tests.browser.seed import Seeded

pytestmark = pytest.mark.browser


def _hill_gpx() -> bytes:
    """4 km north from (-93.30, 45.60), climbing 6 % from 1 km to 3 km."""
    y = np.linspace(0.0, 4000.0, 200)
    z = 250 + np.clip(y - 1000, 0, 2000) * 0.06
    gpx = gpxpy.gpx.GPX()
    trk = gpxpy.gpx.GPXTrack(name="CR 9")
    trk.segments.append(
        gpxpy.gpx.GPXTrackSegment(
            [
                gpxpy.gpx.GPXTrackPoint(45.60 + yy / 111_132.0, -93.30, elevation=zz)
                for yy, zz in zip(y, z, strict=True)
            ]
        )
    )
    gpx.tracks.append(trk)
    return gpx.to_xml().encode()


def test_operator_imports_a_gpx_route_file(
    page: Page, guard: NetworkGuard, live_server: LiveServer, seeded: Seeded
) -> None:
    log_in(page, live_server, seeded.users["operator"])
    page.goto(live_server.url("/editor"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    page.get_by_text("New route…").click()

    # a file that holds no route: the server's reason is shown, nothing is created
    guard.allow(422, r"^/api/v1/routes/import$")
    page.get_by_label("Name").fill("CR 9 imported")
    page.get_by_label("A route file").set_input_files(
        {
            "name": "stops.gpx",
            "mimeType": "application/gpx+xml",
            "buffer": b'<gpx version="1.1"><wpt lat="45" lon="-93"/></gpx>',
        }
    )
    page.get_by_role("button", name="Import file").click()
    expect(page.get_by_role("status")).to_contain_text("Could not import stops.gpx")
    expect(page.get_by_role("status")).to_contain_text("only waypoints")

    page.get_by_label("A route file").set_input_files(
        {"name": "cr9.gpx", "mimeType": "application/gpx+xml", "buffer": _hill_gpx()}
    )
    page.get_by_role("button", name="Import file").click()
    expect(page.get_by_role("status")).to_contain_text("imported from cr9.gpx")
    expect(page.locator("#route-select option:checked")).to_have_text("CR 9 imported")
    grades = page.locator('#segments tbody tr[data-kind="grade"]')
    expect(grades).to_have_count(1)
    expect(grades.first).to_have_attribute("data-source", "auto")
    length = page.evaluate("() => fmEditor.state.route.line.length_m")
    route_id = page.evaluate("() => fmEditor.state.route.id")
    # the live database is shared: other pages fit their view to all routes
    assert page.request.delete(live_server.url(f"/api/v1/routes/{route_id}")).ok
    assert abs(length - 4000.0) < 8.0
