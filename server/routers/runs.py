"""Runs and a run's track (GeoJSON with its μ profile)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from server.auth import Reader
from server.deps import ReadSessionDep
from server.errors import problem_responses
from server.schemas.fields import BigId, Id, Offset, Time
from server.schemas.runs import RunOut, RunPage, TrackFeature
from server.services import runs as run_service

router = APIRouter(prefix="/api/v1/runs", tags=["runs"])


@router.get(
    "",
    response_model=RunPage,
    summary="List runs, newest first",
    responses=problem_responses(401, 403, 422),
)
def list_runs(
    _: Reader,
    session: ReadSessionDep,
    truck_id: Annotated[Id | None, Query(description="only this truck's runs")] = None,
    since: Annotated[Time | None, Query(description="runs that end at or after")] = None,
    until: Annotated[Time | None, Query(description="runs that start at or before")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[Offset, Query()] = 0,
) -> RunPage:
    return run_service.list_runs(
        session, truck_id=truck_id, since=since, until=until, limit=limit, offset=offset
    )


@router.get(
    "/{run_id}",
    response_model=RunOut,
    summary="One run",
    responses=problem_responses(401, 403, 404, 422),
)
def get_run(run_id: BigId, _: Reader, session: ReadSessionDep) -> RunOut:
    return run_service.get_run(session, run_id)


@router.get(
    "/{run_id}/track",
    response_model=TrackFeature,
    summary="A run's track as a GeoJSON Feature with its μ profile",
    description="A LineString in device-time order (late batches included in place), with "
    "`properties.coordinateProperties` giving t, distance_m, mu, speed_mps and "
    "applicator_on per vertex.",
    responses=problem_responses(401, 403, 404, 422),
)
def get_track(run_id: BigId, _: Reader, session: ReadSessionDep) -> TrackFeature:
    return run_service.track(session, run_id)
