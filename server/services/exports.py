"""Writers for exports of runs and friction-map windows: GeoJSON, CSV and GPX 1.1.

Pure functions from plain rows to text or dicts. CSV, read by people in spreadsheets,
speaks the display units (``FRICTIONMAP_UNITS``: ``speed_mph``/``alt_ft`` or
``speed_kmh``/``alt_m``); GeoJSON and GPX stay SI (GPX's ``<ele>`` is metres by its
spec). μ rides in GPX as an extension element ``<fm:mu>`` in the frictionmap namespace,
so GPX readers that do not know it skip it.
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

from domain.units import UnitSystem, display_units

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


def csv_text(
    rows: Iterable[Mapping[str, Any]],
    columns: Sequence[str],
    headers: Sequence[str] | None = None,
) -> str:
    """CSV (RFC 4180: CRLF line ends, so a CR or LF inside a cell is quoted) with a header
    line (``headers``, else the column keys), one ``csv_cell`` per column."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")
    w.writerow(headers if headers is not None else columns)
    for r in rows:
        w.writerow([csv_cell(r.get(c)) for c in columns])
    return buf.getvalue()


@dataclass(frozen=True)
class UnitColumn:
    """A CSV column in the display units: the SI value in ``key`` divided by ``si_per``,
    under the header ``header`` (e.g. ``speed_mps`` -> ``speed_mph``)."""

    key: str
    header: str
    si_per: float = 1.0


_SUFFIX = {"mph": "mph", "km/h": "kmh", "ft": "ft", "m": "m"}


def unit_columns(columns: Sequence[str], units: UnitSystem) -> list[UnitColumn]:
    """``columns`` (SI names: ``*_mps`` speeds, ``*_m`` lengths) in ``units`` (domain/units):
    speeds in mph or km/h, lengths in feet or metres; the others as they are."""
    u = display_units(units)
    out = []
    for c in columns:
        if c.endswith("_mps"):
            speed = u["speed"]
            out.append(UnitColumn(c, c[:-4] + "_" + _SUFFIX[speed["unit"]], speed["mps_per"]))
        elif c.endswith("_m"):
            short = u["short"]
            out.append(UnitColumn(c, c[:-2] + "_" + _SUFFIX[short["unit"]], short["m_per"]))
        else:
            out.append(UnitColumn(c, c))
    return out


def csv_in_units(rows: Iterable[Mapping[str, Any]], columns: Sequence[UnitColumn]) -> str:
    """``csv_text`` with each unit column converted (to 3 decimals) and renamed."""

    def convert(r: Mapping[str, Any]) -> dict[str, Any]:
        out = dict(r)
        for c in columns:
            v = r.get(c.key)
            if c.si_per != 1.0 and isinstance(v, int | float) and not isinstance(v, bool):
                out[c.key] = round(v / c.si_per, 3) if math.isfinite(v) else v
        return out

    return csv_text(
        (convert(r) for r in rows), [c.key for c in columns], [c.header for c in columns]
    )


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
