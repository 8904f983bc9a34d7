"""Material accounting: trucks' spread rates, and what the fleet laid where (issue 18)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Response, status
from sqlalchemy.orm import Session

from server.auth import Admin, Reader
from server.deps import ReadSessionDep, SessionDep, SettingsDep
from server.errors import problem_responses
from server.routers.maps import FreshMaterial, WindowDep
from server.schemas.fields import Id
from server.schemas.material import MaterialReport, SpreadRateIn, SpreadRateOut
from server.services import material
from server.services.friction_map import Window
from server.settings import Settings

router = APIRouter(prefix="/api/v1", tags=["material"])


@router.get(
    "/trucks/{truck_id}/spread-rates",
    response_model=list[SpreadRateOut],
    summary="A truck's spread rates, oldest first (each holds until the next)",
    responses=problem_responses(401, 403, 404, 422),
)
def list_spread_rates(truck_id: Id, _: Reader, session: SessionDep) -> list[SpreadRateOut]:
    return material.list_rates(session, truck_id)


@router.post(
    "/trucks/{truck_id}/spread-rates",
    response_model=SpreadRateOut,
    status_code=status.HTTP_201_CREATED,
    summary="Set a truck's spread rate (kg per lane-km of a material) from a time on",
    description="The rate holds from `valid_from` (default now) until the truck's next "
    "rate, so passes made before keep the rate they were made with. A rate the spreader "
    "controller reports with an observation wins over this one.",
    responses=problem_responses(401, 403, 404, 409, 422),
)
def set_spread_rate(
    truck_id: Id, data: SpreadRateIn, who: Admin, session: SessionDep
) -> SpreadRateOut:
    return material.set_rate(session, truck_id, data, who.name, datetime.now(UTC))


@dataclass(frozen=True)
class FleetQuery:
    """The window (the shift) and the optional truck and route of a fleet report."""

    window: Window
    truck_id: int | None
    route_id: int | None


def fleet_query(
    window: WindowDep,
    truck_id: Annotated[Id | None, Query(description="only this truck")] = None,
    route_id: Annotated[Id | None, Query(description="only this route")] = None,
) -> FleetQuery:
    material.check_window(window)
    return FleetQuery(window, truck_id, route_id)


FleetQueryDep = Annotated[FleetQuery, Depends(fleet_query)]


def csv_response(body: str, filename: str) -> Response:
    return Response(
        body,
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


def _report(session: Session, settings: Settings, q: FleetQuery) -> dict[str, Any]:
    return material.material_report(
        session, q.window, settings.mu_threshold, truck_id=q.truck_id, route_id=q.route_id
    )


@router.get(
    "/fleet/material",
    response_model=MaterialReport,
    summary="Material laid per truck, route and material in a window (a shift)",
    description="Lane-km treated and kg of material per truck, route and material: on "
    "road below the μ threshold, on treatment segments, and wasted on high-μ road outside "
    "every segment, against an always-on applicator for the same passes. The window is "
    "the shift (`since`..`until`, default the last 24 h, at most 31 days); see docs/maps.md.",
    responses=problem_responses(401, 403, 422),
)
def get_material(
    _: Reader, __: FreshMaterial, session: ReadSessionDep, settings: SettingsDep, q: FleetQueryDep
) -> dict[str, Any]:
    return _report(session, settings, q)


@router.get(
    "/fleet/material.csv",
    summary="The material figures as CSV, in the server's units (lb, lane-miles by default)",
    responses={200: {"content": {"text/csv": {}}}, **problem_responses(401, 403, 422)},
)
def get_material_csv(
    _: Reader, __: FreshMaterial, session: ReadSessionDep, settings: SettingsDep, q: FleetQueryDep
) -> Response:
    body = material.material_csv(_report(session, settings, q), settings.units)
    return csv_response(body, material.csv_filename(q.window))
