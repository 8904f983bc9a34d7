"""Runs and a run's track with its μ profile, always in device-time order."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import func, select, text
from sqlalchemy.orm import Session

from server.errors import NotFoundError
from server.models import Run, Truck
from server.schemas.runs import (
    LineStringGeometry,
    MuProfile,
    RunOut,
    RunPage,
    TrackFeature,
    TrackProperties,
)


def _run_out(run: Run, truck_name: str) -> RunOut:
    return RunOut(
        id=run.id,
        truck_id=run.truck_id,
        truck_name=truck_name,
        client_run_id=run.client_run_id,
        calibration_id=run.calibration_id,
        started_at=run.started_at,
        ended_at=run.ended_at,
        observation_count=run.observation_count,
        event_count=run.event_count,
        first_received_at=run.first_received_at,
        last_received_at=run.last_received_at,
    )


def list_runs(
    session: Session,
    *,
    truck_id: int | None,
    since: datetime | None,
    until: datetime | None,
    limit: int,
    offset: int,
) -> RunPage:
    """Runs overlapping [since, until], newest first."""
    where = []
    if truck_id is not None:
        where.append(Run.truck_id == truck_id)
    if since is not None:
        where.append(Run.ended_at >= since)
    if until is not None:
        where.append(Run.started_at <= until)
    total = session.scalar(select(func.count()).select_from(Run).where(*where)) or 0
    rows = session.execute(
        select(Run, Truck.name)
        .join(Truck, Truck.id == Run.truck_id)
        .where(*where)
        .order_by(Run.started_at.desc().nulls_last(), Run.id.desc())
        .limit(limit)
        .offset(offset)
    ).all()
    items = [_run_out(run, name) for run, name in rows]
    return RunPage(items=items, total=total, limit=limit, offset=offset)


def get_run(session: Session, run_id: int) -> RunOut:
    row = session.execute(
        select(Run, Truck.name).join(Truck, Truck.id == Run.truck_id).where(Run.id == run_id)
    ).first()
    if row is None:
        raise NotFoundError(f"no run {run_id}")
    return _run_out(*row)


_TRACK_SQL = text(
    "SELECT ST_X(geom) AS lon, ST_Y(geom) AS lat, t, mu, speed_mps, applicator_on, "
    "COALESCE(ST_Distance(geom::geography, "
    "  lag(geom) OVER (ORDER BY t)::geography), 0) AS step_m "
    "FROM observations WHERE run_id = :run AND t BETWEEN :start AND :end ORDER BY t"
)


def track(session: Session, run_id: int) -> TrackFeature:
    """The run's track as a GeoJSON LineString with per-vertex μ, time and distance."""
    run = get_run(session, run_id)
    rows = (
        session.execute(_TRACK_SQL, {"run": run_id, "start": run.started_at, "end": run.ended_at})
        .mappings()
        .all()
        if run.started_at is not None
        else []
    )
    distance, distances = 0.0, []
    for r in rows:
        distance += float(r["step_m"])
        distances.append(distance)
    mus = [float(r["mu"]) for r in rows]
    geometry = (
        LineStringGeometry(coordinates=[(float(r["lon"]), float(r["lat"])) for r in rows])
        if len(rows) >= 2
        else None
    )
    return TrackFeature(
        geometry=geometry,
        properties=TrackProperties(
            run_id=run.id,
            truck_id=run.truck_id,
            started_at=run.started_at,
            ended_at=run.ended_at,
            observation_count=len(rows),
            length_m=distance,
            mu_min=min(mus, default=None),
            mu_mean=sum(mus) / len(mus) if mus else None,
            coordinateProperties=MuProfile(
                t=[r["t"] for r in rows],
                distance_m=distances,
                mu=mus,
                speed_mps=[r["speed_mps"] for r in rows],
                applicator_on=[r["applicator_on"] for r in rows],
            ),
        ),
    )
