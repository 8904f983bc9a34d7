"""The demo fleet's recent past: shared passes that show one drifting friction wheel.

Each demo truck drives its own route live, so the live data never put two wheels on one
road piece. The demo therefore seeds a short history: two days ago, on a frosty morning,
the whole fleet drove the first demo route in turn (two rounds, a few minutes apart),
and ``DRIFTING_TRUCK``'s wheel read ``DRIFT_MU`` high. The passes go through the upload
path's service (``server.services.ingest``), as a truck's batches do, so the fleet's
cross-calibration (``GET /api/v1/fleet/calibration``) flags that wheel in the demo.
The road stays above the μ threshold, so the history adds no slippery spot.
"""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta

import numpy as np
from sqlalchemy import Engine, text
from sqlalchemy.orm import Session

from domain.units import MPS_PER_MPH
from domain.upload import ObservationIn, UploadBatch
from server.demo.seed import SeededTruck
from server.demo.world import GEOD
from server.services import ingest
from server.services.copy_format import prepare_v1

DRIFTING_TRUCK = "plow-103"
DRIFT_MU = 0.07
"""The drifting wheel reads this much above the road's μ (the fleet's threshold: 0.05)."""
HISTORY_AGO = timedelta(days=2)
ROUNDS = 2
TRUCK_GAP_S = 180.0
"""One truck after the other on the shared road, this many seconds apart."""
OBSERVATION_PERIOD_S = 0.2
NOISE_MU = 0.02
RUN_PREFIX = "history-"


def _surface(round_no: int, s_m: np.ndarray) -> np.ndarray:
    """The road's μ in a round: one level per 50 m, frost to wet asphalt (0.5-0.85)."""
    rng = np.random.default_rng(2009 + round_no)
    levels = rng.uniform(0.5, 0.85, int(s_m.max() // 50) + 2)
    return levels[(s_m // 50).astype(int)]


def _pass(
    seeded: SeededTruck, road: SeededTruck, start: datetime, round_no: int, k: int
) -> UploadBatch:
    points = np.asarray(road.route.polyline())
    _, _, step_m = GEOD.inv(points[:-1, 1], points[:-1, 0], points[1:, 1], points[1:, 0])
    along = np.concatenate([[0.0], np.cumsum(step_m)])
    speed_mps = road.route.speed_mph * MPS_PER_MPH
    t_s = np.arange(0.0, along[-1] / speed_mps, OBSERVATION_PERIOD_S)
    s = t_s * speed_mps
    lat = np.interp(s, along, points[:, 0])
    lon = np.interp(s, along, points[:, 1])
    rng = np.random.default_rng(100 * round_no + k)
    drift = DRIFT_MU if seeded.route.truck_id == DRIFTING_TRUCK else 0.0
    name = f"frictionmap-demo/history/{seeded.route.truck_id}/{round_no}"
    mu = np.clip(_surface(round_no, s) + drift + rng.normal(0.0, NOISE_MU, s.size), 0.0, 1.5)
    return UploadBatch(
        batch_id=uuid.uuid5(uuid.NAMESPACE_URL, name),
        run_id=f"{RUN_PREFIX}{round_no}",
        observations=[
            ObservationIn(
                t=start + timedelta(seconds=float(t)),
                lat=float(a),
                lon=float(o),
                mu=round(float(m), 4),
                speed_mps=speed_mps,
            )
            for t, a, o, m in zip(t_s, lat, lon, mu, strict=True)
        ],
    )


def seed_wheel_history(
    session: Session, engine: Engine, seeded: list[SeededTruck], now: datetime | None = None
) -> int:
    """Store the history's passes once (a later start finds them); returns passes stored."""
    done = session.execute(
        text("SELECT count(*) FROM runs WHERE client_run_id LIKE :p"), {"p": RUN_PREFIX + "%"}
    ).scalar_one()
    if done or len(seeded) < 2:
        return 0
    now = now or datetime.now(UTC)
    t0 = (now - HISTORY_AGO).replace(hour=7, minute=0, second=0, microsecond=0)
    road = seeded[0]
    stored = 0
    for round_no in range(ROUNDS):
        for k, truck in enumerate(seeded):
            start = t0 + timedelta(hours=round_no, seconds=k * TRUCK_GAP_S)
            batch = _pass(truck, road, start, round_no, k)
            prepared = prepare_v1(batch, now, ingest.POSITION_CLOCK_TOLERANCE_S)
            ingest.store_batch(session, engine, truck.truck_db_id, prepared, now)
            stored += 1
    return stored
