"""GeoJSON, CSV and GPX writers round-trip through standard readers."""

from __future__ import annotations

import csv
import io
import json
from datetime import UTC, datetime
from xml.etree import ElementTree as ET

from server.services.exports import (
    FM_NS,
    GPX_NS,
    GpxPoint,
    GpxTrack,
    csv_text,
    feature_collection,
    gpx_text,
    point_features,
)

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
