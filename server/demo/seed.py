"""Seed the demo world into the database: log-ins, trucks, routes and treatment segments.

Seeding goes through the server's own services, as an admin and an operator would
through the API. It is idempotent: a second run keeps what exists and only issues new
truck tokens (a token is shown once, so the demo needs fresh ones for its trucks).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from domain.units import KG_PER_LB, M_PER_MI
from domain.upload import EARLIEST_TIME
from domain.vocabulary import ApplicatorKind, SegmentKind
from server.demo.world import ROUTES, DemoRoute
from server.models import Truck, User
from server.models.material import TruckSpreadRate
from server.models.users import Role
from server.schemas.material import SpreadRateIn
from server.schemas.routes import LineString, RouteCreate, SegmentIn
from server.schemas.trucks import TruckCreate
from server.schemas.users import UserCreate
from server.services import material, route_publish
from server.services import routes as route_service
from server.services import trucks as truck_service
from server.services import users as user_service

DEMO_LOGINS: tuple[tuple[str, str, Role], ...] = (
    ("admin", "demo-admin", Role.ADMIN),
    ("operator", "demo-operator", Role.OPERATOR),
    ("supervisor", "demo-supervisor", Role.SUPERVISOR),
)
"""(username, password, role) of the demo's log-ins: for the demo only."""


@dataclass(frozen=True)
class SeededTruck:
    route: DemoRoute
    truck_db_id: int
    token: str


def _ensure_users(session: Session) -> None:
    existing = set(session.scalars(select(User.username)))
    for username, password, role in DEMO_LOGINS:
        if username not in existing:
            user_service.create_user(
                session, UserCreate(username=username, password=password, role=role)
            )


def _ensure_truck(session: Session, route: DemoRoute) -> tuple[int, str]:
    truck = session.scalars(select(Truck).where(Truck.name == route.truck_id)).first()
    if truck is None:
        created = truck_service.create_truck(
            session,
            TruckCreate(
                name=route.truck_id,
                applicator_kind=ApplicatorKind(route.applicator),
                wheel_to_applicator_m=6.0,
            ),
        )
    else:
        created = truck_service.rotate_token(session, truck.id)
    return created.id, created.token


DEMO_SALT_LB_PER_LANE_MI = 250.0
"""the demo trucks' rock salt rate, a common winter rate (about 70 kg per lane-km)"""


def _ensure_spread_rate(session: Session, truck_db_id: int) -> None:
    """Salt at the demo rate, in force since long before any run (issue 18)."""
    if session.scalars(
        select(TruckSpreadRate).where(TruckSpreadRate.truck_id == truck_db_id)
    ).first():
        return
    rate = DEMO_SALT_LB_PER_LANE_MI * KG_PER_LB / (M_PER_MI / 1000)
    data = SpreadRateIn(material="salt", kg_per_lane_km=round(rate, 2), valid_from=EARLIEST_TIME)
    material.set_rate(session, truck_db_id, data, "demo seed", datetime.now(UTC))


def _ensure_route(session: Session, route: DemoRoute, truck_db_id: int) -> None:
    if any(r.name == route.name for r in route_service.list_routes(session).items):
        return
    coords = [[lon, lat, elev] for lat, lon, elev in route.polyline()]
    created = route_service.create_route(
        session,
        RouteCreate(
            name=route.name,
            description=route.description,
            geometry=LineString(coordinates=coords),
            auto_segments=True,
            truck_ids=[truck_db_id],
        ),
    )
    for mark in route.marked:
        route_service.add_segment(
            session,
            created.id,
            SegmentIn(
                kind=SegmentKind(mark.kind),
                start_m=mark.start_m,
                end_m=mark.end_m,
                params={"note": mark.note} if mark.note else {},
            ),
        )
    route_publish.publish(session, created.id, "demo seed")


def seed_demo(session: Session, routes: tuple[DemoRoute, ...] = ROUTES) -> list[SeededTruck]:
    """Create (or refresh) the demo log-ins, trucks and routes; the trucks with new tokens."""
    _ensure_users(session)
    seeded = []
    for route in routes:
        truck_db_id, token = _ensure_truck(session, route)
        _ensure_route(session, route, truck_db_id)
        _ensure_spread_rate(session, truck_db_id)
        seeded.append(SeededTruck(route, truck_db_id, token))
    session.commit()
    return seeded
