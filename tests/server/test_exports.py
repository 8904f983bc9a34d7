"""GeoJSON, CSV and GPX writers round-trip through standard readers."""

from __future__ import annotations

import csv
import io
import json
from datetime import UTC, datetime, timedelta
from xml.etree import ElementTree as ET

import pytest
from fastapi.testclient import TestClient

from domain.units import M_PER_FT, MPS_PER_MPH, UnitSystem
from server.app import create_app
from server.models import Role
from server.services.exports import (
    FM_NS,
    GPX_NS,
    GpxPoint,
    GpxTrack,
    csv_in_units,
    csv_text,
    feature_collection,
    gpx_text,
    point_features,
    unit_columns,
)
from tests.server.map_seed import RunPlan, create_route, upload_run

T0 = datetime(2026, 1, 5, 6, 30, tzinfo=UTC)
ROWS = [
    {"lon": -93.2, "lat": 45.0, "t": T0, "mu": 0.31, "quality": ["calibrated"], "note": 'a,"b"'},
    {"lon": -93.21, "lat": 45.001, "t": T0, "mu": float("nan"), "quality": [], "note": None},
]


def test_geojson_points_carry_properties_and_iso_times() -> None:
    fc = feature_collection(point_features(ROWS), run_id=7)
    text = json.dumps(fc, allow_nan=False)  # NaN became null
    back = json.loads(text)
    assert back["type"] == "FeatureCollection" and back["run_id"] == 7
    f0 = back["features"][0]
    assert f0["geometry"] == {"type": "Point", "coordinates": [-93.2, 45.0]}
    assert f0["properties"]["t"] == "2026-01-05T06:30:00+00:00"
    assert back["features"][1]["properties"]["mu"] is None


def test_csv_quotes_and_joins_lists() -> None:
    text = csv_text(ROWS, ["t", "lat", "lon", "mu", "quality", "note"])
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 2
    assert rows[0]["note"] == 'a,"b"' and rows[0]["quality"] == "calibrated"
    assert float(rows[0]["mu"]) == 0.31 and rows[1]["mu"] == ""


def test_gpx_is_valid_xml_with_mu_extensions() -> None:
    pts = [GpxPoint(45.0, -93.2, T0, 250.0, 0.31), GpxPoint(45.001, -93.21, None, None, None)]
    text = gpx_text([GpxTrack("run 7 <truck & co>", [pts])])
    root = ET.fromstring(text.split("\n", 1)[1])
    ns = {"g": GPX_NS, "fm": FM_NS}
    assert root.tag == f"{{{GPX_NS}}}gpx" and root.get("version") == "1.1"
    assert root.find("g:trk/g:name", ns).text == "run 7 <truck & co>"
    trkpts = root.findall("g:trk/g:trkseg/g:trkpt", ns)
    assert [p.get("lat") for p in trkpts] == ["45.0000000", "45.0010000"]
    assert trkpts[0].find("g:time", ns).text == "2026-01-05T06:30:00Z"
    assert trkpts[0].find("g:extensions/fm:mu", ns).text == "0.310"
    assert trkpts[1].find("g:extensions", ns) is None


# ---- the export endpoints on real PostGIS ---------------------------------------------------


def _seed(client, accounts) -> int:
    create_route(client, accounts)
    return upload_run(
        client,
        accounts.headers(Role.TRUCK),
        RunPlan(datetime.now(UTC) - timedelta(hours=1), [(300.0, 375.0, 0.2)], seed=3),
        "export-run",
    )


def test_run_exports_in_three_formats(client, accounts) -> None:
    run_id = _seed(client, accounts)
    sup = accounts.headers(Role.SUPERVISOR)
    gj = client.get(f"/api/v1/maps/runs/{run_id}/export.geojson", headers=sup)
    assert gj.status_code == 200 and gj.headers["content-type"] == "application/geo+json"
    assert 'filename="run-' in gj.headers["content-disposition"]
    fc = gj.json()
    assert len(fc["features"]) == 1000 and fc["truck"] == "plow-1"
    assert min(f["properties"]["mu"] for f in fc["features"]) < 0.3
    rows = list(
        csv.DictReader(
            io.StringIO(client.get(f"/api/v1/maps/runs/{run_id}/export.csv", headers=sup).text)
        )
    )
    assert len(rows) == 1000 and rows[0]["t"] < rows[-1]["t"]
    # CSV speaks the display units (US customary by default): mph and feet, not m/s and m
    assert "speed_mph" in rows[0] and "alt_ft" in rows[0] and "speed_mps" not in rows[0]
    by_t = {f["properties"]["t"]: f["properties"] for f in fc["features"]}
    si = by_t[rows[500]["t"]]  # GeoJSON stays SI
    assert float(rows[500]["speed_mph"]) == pytest.approx(si["speed_mps"] / MPS_PER_MPH, abs=1e-3)
    gpx = client.get(f"/api/v1/maps/runs/{run_id}/export.gpx", headers=sup)
    root = ET.fromstring(gpx.text.split("\n", 1)[1])
    ns = {"g": GPX_NS, "fm": FM_NS}
    assert len(root.findall("g:trk/g:trkseg/g:trkpt", ns)) == 1000
    assert len(root.findall(".//fm:mu", ns)) == 1000
    assert client.get(f"/api/v1/maps/runs/{run_id}/export.kml", headers=sup).status_code == 422
    assert client.get("/api/v1/maps/runs/999/export.csv", headers=sup).status_code == 404
    assert client.get(f"/api/v1/maps/runs/{run_id}/export.csv").status_code == 401


