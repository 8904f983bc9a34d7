"""The demo's trucks show one drifting wheel (issue 18): its seeded history, calibrated."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from fastapi import FastAPI
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.demo.history import DRIFT_MU, DRIFTING_TRUCK, ROUNDS, seed_wheel_history
from server.demo.seed import seed_demo
from server.demo.world import ROUTES
from server.services import fleet_calibration, map_refresh
from server.services.friction_map import Window
from server.settings import Settings


def test_the_demo_fleet_flags_exactly_its_drifting_wheel(
    app: FastAPI, session: Session, settings: Settings
) -> None:
    seeded = seed_demo(session, ROUTES)
    now = datetime.now(UTC)
    engine = app.state.session_factory.kw["bind"]
    assert seed_wheel_history(session, engine, seeded, now) == ROUNDS * len(ROUTES)
    assert seed_wheel_history(session, engine, seeded, now) == 0  # once
    map_refresh.refresh_pending(session, settings.mu_threshold)
    window = Window(now - timedelta(days=7), now)
    [flagged] = fleet_calibration.flagged_trucks(session, window)
    assert flagged.truck_name == DRIFTING_TRUCK
    assert flagged.bias_mu == pytest.approx(DRIFT_MU, abs=0.01)
    result = fleet_calibration.calibrate(session, window, fleet_calibration.CalibrationConfig())
    assert {w.truck_name for w in result.wheels} == {r.truck_id for r in ROUTES}
    others = [w for w in result.wheels if w.truck_name != DRIFTING_TRUCK]
    assert all(abs(w.bias_mu) < 0.01 and not w.flagged for w in others)
    # the history adds no slippery spot (the road stays above the threshold)
    assert session.execute(text("SELECT count(*) FROM slippery_spots")).scalar() == 0
