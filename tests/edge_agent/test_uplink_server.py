"""The uplink against the real fleet server (uvicorn subprocess) on a real PostGIS.

* the server is stopped mid-run and restarted: every observation arrives once;
* the agent is killed with SIGKILL mid-upload and restarted: nothing lost, nothing twice.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import httpx
import pytest
from sqlalchemy import Engine, text

from domain.upload import ApplicatorEventIn, ObservationIn
from domain.vocabulary import ApplicatorKind, ApplicatorReason
from edge_agent.outbox import Outbox
from edge_agent.uplink import V1, V2, Outcome, Uplink, UplinkConfig
from server.db import make_session_factory
from server.schemas.trucks import TruckCreate
from server.services import trucks as truck_service

REPO = Path(__file__).resolve().parents[2]
OUTAGE_S = float(os.environ.get("FRICTIONMAP_OUTAGE_S", "30"))
"""How long the server is down mid-run: the issue's 30 s (shorter with FRICTIONMAP_OUTAGE_S)."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class FleetServer:
    """The fleet server as its own process, so a test can stop and restart it."""

    database_url: str
    port: int
    proc: subprocess.Popen[bytes] | None = None

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        env = {
            **os.environ,
            "FRICTIONMAP_DATABASE_URL": self.database_url,
            "FRICTIONMAP_TILE_URL": "",
            "FRICTIONMAP_SECRET_KEY": "edge-test",
        }
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "server.app:create_app"]
            + ["--host", "127.0.0.1", "--port", str(self.port), "--log-level", "warning"],
            cwd=REPO,
            env=env,
        )
        deadline = time.monotonic() + 120  # importing the app takes 25 s on a loaded 2-core machine
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.base_url + "/health", timeout=0.5).status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.05)
        self.stop()  # do not leave it running behind a failed test
        raise RuntimeError("fleet server did not start")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.send_signal(signal.SIGKILL)  # the worst case: no graceful shutdown
            self.proc.wait(timeout=10)
            self.proc = None


@pytest.fixture()
def fleet_server(database_url: str) -> Iterator[FleetServer]:
    server = FleetServer(database_url, free_port())
    server.start()
    yield server
    server.stop()


def make_truck(engine: Engine, name: str = "plow-17") -> str:
    with make_session_factory(engine)() as session:
        created = truck_service.create_truck(
            session,
            TruckCreate(
                name=name, applicator_kind=ApplicatorKind.ZERO_VELOCITY, wheel_to_applicator_m=6.0
            ),
        )
    return created.token


def observation(t: float, i: int) -> ObservationIn:
    return ObservationIn(
        t=datetime.fromtimestamp(t, UTC), lat=45.0 + 1e-5 * i, lon=-93.2, mu=0.3 + (i % 5) / 10
    )


def stored(engine: Engine) -> tuple[int, int, int]:
    """(observations, distinct observation times, events) on the server."""
    with engine.connect() as conn:
        n, distinct = conn.execute(
            text("SELECT count(*), count(DISTINCT t) FROM observations")
        ).one()
        (events,) = conn.execute(text("SELECT count(*) FROM applicator_events")).one()
    return int(n), int(distinct), int(events)


