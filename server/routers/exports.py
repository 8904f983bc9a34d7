"""Exports of a run and of a friction-map window: GeoJSON, CSV, GPX."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response

from server.auth import Reader
from server.deps import ReadSessionDep, SettingsDep
from server.errors import problem_responses
from server.routers.maps import BBoxDep, Fresh, WindowDep
from server.schemas.fields import BigId
from server.services.map_exports import MEDIA_TYPES, ExportFormat, export_map, export_run

router = APIRouter(prefix="/api/v1/maps", tags=["exports"])

_SCHEMAS: dict[ExportFormat, dict[str, Any]] = {
    ExportFormat.GEOJSON: {
        "type": "object",
        "description": "a GeoJSON FeatureCollection (RFC 7946) of Point or LineString features",
        "required": ["type", "features"],
        "properties": {
            "type": {"const": "FeatureCollection"},
            "features": {"type": "array", "items": {"type": "object"}},
        },
    }
}
"""CSV and GPX are text; GeoJSON is a JSON object."""
_CONTENT: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "the export as a file",
        "content": {
            m.split(";")[0]: {"schema": _SCHEMAS.get(fmt, {"type": "string"})}
            for fmt, m in MEDIA_TYPES.items()
        },
    }
}


def _file(body: str, fmt: ExportFormat, name: str) -> Response:
    return Response(
        content=body,
        media_type=MEDIA_TYPES[fmt],
        headers={"Content-Disposition": f'attachment; filename="{name}.{fmt.value}"'},
    )


@router.get(
    "/runs/{run_id}/export.{fmt}",
    summary="A run's observations as GeoJSON points, CSV rows or a GPX track (μ as extension)",
    description="CSV speaks the server's display units (FRICTIONMAP_UNITS): `speed_mph`, "
    "`alt_ft` (us) or `speed_kmh`, `alt_m` (metric); GeoJSON and GPX are SI (m, m/s).",
    response_class=Response,
    responses={**_CONTENT, **problem_responses(401, 403, 404, 422)},
)
def get_run_export(
    run_id: BigId, fmt: ExportFormat, _: Reader, session: ReadSessionDep, settings: SettingsDep
) -> Response:
    return _file(export_run(session, run_id, fmt, settings.units), fmt, f"run-{run_id}")


@router.get(
    "/export.{fmt}",
    summary="The friction map's pieces in a window (and bbox) as GeoJSON, CSV or GPX",
    description="CSV has one row per piece at its middle, `start_ft`/`end_ft` (us) or "
    "`start_m`/`end_m` (metric) along the route (FRICTIONMAP_UNITS); GPX one track per "
    "route, one track segment per piece, with the latest μ as extension; GeoJSON is SI.",
    response_class=Response,
    responses={**_CONTENT, **problem_responses(401, 403, 422)},
)
def get_map_export(
    fmt: ExportFormat,
    _: Reader,
    __: Fresh,
    session: ReadSessionDep,
    window: WindowDep,
    bbox: BBoxDep,
    settings: SettingsDep,
) -> Response:
    return _file(export_map(session, window, bbox, fmt, settings.units), fmt, "friction-map")
