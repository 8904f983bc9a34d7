"""The demo's simulated trucks: one ``edge-agent run`` process per truck.

For each truck the demo writes a simulator scenario (its route's road, surfaces and
speed, starting now) and a ``truck.toml`` pointing the agent at the local server, then
runs the real agent program. When a truck reaches the end of its route the agent exits
and the truck starts the route again with a new scenario (a new run).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from server.demo.seed import SeededTruck
from server.demo.world import DemoRoute

SCREEN_PORT_BASE = 8470


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def _table(name: str, values: dict[str, object]) -> str:
    lines = [f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def scenario_toml(route: DemoRoute, *, seed: int, start: dt.datetime) -> str:
    """The simulator scenario of one drive over ``route`` starting at ``start`` (UTC)."""
    points = [[round(lat, 7), round(lon, 7), round(elev, 2)] for lat, lon, elev in route.polyline()]
    length = route.length_m
    ramp = min(150.0, length / 4)
    head = {
        "name": f"demo-{route.truck_id}",
        "description": f"demo drive of {route.name}",
        "seed": seed,
        "start_time": start.strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    text = "\n".join(f"{k} = {_toml_value(v)}" for k, v in head.items()) + "\n\n"
    text += _table("road", {"points": points, "roughness": "B", "curve_smoothing_m": 20.0})
    for stretch in route.stretches:
        text += "\n" + _table(
            "[surface]",
            {
                "name": stretch.surface,
                "start_m": stretch.start_m,
                "end_m": stretch.end_m,
                "transition_m": stretch.transition_m,
            },
        )
    v = route.speed_mph
    knots = [[0.0, 10.0], [ramp, v], [length - ramp, v], [length, 10.0]]
    text += "\n" + _table("speed", {"unit": "mph", "by_distance": knots})
    text += "\n" + _table(
        "truck", {"truck_id": route.truck_id, "applicator_kind": route.applicator}
    )
    text += "\n" + _table("calibration", {"enabled": False})
    return text


def truck_toml(
    route: DemoRoute,
    *,
    server_url: str,
    token_file: Path,
    storage: Path,
    screen_port: int,
    calibration: Path | None,
) -> str:
    estimator: dict[str, object] = {"method": "lms"}
    if calibration is not None:
        estimator["calibration"] = str(calibration)
    return "\n".join(
        [
            _table(
                "truck",
                {
                    "id": route.truck_id,
                    "applicator_kind": route.applicator,
                    "wheel_to_applicator_m": 6.0,
                },
            ),
            _table("estimator", estimator),
            _table("sensors", {"source": "sim", "scenario": "scenario.toml", "speed": 1.0}),
            _table("gps", {"source": "sensors"}),
            _table("applicator", {"driver": "sim"}),
            _table("server", {"url": server_url, "token_file": str(token_file)}),
            _table("storage", {"dir": str(storage)}),
            _table("screen", {"enabled": True, "port": screen_port}),
        ]
    )


def stop_process_group(proc: subprocess.Popen[bytes] | None, timeout_s: float = 15.0) -> None:
    """SIGTERM a child started in its own session, then SIGKILL if it hangs."""
    if proc is None or proc.poll() is not None:
        return
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(5)


def edge_agent_command() -> list[str]:
    """How to start the edge agent: its console script beside this Python, or the module."""
    script = Path(sys.executable).with_name("edge-agent")
    return [str(script)] if script.exists() else [sys.executable, "-m", "edge_agent.cli"]


@dataclass
class DemoTruck:
    seeded: SeededTruck
    work_dir: Path
    server_url: str
    index: int
    screen_port_base: int = SCREEN_PORT_BASE
    calibration: Path | None = None
    process: subprocess.Popen[bytes] | None = None
    drives: int = 0
    restart_at: float | None = None
    """Monotonic time of the next start after a failed drive; None when none is pending."""
    log_path: Path = field(init=False)

    def __post_init__(self) -> None:
        self.work_dir = self.work_dir.resolve()  # truck.toml paths are relative to itself
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = self.work_dir / "agent.log"

    @property
    def route(self) -> DemoRoute:
        return self.seeded.route

    @property
    def screen_url(self) -> str:
        return f"http://127.0.0.1:{self.screen_port_base + self.index}/"

    def start(self) -> None:
        """Write this drive's scenario and config and start the agent."""
        token_file = self.work_dir / "truck.token"
        token_file.write_text(self.seeded.token + "\n")
        token_file.chmod(0o600)
        start = dt.datetime.now(dt.UTC)
        (self.work_dir / "scenario.toml").write_text(
            scenario_toml(self.route, seed=1000 * self.index + self.drives, start=start)
        )
        (self.work_dir / "truck.toml").write_text(
            truck_toml(
                self.route,
                server_url=self.server_url,
                token_file=token_file,
                storage=self.work_dir / "truck-data",
                screen_port=self.screen_port_base + self.index,
                calibration=self.calibration,
            )
        )
        shutil.rmtree(self.work_dir / "truck-data" / "sim", ignore_errors=True)
        log = self.log_path.open("ab")
        self.process = subprocess.Popen(
            [*edge_agent_command(), "run", "--config", str(self.work_dir / "truck.toml")],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        log.close()
        self.drives += 1
        self.restart_at = None

    def log_tail(self, lines: int = 8) -> str:
        """The last lines of this truck's agent log (why a drive failed)."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return "(no log)"
        return "\n".join(text.splitlines()[-lines:])

    def poll(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def stop(self) -> None:
        """Stop the agent (it flushes its run log and outbox on SIGTERM)."""
        stop_process_group(self.process)
