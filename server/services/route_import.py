"""Routes a DOT already has, from a file: GPX tracks and routes, GeoJSON, KML, zipped Shapefile.

GPX is read with gpxpy; GeoJSON, KML and Shapefile with pyogrio (GDAL), reprojected to
WGS 84 with pyproj when the file says another coordinate system. A file must hold one
route line: its line parts are joined in file order when each starts within
``MAX_JOIN_GAP_M`` of where the last ended (a track split by a signal loss); anything else
is a 422 that names the problem. Nothing is stored until the whole file has been read.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import AsyncGenerator
from dataclasses import dataclass
from pathlib import PurePath

import gpxpy
import gpxpy.gpx
import numpy as np
import pyogrio
import shapely
from pydantic import ValidationError
from pyogrio.errors import DataLayerError, DataSourceError
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError
from sqlalchemy.orm import Session
from starlette.datastructures import Headers
from starlette.formparsers import MultiPartException, MultiPartParser

from server.errors import (
    FieldProblem,
    InvalidInputError,
    PayloadTooLargeError,
    UnsupportedMediaTypeError,
    invalid_from_validation,
)
from server.schemas.routes import LineString, RouteCreate, RouteOut
from server.services import routes as routes_service
from server.services.road_pieces import line_length_m

Coords = list[list[float]]

FORMATS = {".gpx": "GPX", ".geojson": "GeoJSON", ".json": "GeoJSON", ".kml": "KML"}
FORMATS[".zip"] = "zipped Shapefile"
MAX_JOIN_GAP_M = 100.0
"""line parts further apart than this are separate lines, not one route"""
MAX_POINTS = 200_000
"""a route line of more vertices than this is refused (a 1 Hz track of 55 h)"""
MAX_ZIP_MEMBERS = 20
MAX_ZIP_RATIO = 4
"""a zip may unpack to at most this many times the upload limit (no zip bombs)"""


@dataclass(frozen=True)
class RouteFile:
    """An uploaded file: its name (for the format) and content."""

    filename: str
    data: bytes


def _bad(message: str, field: str = "file", type_: str = "value_error") -> InvalidInputError:
    return InvalidInputError(message, [FieldProblem(field=field, message=message, type=type_)])


def file_format(filename: str) -> str:
    """The format named by the file's extension, or 422 naming the ones accepted."""
    ext = PurePath(filename).suffix.lower()
    if ext not in FORMATS:
        accepted = ", ".join(sorted(FORMATS))
        raise _bad(
            f"file {filename!r}: unsupported type {ext or '(none)'!r}; send one of {accepted} "
            "(.zip: a zipped Shapefile)",
            type_="unsupported_format",
        )
    return FORMATS[ext]


# ---- readers: each returns the file's line parts, [lon, lat(, z)] -------------------------


def _gpx_parts(data: bytes) -> list[Coords]:
    try:
        gpx = gpxpy.parse(data.decode("utf-8-sig", errors="strict"))
    except UnicodeDecodeError as exc:
        raise _bad(f"file is not UTF-8 text (byte {exc.start}): not a GPX file") from None
    except gpxpy.gpx.GPXException as exc:
        raise _bad(f"file is not valid GPX: {exc}") from None
    parts: list[Coords] = []
    for track in gpx.tracks:
        for seg in track.segments:
            parts.append([_pt(p.longitude, p.latitude, p.elevation) for p in seg.points])
    if not any(parts):  # no track: take the planned routes
        parts = [[_pt(p.longitude, p.latitude, p.elevation) for p in r.points] for r in gpx.routes]
    parts = [p for p in parts if p]
    if not parts:
        what = "only waypoints" if gpx.waypoints else "no points"
        raise _bad(f"GPX file has no track or route ({what})", type_="no_line")
    return parts


def _pt(lon: float, lat: float, z: float | None) -> list[float]:
    return [float(lon), float(lat)] if z is None else [float(lon), float(lat), float(z)]


