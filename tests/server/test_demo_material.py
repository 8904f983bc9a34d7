"""The demo's trucks spread salt at a known rate, so the demo shows material figures."""

from __future__ import annotations

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session

from domain.units import KG_PER_LB, M_PER_MI
from server.demo.seed import DEMO_SALT_LB_PER_LANE_MI, seed_demo
from server.demo.world import ROUTES
from server.models.material import TruckSpreadRate


def test_demo_trucks_get_one_salt_rate_however_often_seeded(session: Session) -> None:
    seed_demo(session, ROUTES[:2])
    seed_demo(session, ROUTES[:2])
    rates = session.scalars(select(TruckSpreadRate)).all()
    assert len(rates) == 2
    lb_per_lane_mi = DEMO_SALT_LB_PER_LANE_MI
    for r in rates:
        assert r.material == "salt" and r.lanes == 1
        back = r.kg_per_lane_km / KG_PER_LB * (M_PER_MI / 1000)
        assert back == pytest.approx(lb_per_lane_mi, abs=0.05)
