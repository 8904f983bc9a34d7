"""One route metric: the same point gives the same start_m on the server (API and
RouteLine), on the truck (ZoneTracker) and in the editor's geom.js (Chromium), within
0.5 m over a 30 km route."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest
from playwright.sync_api import Page

from domain.route_metric import RouteMetric
from domain.route_package import LineString, PackageRoute, RoutePackage
from edge_agent.runtime.route import ZoneTracker
from server.services.routes import RouteLine
from tests.browser.conftest import LiveServer, log_in
from tests.browser.seed import Seeded

pytestmark = pytest.mark.browser

TOL_M = 0.5


def _winding_route(seed: int = 9) -> np.ndarray:
    """~30 km from (-93.40, 45.30): 300 vertices 100 m apart, heading wandering over all
    directions (north-south and east-west stretches), [lon, lat]."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, 0.25, 300)) + 0.6
    north = np.concatenate([[0.0], np.cumsum(100.0 * np.cos(heading))])
    east = np.concatenate([[0.0], np.cumsum(100.0 * np.sin(heading))])
    lat = 45.30 + north / 111_132.0
    lon = -93.40 + east / (111_320.0 * np.cos(np.radians(lat)))
    return np.column_stack([lon, lat])


def _points(route: np.ndarray, n: int = 60, seed: int = 2) -> np.ndarray:
    """Points within 15 m of the route, at random places along it: [lon, lat]."""
    rng = np.random.default_rng(seed)
    m = RouteMetric(route)
    out = []
    for s in np.sort(rng.uniform(0.0, m.length_m, n)):
        lon, lat = m.point_at(float(s))
        b = np.radians(m.bearing_deg(float(s)) + 90.0)
        off = rng.uniform(-15.0, 15.0)
        out.append(
            [
                lon + off * np.sin(b) / (111_320.0 * np.cos(np.radians(lat))),
                lat + off * np.cos(b) / 111_132.0,
            ]
        )
    return np.asarray(out)


def _old_editor_metric(route: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """What web/js/geom.js computed before: equirectangular about the first vertex."""
    r, rad = 6371008.8, np.pi / 180
    kx, ky = np.cos(route[0, 1] * rad) * r * rad, r * rad
    xy = np.column_stack([(route[:, 0] - route[0, 0]) * kx, (route[:, 1] - route[0, 1]) * ky])
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    out = []
    for lon, lat in pts:
        p = np.array([(lon - route[0, 0]) * kx, (lat - route[0, 1]) * ky])
        a, b = xy[:-1], xy[1:]
        d = b - a
        t = np.clip(((p - a) * d).sum(1) / (d * d).sum(1), 0, 1)
        dist = np.hypot(*(a + t[:, None] * d - p).T)
        i = int(np.argmin(dist))
        out.append(cum[i] + t[i] * np.hypot(*d[i]))
    return np.asarray(out)


def _js_along(page: Page, route: np.ndarray, pts: np.ndarray) -> tuple[float, list[float]]:
    page.add_script_tag(url="/static/vendor/geographiclib/geographiclib-geodesic.min.js")
    return page.evaluate(
        """async ([route, pts]) => {
             const { RouteLine } = await import("/static/js/geom.js");
             const line = new RouteLine(route.map(([lon, lat]) => [lat, lon]));
             return [line.length_m, pts.map(([lon, lat]) => line.project([lat, lon]).along_m)];
           }""",
        [route.tolist(), pts.tolist()],
    )


def test_start_m_is_the_same_on_server_truck_and_editor(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    route = _winding_route()
    pts = _points(route)
    server_line = RouteLine(route.tolist())
    assert 29_000 < server_line.length_m < 31_000
    server = np.asarray([server_line.locate(lon, lat) for lon, lat in pts])

    # the server's API: a segment placed by a point's geometry gets that start_m
    log_in(page, live_server, seeded.users["operator"])
    created = page.request.post(
        live_server.url("/api/v1/routes"),
        data={
            "name": "metric 30 km",
            "geometry": {"type": "LineString", "coordinates": route.tolist()},
        },
    )
    assert created.ok, created.text()
    body = created.json()
    try:
        assert body["length_m"] == pytest.approx(server_line.length_m, abs=0.01)
        for k in range(0, len(pts), 12):
            p = pts[k].tolist()
            seg = page.request.post(
                live_server.url(f"/api/v1/routes/{body['id']}/segments"),
                data={"kind": "bridge", "geometry": {"type": "LineString", "coordinates": [p, p]}},
            )
            assert seg.ok, seg.text()
            assert seg.json()["start_m"] == pytest.approx(server[k], abs=0.01)
    finally:  # the live database is shared: other pages fit their view to all routes
        assert page.request.delete(live_server.url(f"/api/v1/routes/{body['id']}")).ok

    # the truck
    now = datetime.now(UTC)
    pkg_route = PackageRoute(
        id=1,
        name="r",
        length_m=server_line.length_m,
        updated_at=now,
        geometry=LineString(coordinates=route.tolist()),
        segments=[],
    )
    package = RoutePackage(
        truck_id=1,
        truck_name="e",
        version=1,
        etag='"1"',
        generated_at=now,
        mu_threshold=0.4,
        spots_since=now,
        routes=[pkg_route],
        slippery_spots=[],
    )
    tracker = ZoneTracker(package)
    truck = []
    for lon, lat in pts:
        fix = tracker.locate(float(lat), float(lon), None)
        assert fix is not None
        truck.append(fix.along_m)

    # the editor, in Chromium
    page.goto(live_server.url("/login"))
    js_length, js = _js_along(page, route, pts)

    assert js_length == pytest.approx(server_line.length_m, abs=1e-6)
    np.testing.assert_allclose(truck, server, atol=TOL_M)
    np.testing.assert_allclose(js, server, atol=TOL_M)
    # the old editor metric was metres off on this route: the test can tell
    assert np.abs(_old_editor_metric(route, pts) - server).max() > 10 * TOL_M