def _check_zip(data: bytes, limit: int) -> None:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            infos = zf.infolist()
    except zipfile.BadZipFile as exc:
        raise _bad(f"file is not a valid zip archive: {exc}") from None
    if len(infos) > MAX_ZIP_MEMBERS:
        raise _bad(
            f"zip holds {len(infos)} files; a zipped Shapefile needs at most {MAX_ZIP_MEMBERS}"
        )
    unpacked = sum(i.file_size for i in infos)
    if unpacked > MAX_ZIP_RATIO * limit:
        raise PayloadTooLargeError(
            f"zip unpacks to {unpacked} bytes, more than {MAX_ZIP_RATIO * limit}"
        )
    if not any(i.filename.lower().endswith(".shp") for i in infos):
        names = ", ".join(i.filename for i in infos[:5]) or "nothing"
        raise _bad(f"zip holds no .shp file (it holds {names}): not a zipped Shapefile")


def _ogr_parts(data: bytes, fmt: str) -> list[Coords]:
    try:
        layers = pyogrio.list_layers(io.BytesIO(data))
        parts: list[Coords] = []
        for index in range(len(layers)):
            meta, _fids, geoms, _fields = pyogrio.raw.read(io.BytesIO(data), layer=index)
            parts.extend(_lines(geoms, meta.get("crs"), fmt))
    except (DataSourceError, DataLayerError) as exc:
        raise _bad(f"file is not a readable {fmt}: {_first_line(str(exc))}") from None
    if not parts:
        raise _bad(f"{fmt} file holds no LineString or MultiLineString", type_="no_line")
    return parts


def _first_line(text: str) -> str:
    return text.split(";")[0].split("\n")[0].replace("/vsimem/", "")


def _lines(geoms: np.ndarray, crs: str | None, fmt: str) -> list[Coords]:
    """The line parts of WKB geometries, in lon/lat (reprojected from ``crs``)."""
    to_wgs84 = _transformer(crs, fmt)
    out: list[Coords] = []
    for wkb in geoms:
        if wkb is None:
            continue
        g = shapely.from_wkb(wkb)
        lines = [g] if g.geom_type == "LineString" else list(getattr(g, "geoms", []))
        for line in lines:
            if line.geom_type != "LineString" or line.is_empty:
                continue
            c = np.asarray(line.coords, dtype=float)
            if to_wgs84 is not None:
                lon, lat = to_wgs84.transform(c[:, 0], c[:, 1])
                c[:, 0], c[:, 1] = lon, lat
            out.append(c.tolist())
    return out


def _transformer(crs: str | None, fmt: str) -> Transformer | None:
    if crs is None:
        return None  # checked later: the coordinates must then be lon/lat
    try:
        src = CRS.from_user_input(crs)
    except CRSError as exc:
        raise _bad(f"{fmt} file has a coordinate system pyproj cannot read: {exc}") from None
    if src.equals(CRS.from_epsg(4326), ignore_axis_order=True) or src.to_epsg() in (4326, 4979):
        return None
    return Transformer.from_crs(src, "EPSG:4326", always_xy=True)


# ---- one line from the parts ------------------------------------------------------------


def join_parts(parts: list[Coords]) -> Coords:
    """The parts as one line, in file order; 422 when a gap exceeds ``MAX_JOIN_GAP_M``."""
    line: Coords = []
    for k, part in enumerate(parts):
        if line:
            gap = line_length_m([line[-1][:2], part[0][:2]])
            if gap > MAX_JOIN_GAP_M:
                raise _bad(
                    f"the file holds separate lines: part {k + 1} starts {gap:.0f} m from "
                    f"where part {k} ends (at most {MAX_JOIN_GAP_M:.0f} m); a route is one "
                    "line: send one per file",
                    type_="several_lines",
                )
        line.extend(part)
    return line


