"""Shortened real-time drive against the real fleet server on PostGIS, and the CLI.

The operator draws a route with a bridge segment on the server and publishes it; the
agent downloads the truck's route package, replays a 25 mph drive over an ice patch in
real time, and uploads. Then: observations and events are on the server, the simulated
applicator's material covers the patch from its first metre, the bridge from its start.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from sqlalchemy import Engine, text

from domain.vocabulary import ApplicatorReason
from edge_agent.applicator import SimulatedApplicator
from edge_agent.runtime.agent import Mode
from edge_agent.runtime.build import build_agent
from edge_agent.runtime.config import load_config
from edge_agent.runtime.fleet import PACKAGE_REFRESH_S, PackageRefresher, send_route_draft
from server.db import make_session_factory
from server.models import Role
from tests.edge_agent.test_runtime_data import Drive, position
from tests.edge_agent.test_uplink_server import REPO, FleetServer, fleet_server, stored
from tests.server.fleet import Accounts

__all__ = ["fleet_server"]  # the fixture, re-used


def publish_route(server: FleetServer, engine: Engine) -> tuple[str, int]:
    """A 300 m route due north with a bridge at 80-100 m, for truck plow-17; its token."""
    with make_session_factory(engine)() as session:
        accounts = Accounts(session, "edge-test")
        token = accounts.truck("plow-17")
        truck_id = accounts.truck_ids["plow-17"]
        op = accounts.headers(Role.OPERATOR)
    coords = [[lon, lat, 250.0] for lat, lon in (position(s) for s in np.linspace(0, 300, 7))]
    with httpx.Client(base_url=server.base_url, headers=op, timeout=10) as c:
        r = c.post(
            "/api/v1/routes",
            json={
                "name": "test road",
                "geometry": {"type": "LineString", "coordinates": coords},
                "truck_ids": [truck_id],
            },
        )
        assert r.status_code == 201, r.text
        route_id = r.json()["id"]
        seg = c.post(
            f"/api/v1/routes/{route_id}/segments",
            json={"kind": "bridge", "start_m": 80.0, "end_m": 100.0},
        )
        assert seg.status_code == 201, seg.text
        assert c.post(f"/api/v1/routes/{route_id}/publish").status_code == 200
    return token, route_id


def write_config(tmp_path: Path, run_dir: Path, url: str | None, token: str | None) -> Path:
    server = f'[server]\nurl = "{url}"\ntoken = "{token}"\n' if url else ""
    path = tmp_path / "truck.toml"
    path.write_text(
        f'[truck]\nid = "plow-17"\n'
        f'[sensors]\nsource = "replay"\nrun_dir = "{run_dir}"\n'
        f'[storage]\ndir = "{tmp_path / "truck-data"}"\n'
        f"[screen]\nport = 0\n" + server
    )
    return path


@pytest.mark.slow
def test_real_time_drive_against_the_fleet_server(
    tmp_path: Path, engine: Engine, fleet_server: FleetServer
) -> None:
    token, _ = publish_route(fleet_server, engine)
    drive = Drive(speed_mps=25 * 0.44704, duration_s=11.0, ice_m=[(40.0, 55.0)])
    run_dir = drive.write_run(tmp_path / "recorded")
    cfg = load_config(write_config(tmp_path, run_dir, fleet_server.base_url, token))
    agent = build_agent(cfg)
    assert agent.route_status.startswith("version"), agent.route_status
    started = time.monotonic()
    agent.start()
    while not agent.finished and time.monotonic() - started < 30:
        time.sleep(0.1)
    elapsed = time.monotonic() - started
    agent.stop()
    assert elapsed > 10.0  # paced at real time, not as fast as the CPU allows
    deadline = time.monotonic() + 15
    while agent.outbox.backlog().records and time.monotonic() < deadline:
        assert agent.uplink is not None
        agent.uplink.upload_once()
    assert agent.outbox.backlog().records == 0

    app = agent.applicator
    assert isinstance(app, SimulatedApplicator)
    reasons = [s.reason for s in app.landed()]
    assert ApplicatorReason.FRICTION in reasons and ApplicatorReason.GIS in reasons
    ice = next(s for s in app.landed() if s.reason is ApplicatorReason.FRICTION)
    bridge = next(s for s in app.landed() if s.reason is ApplicatorReason.GIS)
    assert ice.start_m <= 40.0 and app.covered_m(40.0, 55.0) == pytest.approx(15.0)
    assert bridge.start_m <= 80.0 and app.covered_m(80.0, 100.0) == pytest.approx(20.0)

    n_obs, distinct, n_events = stored(engine)
    assert n_obs == distinct >= 5 * 10  # at least 5 per second, each once
    assert n_events == 4  # on/off for the ice, on/off for the bridge
    with engine.connect() as conn:
        reasons_db = {
            r for (r,) in conn.execute(text("SELECT DISTINCT reason FROM applicator_events"))
        }
        low = conn.execute(text("SELECT count(*) FROM observations WHERE mu < 0.4")).scalar_one()
        altitudes = conn.execute(text("SELECT DISTINCT alt_m FROM observations")).scalars().all()
    assert reasons_db == {"friction", "gis"}
    assert low > 3
    assert altitudes == [250.0]  # the GGA altitude travels with every observation


def run_command(cfg: Path) -> subprocess.CompletedProcess[str]:
    """``edge-agent run --config cfg`` in a subprocess, as a user starts it."""
    return subprocess.run(
        [sys.executable, "-m", "edge_agent.cli", "run", "--config", str(cfg)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_run_command_replays_and_reports(tmp_path: Path) -> None:
    # ice 1.3-2.0 s into the run: after the estimator's start-up second
    run_dir = Drive(duration_s=3.0, ice_m=[(15.0, 22.0)]).write_run(tmp_path / "recorded")
    cfg = write_config(tmp_path, run_dir, None, None)
    done = run_command(cfg)
    assert done.returncode == 0, done.stderr
    assert "operator screen: http://127.0.0.1:" in done.stdout
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["samples"] == 750 and summary["backlog_records"] > 15  # + events
    runs = list((tmp_path / "truck-data" / "runs").iterdir())
    assert len(runs) == 1 and (runs[0] / "sensors.csv").read_text().count("\n") == 751


def test_run_command_drives_on_when_the_screen_port_is_taken(tmp_path: Path) -> None:
    """A busy screen port is a warning: estimation, control and recording go on."""
    run_dir = Drive(duration_s=2.0, ice_m=[(5.0, 10.0)]).write_run(tmp_path / "recorded")
    cfg = write_config(tmp_path, run_dir, None, None)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        cfg.write_text(cfg.read_text().replace("[screen]\nport = 0", f"[screen]\nport = {port}"))
        done = run_command(cfg)
    assert done.returncode == 0, done.stderr
    assert f"operator screen on 127.0.0.1:{port} not started" in done.stderr
    assert "Traceback" not in done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["samples"] == 500


def test_run_command_bad_config_is_one_clear_line(tmp_path: Path) -> None:
    cfg = write_config(tmp_path, tmp_path / "no-such-run", None, None)
    done = run_command(cfg)
    assert done.returncode == 2
    assert "no-such-run" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.slow
def test_package_refresh_and_route_draft_against_the_fleet_server(
    tmp_path: Path, engine: Engine, fleet_server: FleetServer
) -> None:
    """runtime/fleet.py: a republished route reaches the truck when the (driven) refresh
    clock says so; a map recording goes to the server as a route draft."""
    token, route_id = publish_route(fleet_server, engine)
    drive = Drive(duration_s=6.0)
    run_dir = drive.write_run(tmp_path / "recorded")
    cfg = load_config(write_config(tmp_path, run_dir, fleet_server.base_url, token))
    agent = build_agent(cfg)
    assert agent.route_status == "version 1 downloaded"
    now = [0.0]
    refresher = PackageRefresher(agent, cfg, clock=lambda: now[0])
    with make_session_factory(engine)() as session:
        op = Accounts(session, "edge-test").headers(Role.OPERATOR, "refresh-operator")
    with httpx.Client(base_url=fleet_server.base_url, headers=op, timeout=10) as c:
        seg = c.post(
            f"/api/v1/routes/{route_id}/segments",
            json={"kind": "stop_sign", "start_m": 200.0, "end_m": 220.0},
        )
        assert seg.status_code == 201, seg.text
        assert c.post(f"/api/v1/routes/{route_id}/publish").status_code == 200
    now[0] = PACKAGE_REFRESH_S - 1.0
    assert refresher.maybe_refresh() is None  # not due yet
    now[0] = PACKAGE_REFRESH_S
    thread = refresher.maybe_refresh()
    assert thread is not None
    thread.join(15)
    assert agent.route_status == "version 2 downloaded"
    assert agent.zones.package is not None
    assert [s.kind.value for s in agent.zones.package.routes[0].segments] == [
        "bridge",
        "stop_sign",
    ]
    assert refresher.maybe_refresh() is None  # the next one is PACKAGE_REFRESH_S away

    assert send_route_draft(agent, cfg) == {"detail": "nothing recorded yet", "sent": False}
    agent.set_mode(Mode.MAP)
    for _, lines in drive.nmea():
        agent.on_nmea(lines)
    answer = send_route_draft(agent, cfg)
    assert answer["sent"] is True, answer
    assert answer["detail"].endswith("sent to the server")
    assert len(list((cfg.storage.dir / "drafts").glob("route-draft-*.geojson"))) == 1
    agent.stop()
