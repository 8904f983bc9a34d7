"""The fleet's wheel correction end to end: real server over HTTP, real agent (issue 18).

Four trucks drive a shared route through the upload API; plow-17's wheel reads 0.08 high.
An admin accepts the fleet's estimate over HTTP; plow-17's agent downloads its route
package, applies the correction, drives and uploads: the server stores its μ corrected,
under the correction's new calibration id.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import numpy as np
import pytest
from sqlalchemy import Engine, text

from edge_agent.applicator import SimulatedApplicator
from edge_agent.runtime.build import build_agent
from edge_agent.runtime.config import load_config
from edge_agent.runtime.fleet import drain_uplink
from server.db import make_session_factory
from server.models import Role
from server.services import map_refresh
from server.settings import Settings
from tests.browser.conftest import LiveServer, run_live_server
from tests.edge_agent.test_runtime import FakeClock, Rig, drive
from tests.edge_agent.test_runtime_data import Drive
from tests.edge_agent.test_runtime_server import publish_route, write_config
from tests.server.calibration_fleet import Wheel, drive_round
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import route_line

START = datetime.now(UTC).replace(minute=0, second=0, microsecond=0) - timedelta(hours=8)
SECRET = "edge-test"
"""the key publish_route's accounts sign with"""
WHEELS = [Wheel("plow-a"), Wheel("plow-b"), Wheel("plow-c"), Wheel("plow-17", bias_mu=0.08)]


@pytest.fixture()
def fleet_server(settings: Settings) -> Iterator[LiveServer]:
    """The real server on a port (uvicorn in a thread: the app is built here, so a busy
    machine does not time out a subprocess's imports)."""
    yield from run_live_server(settings.model_copy(update={"secret_key": SECRET}))


@pytest.mark.slow
def test_accepted_correction_reaches_the_truck_and_its_data(
    tmp_path: Path, engine: Engine, fleet_server: LiveServer
) -> None:
    token, _ = publish_route(fleet_server, engine)  # type: ignore[arg-type]  # plow-17's
    factory = make_session_factory(engine)
    with factory() as session:
        accounts = Accounts(session, SECRET)
        headers = {w.name: accounts.headers(Role.TRUCK, w.name) for w in WHEELS[:3]}
        admin = accounts.headers(Role.ADMIN, "chief")
        operator = accounts.headers(Role.OPERATOR, "op-2")
        truck_id = int(
            session.execute(text("SELECT id FROM trucks WHERE name = 'plow-17'")).scalar_one()
        )
    headers["plow-17"] = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=fleet_server.base_url, timeout=30) as client:
        r = client.post(
            "/api/v1/routes",
            json={
                "name": "shared",
                "geometry": {"type": "LineString", "coordinates": route_line()},
            },
            headers=operator,
        )
        assert r.status_code == 201, r.text
        for k in range(3):
            drive_round(client, headers, WHEELS, START + timedelta(hours=k), k)
        with factory() as session:
            map_refresh.refresh_pending(session, 0.4)
        accepted = client.post(
            f"/api/v1/fleet/calibration/trucks/{truck_id}/accept",
            json={
                "since": iso(START - timedelta(minutes=1)),
                "until": iso(START + timedelta(hours=4)),
            },
            headers=admin,
        )
    assert accepted.status_code == 201, accepted.text
    corr = accepted.json()
    assert corr["gain"] * 0.68 + corr["offset_mu"] == pytest.approx(0.60, abs=0.015)

    run_dir = Drive(duration_s=6.0).write_run(tmp_path / "recorded")
    cfg = load_config(write_config(tmp_path, run_dir, fleet_server.base_url, token))
    agent = build_agent(cfg)  # downloads the package over HTTP
    assert agent.calibration_id == corr["calibration_id"]
    assert isinstance(agent.applicator, SimulatedApplicator)
    drive(Rig(agent, agent.applicator, agent.outbox, FakeClock(), run_dir), Drive(duration_s=6.0))
    drain_uplink(agent, 15.0)
    assert agent.outbox.backlog().records == 0

    with engine.connect() as conn:
        rows = conn.execute(
            text(
                "SELECT o.mu, o.calibration_id FROM observations o JOIN runs r ON r.id = o.run_id "
                "WHERE r.client_run_id = :run ORDER BY o.t"
            ),
            {"run": agent.run_id},
        ).all()
    assert rows and {c for _, c in rows} == {corr["calibration_id"]}
    # the wheel reads about 0.85 on this road; the server got the fleet's μ for it
    mu = np.median([m for m, _ in rows])
    assert mu == pytest.approx(corr["gain"] * 0.85 + corr["offset_mu"], abs=0.03)
    assert mu < 0.8
