"""Writers for exports of runs and friction-map windows: GeoJSON, CSV and GPX 1.1.

Pure functions from plain rows to text or dicts. μ rides in GPX as an extension element
``<fm:mu>`` in the frictionmap namespace, so GPX readers that do not know it skip it.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any
from xml.etree import ElementTree as ET

GPX_NS = "http://www.topografix.com/GPX/1/1"
FM_NS = "https://frictionmap.example/gpx/1"


def _clean(value: Any) -> Any:
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def feature(geometry: Mapping[str, Any], properties: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "type": "Feature",
        "geometry": dict(geometry),
        "properties": {k: _clean(v) for k, v in properties.items()},
    }


def feature_collection(features: Iterable[Mapping[str, Any]], **members: Any) -> dict[str, Any]:
    """A GeoJSON FeatureCollection (RFC 7946); extra top-level ``members`` are kept."""
    return {"type": "FeatureCollection", "features": list(features), **members}


def point_features(
    rows: Iterable[Mapping[str, Any]], lon_key: str = "lon", lat_key: str = "lat"
) -> list[dict[str, Any]]:
    """Point features from rows with lon/lat; the other columns become properties."""
    out = []
    for r in rows:
        props = {k: v for k, v in r.items() if k not in (lon_key, lat_key)}
        out.append(feature({"type": "Point", "coordinates": [r[lon_key], r[lat_key]]}, props))
    return out


FORMULA_TRIGGERS = ("=", "+", "-", "@", "\t", "\r")
"""A text cell starting with one of these is a formula to a spreadsheet (OWASP CSV injection)."""


def csv_cell(value: Any) -> Any:
    """A cell: datetimes in ISO 8601, lists joined with ``|``; text that a spreadsheet
    would run as a formula gets a leading ``'``. Numbers stay numbers (a negative
    longitude is not text and is written as it is)."""
    if isinstance(value, list | tuple):
        value = "|".join(map(str, value))
    if isinstance(value, str) and value.startswith(FORMULA_TRIGGERS):
        return "'" + value
    return _clean(value)


def csv_text(rows: Iterable[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """CSV (RFC 4180: CRLF line ends, so a CR or LF inside a cell is quoted) with a header
    line, one ``csv_cell`` per column."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([csv_cell(r.get(c)) for c in columns])
    return buf.getvalue()


@dataclass(frozen=True)
class GpxPoint:
    lat: float
    lon: float
    time: datetime | None = None
    ele_m: float | None = None
    mu: float | None = None


@dataclass
class GpxTrack:
    name: str
    segments: list[list[GpxPoint]] = field(default_factory=list)
    description: str | None = None


def gpx_text(tracks: Sequence[GpxTrack], creator: str = "frictionmap") -> str:
    """A GPX 1.1 document with one ``<trk>`` per track and μ as an extension per point."""
    ET.register_namespace("", GPX_NS)
    ET.register_namespace("fm", FM_NS)
    root = ET.Element(f"{{{GPX_NS}}}gpx", {"version": "1.1", "creator": creator})
    for track in tracks:
        trk = ET.SubElement(root, f"{{{GPX_NS}}}trk")
        ET.SubElement(trk, f"{{{GPX_NS}}}name").text = track.name
        if track.description:
            ET.SubElement(trk, f"{{{GPX_NS}}}desc").text = track.description
        for seg in track.segments:
            trkseg = ET.SubElement(trk, f"{{{GPX_NS}}}trkseg")
            for p in seg:
                pt = ET.SubElement(
                    trkseg, f"{{{GPX_NS}}}trkpt", {"lat": f"{p.lat:.7f}", "lon": f"{p.lon:.7f}"}
                )
                if p.ele_m is not None:
                    ET.SubElement(pt, f"{{{GPX_NS}}}ele").text = f"{p.ele_m:.2f}"
                if p.time is not None:
                    ET.SubElement(pt, f"{{{GPX_NS}}}time").text = p.time.isoformat().replace(
                        "+00:00", "Z"
                    )
                if p.mu is not None:
                    ext = ET.SubElement(pt, f"{{{GPX_NS}}}extensions")
                    ET.SubElement(ext, f"{{{FM_NS}}}mu").text = f"{p.mu:.3f}"
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode")
