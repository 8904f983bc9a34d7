"""Trucks: create with a token shown once, rotate it, list the fleet with last state."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.errors import ConflictError, InvalidInputError, NotFoundError
from server.models import Route, Truck
from server.schemas.trucks import (
    Position,
    TruckCreate,
    TruckCreated,
    TruckOut,
    TruckState,
    TruckUpdate,
)
from server.security import new_truck_token, token_digest


def _check_route(session: Session, route_id: int | None) -> None:
    if route_id is not None and session.get(Route, route_id) is None:
        raise InvalidInputError(f"route_id: no route {route_id}")


def _commit_unique_name(session: Session, name: str) -> None:
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise ConflictError(f"a truck named {name!r} exists") from None


def create_truck(session: Session, data: TruckCreate) -> TruckCreated:
    _check_route(session, data.route_id)
    token = new_truck_token()
    truck = Truck(
        name=data.name,
        applicator_kind=data.applicator_kind.value,
        wheel_to_applicator_m=data.wheel_to_applicator_m,
        applicator_delay_s=data.applicator_delay_s,
        drop_height_m=data.drop_height_m,
        route_id=data.route_id,
        token_sha256=token_digest(token),
    )
    session.add(truck)
    _commit_unique_name(session, data.name)
    return TruckCreated(**get_truck(session, truck.id).model_dump(), token=token)


def rotate_token(session: Session, truck_id: int) -> TruckCreated:
    """A new token for the truck; the old one stops working at once."""
    truck = session.get(Truck, truck_id)
    if truck is None:
        raise NotFoundError(f"no truck {truck_id}")
    token = new_truck_token()
    truck.token_sha256 = token_digest(token)
    truck.token_created_at = datetime.now(UTC)
    session.commit()
    return TruckCreated(**get_truck(session, truck_id).model_dump(), token=token)


def update_truck(session: Session, truck_id: int, data: TruckUpdate) -> TruckOut:
    truck = session.get(Truck, truck_id)
    if truck is None:
        raise NotFoundError(f"no truck {truck_id}")
    changes = data.model_dump(exclude_unset=True)
    if "route_id" in changes:
        _check_route(session, changes["route_id"])
    for key, value in changes.items():
        setattr(truck, key, value.value if key == "applicator_kind" else value)
    _commit_unique_name(session, truck.name)
    return get_truck(session, truck_id)


def _select_trucks() -> Any:
    return select(
        Truck,
        func.ST_X(Truck.last_position).label("lon"),
        func.ST_Y(Truck.last_position).label("lat"),
    )


def _truck_out(truck: Truck, lon: float | None, lat: float | None, now: datetime) -> TruckOut:
    age = (now - truck.last_report_at).total_seconds() if truck.last_report_at else None
    return TruckOut(
        id=truck.id,
        name=truck.name,
        applicator_kind=truck.applicator_kind,
        wheel_to_applicator_m=truck.wheel_to_applicator_m,
        applicator_delay_s=truck.applicator_delay_s,
        drop_height_m=truck.drop_height_m,
        route_id=truck.route_id,
        is_active=truck.is_active,
        created_at=truck.created_at,
        state=TruckState(
            position=Position(lat=lat, lon=lon) if lat is not None and lon is not None else None,
            position_time=truck.last_position_time,
            mu=truck.last_mu,
            speed_mps=truck.last_speed_mps,
            heading_deg=truck.last_heading_deg,
            applicator_on=truck.last_applicator_on,
            applicator_reason=truck.last_applicator_reason,
            last_report_at=truck.last_report_at,
            last_report_age_s=age,
        ),
    )


def list_trucks(session: Session) -> list[TruckOut]:
    now = datetime.now(UTC)
    rows = session.execute(_select_trucks().order_by(Truck.name)).all()
    return [_truck_out(r.Truck, r.lon, r.lat, now) for r in rows]


def get_truck(session: Session, truck_id: int) -> TruckOut:
    row = session.execute(_select_trucks().where(Truck.id == truck_id)).first()
    if row is None:
        raise NotFoundError(f"no truck {truck_id}")
    return _truck_out(row.Truck, row.lon, row.lat, datetime.now(UTC))
