"""Cross-calibration of the fleet's wheels; accepting a truck's correction (admins)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Annotated

from fastapi import APIRouter, Depends, Query, status

from server.auth import Admin, Reader
from server.deps import SessionDep, SettingsDep
from server.errors import problem_responses
from server.routers.maps import Fresh
from server.schemas.fields import Id, Time
from server.schemas.fleet_calibration import (
    CorrectionAccept,
    FlaggedWheel,
    FleetCalibration,
    WheelCorrectionOut,
)
from server.services import fleet_calibration, wheel_corrections
from server.services.fleet_calibration import CalibrationConfig
from server.services.friction_map import Window

router = APIRouter(prefix="/api/v1/fleet/calibration", tags=["fleet calibration"])

DEFAULT_WINDOW = timedelta(days=7)
MAX_WINDOW_DAYS = 31.0


def calibration_window(
    since: Annotated[
        Time | None, Query(description="window start (ISO 8601); default: until − 7 days")
    ] = None,
    until: Annotated[Time | None, Query(description="window end (exclusive); default: now")] = None,
) -> Window:
    end = until or datetime.now(UTC)
    return wheel_corrections.check_window(since or end - DEFAULT_WINDOW, end, MAX_WINDOW_DAYS)


CalibrationWindow = Annotated[Window, Depends(calibration_window)]


@router.get(
    "",
    response_model=FleetCalibration,
    summary="Each wheel's bias and gain against the fleet, from passes over shared road",
    description="Passes of different trucks over the same road piece within one time bucket "
    "(FRICTIONMAP_FLEET_CALIBRATION_BUCKET_S) and with no treatment between them must read "
    "the same μ; a robust (Huber) fixed-effects fit over pieces × buckets gives each "
    "wheel (truck × calibration id) its bias and gain with 95 % bootstrap intervals, and "
    "flags a drifting one. The window is at most 31 days.",
    responses=problem_responses(401, 403, 422),
)
def get_calibration(
    _: Reader, __: Fresh, session: SessionDep, settings: SettingsDep, window: CalibrationWindow
) -> FleetCalibration:
    return fleet_calibration.calibrate(session, window, CalibrationConfig.from_settings(settings))


@router.get(
    "/flagged",
    response_model=list[FlaggedWheel],
    summary="The trucks whose current wheel is flagged (for the map and alerts)",
    responses=problem_responses(401, 403, 422),
)
def get_flagged(
    _: Reader, __: Fresh, session: SessionDep, settings: SettingsDep, window: CalibrationWindow
) -> list[FlaggedWheel]:
    return fleet_calibration.flagged_trucks(
        session, window, CalibrationConfig.from_settings(settings)
    )


@router.get(
    "/corrections",
    response_model=list[WheelCorrectionOut],
    summary="Accepted wheel corrections, newest first (the record of who accepted what)",
    responses=problem_responses(401, 403, 422),
)
def list_corrections(
    _: Reader,
    session: SessionDep,
    truck_id: Annotated[Id | None, Query(description="only this truck's")] = None,
) -> list[WheelCorrectionOut]:
    return wheel_corrections.history(session, truck_id)


@router.post(
    "/trucks/{truck_id}/accept",
    response_model=WheelCorrectionOut,
    status_code=status.HTTP_201_CREATED,
    summary="Accept the fleet's estimate of a truck's wheel as its correction",
    description="Refits the window, takes the truck's current wheel and records its "
    "correction; the truck's route package carries it from then on, the truck applies it "
    "and stamps its data with the correction's new calibration id. 409 when the estimate "
    "rests on too few pairs.",
    responses=problem_responses(401, 403, 404, 409, 422),
)
def accept_correction(
    truck_id: Id,
    data: CorrectionAccept,
    admin: Admin,
    __: Fresh,
    session: SessionDep,
    settings: SettingsDep,
) -> WheelCorrectionOut:
    window = wheel_corrections.check_window(data.since, data.until, MAX_WINDOW_DAYS)
    return wheel_corrections.accept(
        session, truck_id, window, CalibrationConfig.from_settings(settings), admin.name
    )


@router.delete(
    "/trucks/{truck_id}/correction",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Withdraw the truck's accepted correction (recorded; the truck drops it)",
    responses=problem_responses(401, 403, 404, 422),
)
def revoke_correction(truck_id: Id, admin: Admin, session: SessionDep) -> None:
    wheel_corrections.revoke(session, truck_id, admin.name)
