"""``edge-agent run --config truck.toml``: the truck's agent with its operator screen.

The command wires the parts and waits; what the truck does is in ``edge_agent.runtime``
(the agent and its per-sample pipeline, its construction from truck.toml, and the
exchanges with the fleet server in :mod:`edge_agent.runtime.fleet`). Imports are inside
the command so that ``edge-agent --help`` stays fast.
"""

from __future__ import annotations

import json
import logging
import signal
import threading
import time
from pathlib import Path

import typer


def run(
    config: Path = typer.Option(..., "--config", "-c", help="truck.toml"),
    duration_s: float = typer.Option(0.0, "--duration", help="stop after this long (0: never)"),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Drive: estimate μ at 250 Hz, control the applicator, record, upload, serve the screen."""
    from edge_agent.calibration import CalibrationError
    from edge_agent.operator_screen import OperatorScreen
    from edge_agent.outbox import OutboxError
    from edge_agent.runlog import RunLogError
    from edge_agent.runtime.build import build_agent
    from edge_agent.runtime.config import ConfigError, load_config
    from edge_agent.runtime.fleet import PackageRefresher, drain_uplink, send_route_draft
    from edge_agent.runtime.route import package_geojson

    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        cfg = load_config(config)
        agent = build_agent(cfg)
    except (ConfigError, RunLogError, CalibrationError, OutboxError, OSError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    screen = None
    if cfg.screen.enabled:
        try:
            screen = OperatorScreen(
                agent,
                cfg.screen.host,
                cfg.screen.port,
                route_geojson=lambda: package_geojson(agent.zones.package),
                save_recording=lambda: send_route_draft(agent, cfg),
                force_on_timeout_s=cfg.screen.force_on_timeout_s,
                units=cfg.screen.units,
                mu_threshold=cfg.estimator.mu_threshold,
            )
        except OSError as exc:
            # The screen is an aid to the driver; estimation, applicator control,
            # recording and upload must not stop because its port is taken.
            message = (
                f"warning: operator screen on {cfg.screen.host}:{cfg.screen.port} "
                f"not started ({exc}); driving without it"
            )
            typer.echo(message, err=True)
            logging.getLogger("edge_agent.screen").warning(message)
        else:
            screen.start()
            typer.echo(f"operator screen: {screen.url}")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    agent.start()
    typer.echo(f"recording run {agent.run_id}; route package: {agent.route_status}")
    started = time.monotonic()
    refresher = PackageRefresher(agent, cfg)
    try:
        while not stop.wait(0.2):
            if duration_s and time.monotonic() - started >= duration_s:
                break
            if agent.finished:
                break
            refresher.maybe_refresh()
    except KeyboardInterrupt:
        pass
    agent.stop()
    drain_uplink(agent, 5.0)
    if screen is not None:
        screen.stop()
    state = agent.state()
    typer.echo(
        json.dumps(
            {
                "run_id": state.run_id,
                "samples": state.samples,
                "patches": state.patches,
                "untreated_m": round(state.untreated_m, 2),
                "backlog_records": state.backlog_observations + state.backlog_events,
            }
        )
    )


def register(app: typer.Typer) -> None:
    app.command("run")(run)
