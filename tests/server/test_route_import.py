"""Importing routes a DOT already has: GPX, GeoJSON, KML, zipped Shapefile; bad files 422."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import gpxpy.gpx
import numpy as np
import pytest
import shapely
from fastapi.testclient import TestClient
from pyogrio.raw import write
from pyproj import Transformer

from edge_agent.gps.nmea import parse_nmea
from server.models import Role
from tests.edge_agent.conftest import NMEA_DATA
from tests.server.drives import Leg, drive
from tests.server.fleet import Accounts

OP = Role.OPERATOR
URL = "/api/v1/routes/import"


def _lonlat_z(n: int = 400, grade_pct: float = 6.0) -> np.ndarray:
    """A 4 km straight road north from (-93.2, 45.0), climbing ``grade_pct`` in its middle."""
    y = np.linspace(0.0, 4000.0, n)
    z = 250 + np.clip(y - 1000, 0, 2000) * grade_pct / 100
    lat = 45.0 + y / 111_132.0
    return np.column_stack([np.full(n, -93.2), lat, z])


def _gpx(points: np.ndarray, *, as_route: bool = False, segments: int = 1) -> bytes:
    gpx = gpxpy.gpx.GPX()
    if as_route:
        r = gpxpy.gpx.GPXRoute(name="plow 7")
        r.points = [gpxpy.gpx.GPXRoutePoint(p[1], p[0], elevation=p[2]) for p in points]
        gpx.routes.append(r)
    else:
        trk = gpxpy.gpx.GPXTrack(name="plow 7")
        for part in np.array_split(points, segments):
            seg = gpxpy.gpx.GPXTrackSegment(
                [gpxpy.gpx.GPXTrackPoint(p[1], p[0], elevation=p[2]) for p in part]
            )
            trk.segments.append(seg)
        gpx.tracks.append(trk)
    return gpx.to_xml().encode()


def _post(client: TestClient, accounts: Accounts, name: str, data: bytes, **fields: str) -> dict:
    r = client.post(
        URL,
        files={"file": (name, data, "application/octet-stream")},
        data={"name": fields.pop("route", name), **fields},
        headers=accounts.headers(OP),
    )
    return {"status": r.status_code, "body": r.json()}


def _grade(route: dict) -> dict:
    (grade,) = [s for s in route["segments"] if s["kind"] == "grade"]
    return grade


def test_gpx_track_with_elevation_gets_its_grade(client: TestClient, accounts: Accounts) -> None:
    r = _post(client, accounts, "hill.gpx", _gpx(_lonlat_z(), segments=3))
    assert r["status"] == 201, r
    route = r["body"]
    assert route["has_elevation"] is True
    np.testing.assert_allclose(route["length_m"], 4000.0, rtol=0.002)
    grade = _grade(route)
    np.testing.assert_allclose(grade["params"]["grade_pct"], 6.0, atol=0.5)
    np.testing.assert_allclose([grade["start_m"], grade["end_m"]], [1000, 3000], atol=150)


def test_gpx_route_points_are_a_route_too(client: TestClient, accounts: Accounts) -> None:
    r = _post(client, accounts, "planned.gpx", _gpx(_lonlat_z(40), as_route=True))
    assert r["status"] == 201, r
    np.testing.assert_allclose(r["body"]["length_m"], 4000.0, rtol=0.002)


def test_gpx_made_from_a_real_capture(client: TestClient, accounts: Accounts) -> None:
    """The u-blox car capture's fixes written as a GPX track read back as its line."""
    fixes, _ = parse_nmea((NMEA_DATA / "gpsd-nl2008u.log").read_text().splitlines())
    pts = np.asarray([[f.lon, f.lat, f.altitude_m] for f in fixes])
    r = _post(client, accounts, "nl2008u.gpx", _gpx(pts))
    assert r["status"] == 201, r
    coords = np.asarray(r["body"]["geometry"]["coordinates"])
    distinct = np.unique(pts[:, :2], axis=0)
    assert len(coords) == len(distinct) or len(coords) >= 2
    np.testing.assert_allclose(coords[0, :2], pts[0, :2], atol=1e-7)
    np.testing.assert_allclose(coords[-1, :2], pts[-1, :2], atol=1e-7)


def test_geojson_multilinestring_and_kml(client: TestClient, accounts: Accounts) -> None:
    p = _lonlat_z(200)
    halves = [p[:100].tolist(), p[99:].tolist()]
    gj = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "CR 14"},
                "geometry": {"type": "MultiLineString", "coordinates": halves},
            }
        ],
    }
    r = _post(client, accounts, "cr14.geojson", json.dumps(gj).encode())
    assert r["status"] == 201, r
    np.testing.assert_allclose(_grade(r["body"])["params"]["grade_pct"], 6.0, atol=0.5)
    coords = " ".join(f"{a},{b},{c}" for a, b, c in p)
    kml = (
        '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2">'
        f"<Document><Placemark><name>CR 15</name><LineString><coordinates>{coords}"
        "</coordinates></LineString></Placemark></Document></kml>"
    )
    r = _post(client, accounts, "cr15.kml", kml.encode())
    assert r["status"] == 201, r
    np.testing.assert_allclose(r["body"]["length_m"], 4000.0, rtol=0.002)
    assert r["body"]["has_elevation"] is True


