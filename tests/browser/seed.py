"""Seed the browser tests' database through the server's own services and its upload API.

Users and trucks are made with ``server.services`` (as the admin CLI does); observations
arrive the way a truck sends them, as upload batches over HTTP with the truck's token.

The seeded run drives east 600 m, turns north on an arc of radius 150 m and drives
north 500 m. It crosses an icy stretch (μ 0.15) twice: once with the applicator off
(an untreated slippery spot) and once with it on (treated).
"""

from __future__ import annotations

import math
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta

import httpx
from sqlalchemy.orm import Session

from server.db import make_engine, make_session_factory
from server.models import Role
from server.schemas.trucks import TruckCreate
from server.schemas.users import UserCreate
from server.services import trucks as truck_service
from server.services import users as user_service

ORIGIN_LAT, ORIGIN_LON = 44.9500, -93.1000
PASSWORD = "correct-horse-battery"
R_EARTH_M = 6_371_008.8


@dataclass
class Seeded:
    users: dict[str, str] = field(default_factory=dict)  # role -> username
    truck_ids: list[int] = field(default_factory=list)
    truck_names: list[str] = field(default_factory=list)
    run_ids: list[int] = field(default_factory=list)
    untreated_spot_m: tuple[float, float] = (0.0, 0.0)
    """(start, end) distance along the run of the untreated icy stretch."""
    tokens: list[str] = field(default_factory=list)
    """the trucks' upload tokens, in truck_ids order"""
    route_id: int | None = None
    """a route made from the first run (``seed_route``), so the map has road pieces"""


def _offset(north_m: float, east_m: float) -> tuple[float, float]:
    lat = ORIGIN_LAT + math.degrees(north_m / R_EARTH_M)
    lon = ORIGIN_LON + math.degrees(east_m / (R_EARTH_M * math.cos(math.radians(ORIGIN_LAT))))
    return lat, lon


def road_track(step_m: float = 10.0) -> list[tuple[float, float, float, float]]:
    """(distance_m, north_m, east_m, heading_deg) along straight-arc-straight."""
    out: list[tuple[float, float, float, float]] = []
    straight1, radius, straight2 = 600.0, 150.0, 500.0
    arc = math.pi / 2 * radius
    total = straight1 + arc + straight2
    d = 0.0
    while d <= total:
        if d <= straight1:
            n, e, h = 0.0, d, 90.0
        elif d <= straight1 + arc:
            a = (d - straight1) / radius  # turning left from east to north
            n, e = radius * (1 - math.cos(a)), straight1 + radius * math.sin(a)
            h = 90.0 - math.degrees(a)
        else:
            n, e, h = radius + (d - straight1 - arc), straight1 + radius, 0.0
        out.append((d, n, e, h % 360))
        d += step_m
    return out


def _observations(
    start: datetime, speed_mps: float
) -> tuple[list[dict[str, object]], tuple[float, float]]:
    icy_untreated = (200.0, 350.0)
    icy_treated = (1000.0, 1100.0)
    obs: list[dict[str, object]] = []
    for d, n, e, h in road_track():
        lat, lon = _offset(n, e)
        t = start + timedelta(seconds=d / speed_mps)
        untreated = icy_untreated[0] <= d <= icy_untreated[1]
        treated = icy_treated[0] <= d <= icy_treated[1]
        on = treated or (icy_treated[0] - 30 <= d <= icy_treated[1] + 30)
        obs.append(
            {
                "t": t.isoformat(),
                "fix_time": t.isoformat(),
                "lat": lat,
                "lon": lon,
                "mu": 0.15 if (untreated or treated) else 0.78,
                "speed_mps": speed_mps,
                "heading_deg": h,
                "applicator_on": on,
                "applicator_reason": "friction" if on else "none",
            }
        )
    return obs, icy_untreated


def _parallel_road(obs: list[dict[str, object]]) -> list[dict[str, object]]:
    """The second truck: on good road 300 m south of the first, eastbound, applicator off."""
    dlat = math.degrees(-300.0 / R_EARTH_M)
    return [
        {
            **o,
            "lat": float(o["lat"]) + dlat,
            "mu": 0.7,
            "applicator_on": False,  # type: ignore[arg-type]
            "applicator_reason": "none",
        }
        for o in obs
    ]


def upload_run(
    base_url: str, token: str, run_id: str, observations: list[dict[str, object]]
) -> int:
    """POST the observations in batches of 50, as the truck's uplink would; the server's run id."""
    server_run = -1
    with httpx.Client(base_url=base_url, headers={"Authorization": f"Bearer {token}"}) as client:
        for i in range(0, len(observations), 50):
            batch = {
                "batch_id": str(uuid.uuid4()),
                "run_id": run_id,
                "calibration_id": "cal-test",
                "observations": observations[i : i + 50],
            }
            response = client.post("/api/v1/uploads", json=batch)
            assert response.status_code == 201, response.text
            server_run = int(response.json()["run_id"])
    return server_run


def seed(database_url: str, base_url: str) -> Seeded:
    engine = make_engine(database_url, pool_size=1)
    seeded = Seeded()
    try:
        with make_session_factory(engine)() as session:
            _users(session, seeded)
            tokens = _trucks(session, seeded)
    finally:
        engine.dispose()
    seeded.tokens = tokens
    start = datetime.now(UTC) - timedelta(minutes=20)
    obs, spot = _observations(start, speed_mps=10.0)
    seeded.untreated_spot_m = spot
    seeded.run_ids.append(upload_run(base_url, tokens[0], "run-001", obs))
    seeded.run_ids.append(upload_run(base_url, tokens[1], "run-101", _parallel_road(obs[:40])))
    return seeded


def seed_route(base_url: str, seeded: Seeded) -> int:
    """As an operator would: a route from the first run, driven by the first truck."""
    with httpx.Client(base_url=base_url) as client:
        login = {"username": seeded.users["operator"], "password": PASSWORD}
        assert client.post("/api/v1/auth/login", json=login).status_code == 200
        body = {
            "run_id": seeded.run_ids[0],
            "name": "Seeded route",
            "truck_ids": [seeded.truck_ids[0]],
        }
        response = client.post("/api/v1/routes/from-run", json=body)
        assert response.status_code == 201, response.text
        seeded.route_id = int(response.json()["id"])
    return seeded.route_id


def spot_centre(seeded: Seeded) -> tuple[float, float]:
    """(lat, lon) of the middle of the untreated icy stretch."""
    mid = sum(seeded.untreated_spot_m) / 2
    _, n, e, _ = min(road_track(), key=lambda p: abs(p[0] - mid))
    return _offset(n, e)


ICE_COLOR = "#7b0a2a"
"""the legend's colour for μ < 0.2 (domain/display.py)"""


def _users(session: Session, seeded: Seeded) -> None:
    for role in (Role.OPERATOR, Role.SUPERVISOR):
        name = f"{role.value}1"
        user_service.create_user(session, UserCreate(username=name, password=PASSWORD, role=role))
        seeded.users[role.value] = name


def _trucks(session: Session, seeded: Seeded) -> list[str]:
    tokens = []
    for name in ("Plow 12", "Plow 7"):
        created = truck_service.create_truck(
            session,
            TruckCreate(name=name, applicator_kind="zero_velocity", wheel_to_applicator_m=4.5),
        )
        seeded.truck_ids.append(created.id)
        seeded.truck_names.append(name)
        tokens.append(created.token)
    return tokens