def clean_line(coords: Coords) -> Coords:
    """Checks ranges and size, drops repeated vertices, keeps z only when every vertex has
    one (a partial elevation is none)."""
    if len(coords) > MAX_POINTS:
        raise _bad(f"the line has {len(coords)} points; at most {MAX_POINTS}", type_="too_long")
    arr = np.asarray([c[:2] for c in coords], dtype=float)
    bad = np.flatnonzero(
        ~np.isfinite(arr).all(axis=1) | (np.abs(arr[:, 0]) > 180) | (np.abs(arr[:, 1]) > 90)
    )
    if bad.size:
        i = int(bad[0])
        raise _bad(
            f"point {i} ({coords[i][0]}, {coords[i][1]}) is not a longitude/latitude: is the "
            "file in another coordinate system without saying so (a Shapefile without .prj)?",
            type_="out_of_range",
        )
    with_z = all(len(c) > 2 and np.isfinite(c[2]) for c in coords)
    out: Coords = []
    for c in coords:
        v = [float(c[0]), float(c[1])] + ([float(c[2])] if with_z else [])
        if not out or out[-1][:2] != v[:2]:
            out.append(v)
    if len(out) < 2:
        raise _bad("the line has fewer than 2 distinct points", type_="too_short")
    return out


def read_route_file(upload: RouteFile, limit: int) -> Coords:
    """The route line of an uploaded file (lon, lat and, when present, z in metres)."""
    fmt = file_format(upload.filename)
    if not upload.data:
        raise _bad(f"file {upload.filename!r} is empty", type_="empty")
    if fmt == "GPX":
        parts = _gpx_parts(upload.data)
    else:
        if fmt == "zipped Shapefile":
            _check_zip(upload.data, limit)
        parts = _ogr_parts(upload.data, fmt)
    return clean_line(join_parts(parts))


@dataclass(frozen=True)
class ImportForm:
    """The import request's form: the file, the text fields, the size limit applied."""

    upload: RouteFile
    fields: dict[str, str]
    limit: int


REQUEST_BODY = {
    "required": True,
    "content": {
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["file", "name"],
                "properties": {
                    "file": {"type": "string", "format": "binary"},
                    "name": {"type": "string", "minLength": 1, "maxLength": 128},
                    "description": {"type": "string"},
                    "auto_segments": {"type": "boolean", "default": True},
                },
            }
        }
    },
}
"""the form, for the OpenAPI document (the body is read by hand, within the size limit)"""


def _flag(fields: dict[str, str], key: str, default: bool) -> bool:
    raw = fields.get(key)
    if raw is None or raw == "":
        return default
    value = raw.strip().lower()
    if value in ("true", "1", "yes", "on"):
        return True
    if value in ("false", "0", "no", "off"):
        return False
    raise _bad(f"{key} is {raw!r}; send true or false", field=key, type_="bool_parsing")


def import_route(session: Session, form: ImportForm) -> RouteOut:
    """Create a route from a file; auto curve segments, and grades when it has elevation."""
    unknown = sorted(set(form.fields) - {"name", "description", "auto_segments"})
    if unknown:
        raise _bad(f"unknown form field {unknown[0]!r}", field=unknown[0], type_="extra_forbidden")
    auto = _flag(form.fields, "auto_segments", True)
    coords = read_route_file(form.upload, form.limit)
    try:
        data = RouteCreate(
            name=form.fields.get("name", ""),
            description=form.fields.get("description", ""),
            geometry=LineString(type="LineString", coordinates=coords),
            auto_segments=auto,
        )
    except ValidationError as exc:
        raise invalid_from_validation(exc) from None
    return routes_service.create_route(session, data)


async def read_form(headers: Headers, body: bytes) -> tuple[RouteFile, dict[str, str]]:
    """The multipart form of an import request (already read within the size limit):
    the ``file`` part and the text fields."""
    ctype = headers.get("content-type", "")
    if not ctype.lower().startswith("multipart/form-data"):
        raise UnsupportedMediaTypeError(
            f"Content-Type {ctype.split(';')[0]!r}: send multipart/form-data with a file"
        )

    async def stream() -> AsyncGenerator[bytes, None]:
        yield body

    try:
        form = await MultiPartParser(
            headers, stream(), max_files=1, max_fields=5, max_part_size=64 * 1024
        ).parse()
    except MultiPartException as exc:
        raise _bad(f"the form is not valid multipart: {exc.message}", field="body") from None
    try:
        upload = form.get("file")
        if upload is None or isinstance(upload, str):
            raise _bad("the form has no file part named 'file'", type_="missing")
        data = await upload.read()
        fields = {k: v for k, v in form.multi_items() if isinstance(v, str)}
        return RouteFile(upload.filename or "", data), fields
    finally:
        await form.close()