def _shapefile_zip(tmp_path: Path, crs: str = "EPSG:26915", prj: bool = True) -> bytes:
    """The road as a Shapefile in UTM zone 15N (NAD83), zipped."""
    p = _lonlat_z(50)
    x, y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(p[:, 0], p[:, 1])
    geom = np.array([shapely.to_wkb(shapely.LineString(np.column_stack([x, y])))], dtype=object)
    write(
        str(tmp_path / "road.shp"),
        geometry=geom,
        field_data=[],
        fields=[],
        crs=crs,
        geometry_type="LineString",
        driver="ESRI Shapefile",
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for f in sorted(tmp_path.iterdir()):
            if prj or f.suffix != ".prj":
                zf.write(f, f.name)
    return buf.getvalue()


def test_zipped_shapefile_in_utm_is_reprojected(
    client: TestClient, accounts: Accounts, tmp_path: Path
) -> None:
    r = _post(client, accounts, "road.zip", _shapefile_zip(tmp_path))
    assert r["status"] == 201, r
    coords = np.asarray(r["body"]["geometry"]["coordinates"])
    np.testing.assert_allclose(coords[0, :2], [-93.2, 45.0], atol=1e-6)
    np.testing.assert_allclose(r["body"]["length_m"], 4000.0, rtol=0.002)
    assert r["body"]["has_elevation"] is False


@pytest.mark.parametrize(
    ("name", "data", "needle"),
    [
        ("notes.txt", b"hello", "unsupported type '.txt'"),
        ("bad.gpx", b"<gpx><trk><trkseg><trkpt lat='x'", "not valid GPX"),
        ("empty.gpx", b"", "is empty"),
        ("wpt.gpx", b'<gpx version="1.1"><wpt lat="45" lon="-93"/></gpx>', "only waypoints"),
        ("bad.geojson", b"{not json", "not a readable GeoJSON"),
        (
            "points.geojson",
            b'{"type":"Feature","properties":{},"geometry":{"type":"Point","coordinates":[1,2]}}',
            "no LineString",
        ),
        ("bad.zip", b"PK\x03\x04 torn", "not a valid zip"),
    ],
)
def test_bad_files_are_422_naming_the_problem(
    client: TestClient, accounts: Accounts, name: str, data: bytes, needle: str
) -> None:
    before = client.get("/api/v1/routes", headers=accounts.headers(OP)).json()
    r = _post(client, accounts, name, data)
    assert r["status"] == 422, r
    assert needle in r["body"]["detail"], r["body"]
    assert r["body"]["errors"][0]["field"] == "file"
    assert client.get("/api/v1/routes", headers=accounts.headers(OP)).json() == before


def test_zip_without_a_shapefile_and_two_separate_lines(
    client: TestClient, accounts: Accounts
) -> None:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("readme.txt", "no shapefile here")
    r = _post(client, accounts, "x.zip", buf.getvalue())
    assert r["status"] == 422 and "no .shp file" in r["body"]["detail"]
    far = _lonlat_z(20)
    far2 = far.copy()
    far2[:, 0] += 0.1  # 8 km east
    gj = {"type": "MultiLineString", "coordinates": [far.tolist(), far2.tolist()]}
    r = _post(client, accounts, "two.geojson", json.dumps(gj).encode())
    assert r["status"] == 422 and "separate lines: part 2 starts" in r["body"]["detail"]


def test_shapefile_without_prj_in_metres_is_refused(
    client: TestClient, accounts: Accounts, tmp_path: Path
) -> None:
    r = _post(client, accounts, "noprj.zip", _shapefile_zip(tmp_path, prj=False))
    assert r["status"] == 422, r
    assert "not a longitude/latitude" in r["body"]["detail"]


def test_form_problems_size_and_auth(client: TestClient, accounts: Accounts) -> None:
    gpx = _gpx(_lonlat_z(20))
    r = client.post(URL, files={"file": ("a.gpx", gpx)}, headers=accounts.headers(OP))
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "name"
    r = client.post(URL, data={"name": "x"}, headers=accounts.headers(OP))
    assert r.status_code == 415 and "multipart/form-data" in r.json()["detail"]
    r = client.post(
        URL, files={"upload": ("a.gpx", gpx)}, data={"name": "x"}, headers=accounts.headers(OP)
    )
    assert r.status_code == 422 and "no file part named 'file'" in r.json()["detail"]
    r = client.post(URL, files={"file": ("a.gpx", gpx)}, data={"name": "x"})
    assert r.status_code == 401
    r = client.post(
        URL,
        files={"file": ("a.gpx", gpx)},
        data={"name": "x"},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 403
    r = client.post(
        URL,
        files={"file": ("a.gpx", gpx)},
        data={"name": "x", "auto_segments": "maybe"},
        headers=accounts.headers(OP),
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "auto_segments"
    big = b"<gpx>" + b" " * (9 * 1024 * 1024) + b"</gpx>"
    r = client.post(
        URL, files={"file": ("big.gpx", big)}, data={"name": "x"}, headers=accounts.headers(OP)
    )
    assert r.status_code == 413
    r = client.post(URL, json={"name": "x"}, headers=accounts.headers(OP))
    assert r.status_code == 415
    ok = _post(client, accounts, "dup.gpx", gpx, route="same")
    assert ok["status"] == 201
    again = _post(client, accounts, "dup.gpx", gpx, route="same")
    assert again["status"] == 409


def test_a_recorded_drive_as_gpx_keeps_its_corners(client: TestClient, accounts: Accounts) -> None:
    d = drive([Leg(300.0), Leg(300.0, 90.0), Leg(300.0, -90.0)], bias_m=0.0, jitter_m=0.0)
    lon, lat = d.lonlat()
    r = _post(client, accounts, "drive.gpx", _gpx(np.column_stack([lon, lat, d.z_m])))
    assert r["status"] == 201, r
    np.testing.assert_allclose(r["body"]["length_m"], d.road_driven.length, rtol=0.01)
