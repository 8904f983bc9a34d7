"""``frictionmap demo``: the whole system on one machine.

Starts (or reuses) the embedded PostGIS, migrates it, seeds the demo world, starts the
fleet server and a fleet of simulated trucks that drive their routes in real time and
upload to the server, prints the URLs and log-ins, and stops everything on Ctrl-C.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import httpx
from rich.console import Console

from server.db import make_engine, make_session_factory
from server.demo.fleet import SCREEN_PORT_BASE, DemoTruck, stop_process_group
from server.demo.history import seed_wheel_history
from server.demo.seed import DEMO_LOGINS, seed_demo
from server.demo.world import ROUTES
from server.migrate import upgrade

RESTART_BACKOFF_S = 5.0
"""A truck whose agent failed is restarted after this long (not in a tight loop)."""


@dataclass(frozen=True)
class DemoOptions:
    database_url: str
    work_dir: Path
    host: str = "127.0.0.1"
    port: int = 8000
    trucks: int = len(ROUTES)
    duration_s: float | None = None
    """Stop after this long (tests); None = until Ctrl-C."""
    screen_port_base: int = SCREEN_PORT_BASE
    """The trucks' cab screens listen on this port and the next ones."""
    server_url: str | None = None
    """Use this running server (docker-compose's trucks service) instead of starting one."""


class _StopRequestedError(Exception):
    """Ctrl-C or SIGTERM."""


def _raise_stop(signum: int, frame: FrameType | None) -> None:
    raise _StopRequestedError


def _server_command(opts: DemoOptions) -> list[str]:
    script = Path(sys.executable).with_name("frictionmap")
    base = [str(script)] if script.exists() else [sys.executable, "-m", "server.cli"]
    return [*base, "serve", "--no-migrate", "--host", opts.host, "--port", str(opts.port)]


def _wait_healthy(url: str, proc: subprocess.Popen[bytes] | None, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the server exited with code {proc.returncode}")
        try:
            if httpx.get(url + "/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.3)
    raise RuntimeError(f"the server did not answer {url}/health within {timeout_s:.0f} s")


def _print_banner(console: Console, base_url: str, fleet: list[DemoTruck]) -> None:
    console.rule("[bold]frictionmap demo running")
    console.print(f"supervisor map   {base_url}/map")
    console.print(f"route editor     {base_url}/editor")
    console.print(f"API docs         {base_url}/docs")
    console.print("log-ins          " + ", ".join(f"{u} / {p}" for u, p, _ in DEMO_LOGINS))
    for truck in fleet:
        console.print(
            f"truck {truck.route.truck_id:9s} {truck.route.name:16s} "
            f"{truck.route.speed_mph:.0f} mph  cab screen {truck.screen_url}"
        )
    console.print("Ctrl-C stops the demo.")


def run_demo(opts: DemoOptions, console: Console) -> None:
    """Run the demo until Ctrl-C (or ``opts.duration_s``); leaves no process behind."""
    opts.work_dir.mkdir(parents=True, exist_ok=True)
    with console.status("migrating the database"):
        upgrade(opts.database_url)
    engine = make_engine(opts.database_url, pool_size=2)
    with (
        console.status("seeding the demo world (log-ins, trucks, routes, segments)"),
        make_session_factory(engine)() as session,
    ):
        seeded = seed_demo(session, ROUTES[: opts.trucks])
        seed_wheel_history(session, engine, seeded)  # the fleet's past: one drifting wheel
    engine.dispose()

    base_url = (opts.server_url or f"http://{opts.host}:{opts.port}").rstrip("/")
    server: subprocess.Popen[bytes] | None = None
    fleet: list[DemoTruck] = []
    previous = {s: signal.signal(s, _raise_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if opts.server_url is None:
            server = _start_server(opts)
        with console.status(f"waiting for the fleet server on {base_url}"):
            _wait_healthy(base_url, server)
        for i, seeded_truck in enumerate(seeded):
            route = seeded_truck.route
            demo_truck = DemoTruck(
                seeded_truck, opts.work_dir / route.truck_id, base_url, i, opts.screen_port_base
            )
            with console.status(f"starting truck {route.truck_id} on {route.name}"):
                demo_truck.start()
            fleet.append(demo_truck)
        _print_banner(console, base_url, fleet)
        _supervise(opts, console, server, fleet)
    except _StopRequestedError:
        console.print("\nstopping the demo")
    finally:
        for truck in fleet:
            truck.stop()
        stop_process_group(server)
        for s, handler in previous.items():
            signal.signal(s, handler)
        console.print("demo stopped: trucks and server are down")


def _start_server(opts: DemoOptions) -> subprocess.Popen[bytes]:
    env = {**os.environ, "DATABASE_URL": opts.database_url}
    with (opts.work_dir / "server.log").open("ab") as server_log:
        return subprocess.Popen(
            _server_command(opts),
            env=env,
            stdout=server_log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )


def _supervise(
    opts: DemoOptions,
    console: Console,
    server: subprocess.Popen[bytes] | None,
    fleet: list[DemoTruck],
) -> None:
    started = time.monotonic()
    while opts.duration_s is None or time.monotonic() - started < opts.duration_s:
        if server is not None and server.poll() is not None:
            raise RuntimeError(f"the server exited (code {server.returncode}); see server.log")
        now = time.monotonic()
        for truck in fleet:
            code = truck.poll()
            if code is None:
                continue
            if code != 0 and truck.restart_at is None:
                console.print(
                    f"[yellow]truck {truck.route.truck_id} agent exited with {code}; "
                    f"restarting in {RESTART_BACKOFF_S:.0f} s. {truck.log_path} ends:[/yellow]"
                )
                console.print(truck.log_tail(), markup=False, highlight=False)
                truck.restart_at = now + RESTART_BACKOFF_S
            if truck.restart_at is None or now >= truck.restart_at:
                truck.start()
        time.sleep(1.0)