def test_server_outage_mid_run_every_observation_arrives_once(
    tmp_path: Path, engine: Engine, fleet_server: FleetServer
) -> None:
    token = make_truck(engine)
    box = Outbox(tmp_path / "outbox.sqlite", batch_max_records=200)
    cfg = UplinkConfig(
        base_url=fleet_server.base_url,
        token=token,
        backoff_base_s=0.05,
        backoff_max_s=0.4,
        idle_s=0.05,
        timeout_s=2.0,
    )
    up = Uplink(box, cfg)
    stop = threading.Event()
    uploader = threading.Thread(target=up.run, args=(stop,))
    uploader.start()
    t0 = time.time() - 3600
    produced = 0
    events = 0
    start = time.monotonic()
    outage = (1.0, 1.0 + OUTAGE_S)  # seconds into the run: server down
    down = False
    while (elapsed := time.monotonic() - start) < outage[1] + 1.5:
        rows = [observation(t0 + 0.02 * (produced + k), produced + k) for k in range(10)]
        evs = []
        if produced % 200 == 0:
            evs = [
                ApplicatorEventIn(
                    t=datetime.fromtimestamp(t0 + 0.02 * produced + 0.001, UTC),
                    event="applicator_on" if events % 2 == 0 else "applicator_off",
                    reason=ApplicatorReason.FRICTION,
                )
            ]
            events += 1
        box.put("run-outage", rows, evs)
        produced += 10
        if not down and outage[0] <= elapsed < outage[1]:
            fleet_server.stop()
            down = True
        if down and elapsed >= outage[1]:
            fleet_server.start()
            down = False
        time.sleep(0.02)  # 500 observations/s
    deadline = time.monotonic() + 20
    while box.backlog().records and time.monotonic() < deadline:
        time.sleep(0.05)
    stop.set()
    uploader.join(timeout=10)
    assert box.backlog().records == 0 and not box.quarantined()
    assert up.backoff.failures == 0
    assert stored(engine) == (produced, produced, events)


AGENT = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from edge_agent.outbox import Outbox
    from edge_agent.uplink import Outcome, Uplink, UplinkConfig

    box = Outbox(Path(sys.argv[1]), batch_max_records=250)
    up = Uplink(box, UplinkConfig(base_url=sys.argv[2], token=sys.argv[3], timeout_s=5.0))
    while True:
        res = up.upload_once()
        print(res.outcome.value, flush=True)
        if res.outcome is Outcome.IDLE:
            break
    """
)


def test_agent_killed_mid_upload_loses_and_duplicates_nothing(
    tmp_path: Path, engine: Engine, fleet_server: FleetServer
) -> None:
    token = make_truck(engine)
    path = tmp_path / "outbox.sqlite"
    box = Outbox(path)
    t0 = time.time() - 7200
    n = 6000
    box.put("run-kill", [observation(t0 + 0.2 * i, i) for i in range(n)])
    box.close()
    args = [sys.executable, "-c", AGENT, str(path), fleet_server.base_url, token]
    for kill_after in (3, 7):
        proc = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        for acked, line in enumerate(proc.stdout, start=1):
            assert line.strip() == "acked", line
            if acked == kill_after:
                time.sleep(0.01)  # the next request is on its way
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert 0 < stored(engine)[0] < n
    done = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "idle"
    assert stored(engine) == (n, n, 0)
    box = Outbox(path)
    assert box.backlog().records == 0 and not box.quarantined()


def test_old_and_new_trucks_store_the_same_rows(
    tmp_path: Path, engine: Engine, fleet_server: FleetServer
) -> None:
    """A v1 truck (old) and a v2 truck (new) send the same drive to the real server."""
    t0 = time.time() - 600
    rows = [observation(t0 + 0.1 * i, i) for i in range(1200)]
    for i in range(0, len(rows), 7):
        rows[i] = rows[i].model_copy(update={"alt_m": 260.0 + i, "speed_mps": 11.5})
    for fmt in (V1, V2):
        box = Outbox(tmp_path / f"{fmt[-1]}.sqlite", batch_max_records=500)
        box.put(f"run-{fmt[-1]}", rows)
        cfg = UplinkConfig(base_url=fleet_server.base_url, token=make_truck(engine, f"p{fmt[-1]}"))
        up = Uplink(box, UplinkConfig(**{**cfg.__dict__, "upload_format": fmt}))
        while (res := up.upload_once()).outcome is not Outcome.IDLE:
            assert res.outcome is Outcome.ACKED, res
        assert up.format == fmt and up.acked_batches == 3
    query = text(
        "SELECT o.t, ST_AsText(o.geom), o.mu, o.speed_mps, o.alt_m, o.quality FROM observations o "
        "JOIN runs r ON r.id = o.run_id WHERE r.client_run_id = :run ORDER BY o.t"
    )
    with engine.connect() as conn:
        old, new = (conn.execute(query, {"run": run}).all() for run in ("run-1", "run-2"))
    assert len(new) == 1200 and old == new
