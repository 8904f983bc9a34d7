"""Proof of treatment: the shift report per route and truck, as JSON, CSV and a page."""

from __future__ import annotations

from typing import Any
from urllib.parse import urlencode

from fastapi import APIRouter, Request, Response
from fastapi.responses import HTMLResponse
from sqlalchemy.orm import Session

from server.auth import Reader
from server.deps import SessionDep, SettingsDep
from server.errors import problem_responses
from server.routers.maps import REFRESH_BUDGET_S, Fresh
from server.routers.material import FleetQuery, FleetQueryDep, csv_response
from server.routers.pages import _login_redirect
from server.schemas.shift_report import ShiftReport
from server.services import map_refresh, shift_report
from server.services.pages import page_user
from server.settings import Settings

router = APIRouter(tags=["material"])


def _report(session: Session, settings: Settings, q: FleetQuery) -> dict[str, Any]:
    return shift_report.shift_report(
        session, q.window, settings.mu_threshold, route_id=q.route_id, truck_id=q.truck_id
    )


@router.get(
    "/api/v1/fleet/shift-report",
    response_model=ShiftReport,
    summary="Proof of treatment: a shift's segments and low-μ stretches, when and by whom treated",
    description="Per route: every pass over each treatment segment with how much of it "
    "the truck's material covered, and every low-μ stretch with its truck, detection "
    "time, treatment, time from detection to treatment and whether a later pass of the "
    "shift treated it. What it proves and what not: docs/maps.md.",
    responses=problem_responses(401, 403, 422),
)
def get_shift_report(
    _: Reader, __: Fresh, session: SessionDep, settings: SettingsDep, q: FleetQueryDep
) -> dict[str, Any]:
    return _report(session, settings, q)


@router.get(
    "/api/v1/fleet/shift-report.csv",
    summary="The shift report as CSV (one row per segment pass and low-μ stretch)",
    responses={200: {"content": {"text/csv": {}}}, **problem_responses(401, 403, 422)},
)
def get_shift_report_csv(
    _: Reader, __: Fresh, session: SessionDep, settings: SettingsDep, q: FleetQueryDep
) -> Response:
    body = shift_report.report_csv(_report(session, settings, q), settings.units)
    return csv_response(body, shift_report.filename(q.window, "csv"))


@router.get("/pages/shift-report.html", response_class=HTMLResponse, include_in_schema=False)
def shift_report_page(request: Request, session: SessionDep, q: FleetQueryDep) -> Response:
    """The shift report as a page for printing (signed-in users)."""
    if page_user(request) is None:
        return _login_redirect(request)
    settings: Settings = request.app.state.settings
    map_refresh.refresh_pending(session, settings.mu_threshold, budget_s=REFRESH_BUDGET_S)
    query = {"since": q.window.since.isoformat(), "until": q.window.until.isoformat()}
    query.update({k: str(v) for k, v in (("route_id", q.route_id), ("truck_id", q.truck_id)) if v})
    csv_href = "/api/v1/fleet/shift-report.csv?" + urlencode(query)
    return HTMLResponse(
        shift_report.report_html(_report(session, settings, q), settings.units, csv_href),
        headers={"Cache-Control": "no-store"},
    )