def test_map_window_exports_pieces(client, accounts) -> None:
    _seed(client, accounts)
    sup = accounts.headers(Role.SUPERVISOR)
    fc = client.get("/api/v1/maps/export.geojson", headers=sup).json()
    assert len(fc["features"]) == 20 and "since" in fc
    rows = list(
        csv.DictReader(io.StringIO(client.get("/api/v1/maps/export.csv", headers=sup).text))
    )
    assert len(rows) == 20 and float(min(r["min_mu"] for r in rows)) < 0.3
    si = {f["properties"]["piece_id"]: f["properties"] for f in fc["features"]}
    for r in rows:  # along the route in feet (US default), the GeoJSON in metres
        p = si[int(r["piece_id"])]
        assert float(r["end_ft"]) == pytest.approx(p["end_m"] / M_PER_FT, abs=1e-3)
        assert float(r["start_ft"]) == pytest.approx(p["start_m"] / M_PER_FT, abs=1e-3)
    assert all(-93.27 < float(r["lon"]) < -93.26 for r in rows)
    root = ET.fromstring(client.get("/api/v1/maps/export.gpx", headers=sup).text.split("\n", 1)[1])
    ns = {"g": GPX_NS}
    assert len(root.findall("g:trk", ns)) == 1
    assert len(root.findall("g:trk/g:trkseg", ns)) == 20


def test_csv_neutralises_formulas_in_text_but_keeps_negative_numbers() -> None:
    hostile = ['=HYPERLINK("http://x")', "+1+1", "-2+3", "@SUM(A1)", "\tx", "\rx"]
    rows = [{"lon": -93.2, "lat": 45.0, "note": h, "quality": ["-x"]} for h in hostile]
    text = csv_text(rows, ["lon", "lat", "note", "quality"])
    parsed = list(csv.DictReader(io.StringIO(text, newline="")))
    assert [r["note"] for r in parsed] == ["'" + h for h in hostile]
    assert all(r["quality"] == "'-x" for r in parsed)
    assert all(r["lon"] == "-93.2" and float(r["lon"]) == -93.2 for r in parsed)


def test_run_csv_export_neutralises_a_hostile_calibration_id(client, accounts) -> None:
    from tests.server.fleet import body, make_batch

    batch = make_batch(3, events=0)
    batch["calibration_id"] = "=cmd|' /C calc'!A0"
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    r = client.post("/api/v1/uploads", content=body(batch), headers=headers)
    assert r.status_code == 201, r.text
    run_id = r.json()["run_id"]
    sup = accounts.headers(Role.SUPERVISOR)
    text = client.get(f"/api/v1/maps/runs/{run_id}/export.csv", headers=sup).text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [r["calibration_id"] for r in rows] == ["'=cmd|' /C calc'!A0"] * 3
    assert all(float(r["lon"]) == -93.265 for r in rows)


def test_csv_headers_and_values_follow_the_unit_setting() -> None:
    rows = [{"t": T0, "speed_mps": 10.0, "alt_m": 100.0, "start_m": 0.0, "mu": 0.31}]
    cols = ["t", "speed_mps", "alt_m", "start_m", "mu"]
    us = list(csv.DictReader(io.StringIO(csv_in_units(rows, unit_columns(cols, UnitSystem.US)))))
    assert list(us[0]) == ["t", "speed_mph", "alt_ft", "start_ft", "mu"]
    assert float(us[0]["speed_mph"]) == pytest.approx(22.369, abs=1e-3)
    assert float(us[0]["alt_ft"]) == pytest.approx(328.084, abs=1e-3) and us[0]["mu"] == "0.31"
    metric = csv_in_units(rows, unit_columns(cols, UnitSystem.METRIC))
    [m] = list(csv.DictReader(io.StringIO(metric)))
    assert list(m) == ["t", "speed_kmh", "alt_m", "start_m", "mu"]
    assert float(m["speed_kmh"]) == pytest.approx(36.0) and float(m["alt_m"]) == 100.0


def test_metric_setting_gives_metric_csv_headers(settings, accounts) -> None:
    with TestClient(create_app(settings.model_copy(update={"units": UnitSystem.METRIC}))) as c:
        run_id = _seed(c, accounts)
        sup = accounts.headers(Role.SUPERVISOR)
        run = c.get(f"/api/v1/maps/runs/{run_id}/export.csv", headers=sup).text
        assert run.splitlines()[0].split(",")[6:9] == ["speed_kmh", "heading_deg", "alt_m"]
        pieces = c.get("/api/v1/maps/export.csv", headers=sup).text
        assert pieces.splitlines()[0].split(",")[3:5] == ["start_m", "end_m"]
