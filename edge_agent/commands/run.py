"""``edge-agent run --config truck.toml``: the truck's agent with its operator screen."""

from __future__ import annotations

import json
import logging
import signal
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import typer

from edge_agent.calibration import CalibrationError
from edge_agent.operator_screen import OperatorScreen
from edge_agent.outbox import OutboxError
from edge_agent.runlog import RunLogError
from edge_agent.runtime.agent import Agent
from edge_agent.runtime.build import build_agent, load_package
from edge_agent.runtime.config import AgentConfig, ConfigError, load_config
from edge_agent.runtime.route import package_geojson

log = logging.getLogger(__name__)

PACKAGE_REFRESH_S = 300.0


def _saver(agent: Agent, cfg: AgentConfig) -> Any:
    def save() -> dict[str, Any]:
        path = agent.save_recording(cfg.storage.dir / "drafts")
        if path is None:
            return {"detail": "nothing recorded yet", "sent": False}
        token = cfg.server.resolved_token()
        if not (cfg.server.url and token):
            return {"detail": f"saved {path.name} (no server configured)", "sent": False}
        try:
            r = httpx.post(
                cfg.server.url.rstrip("/") + cfg.server.route_draft_path,
                content=path.read_bytes(),
                headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"},
                timeout=cfg.server.timeout_s,
            )
        except httpx.TransportError as exc:
            return {"detail": f"saved {path.name}; server unreachable ({exc})", "sent": False}
        sent = r.status_code < 300
        detail = "sent to the server" if sent else f"server answered {r.status_code}"
        return {"detail": f"saved {path.name}; {detail}", "sent": sent}

    return save


def run(
    config: Path = typer.Option(..., "--config", "-c", help="truck.toml"),
    duration_s: float = typer.Option(0.0, "--duration", help="stop after this long (0: never)"),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Drive: estimate μ at 250 Hz, control the applicator, record, upload, serve the screen."""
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
                save_recording=_saver(agent, cfg),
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
    refresher = _PackageRefresher(agent, cfg)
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
    if agent.uplink is not None:
        _drain(agent, 5.0)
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


class _PackageRefresher:
    """Asks the server for a newer route package every ``PACKAGE_REFRESH_S`` (ETag)."""

    def __init__(self, agent: Agent, cfg: AgentConfig) -> None:
        self.agent, self.cfg = agent, cfg
        self.token = cfg.server.resolved_token()
        self.last = time.monotonic()
        self._busy = threading.Lock()

    def maybe_refresh(self) -> None:
        if not (self.cfg.server.url and self.token):
            return
        if time.monotonic() - self.last < PACKAGE_REFRESH_S or self._busy.locked():
            return
        self.last = time.monotonic()
        threading.Thread(target=self._refresh, name="route-package", daemon=True).start()

    def _refresh(self) -> None:
        with self._busy:
            try:
                tracker, status = load_package(self.cfg, self.token)
            except Exception:  # a bad package must not stop the truck
                log.exception("route package refresh failed")
                return
            self.agent.set_route(tracker, status)


def _drain(agent: Agent, timeout_s: float) -> None:
    """Give the uplink a few seconds to send what is left (the outbox keeps the rest)."""
    assert agent.uplink is not None
    deadline = time.monotonic() + timeout_s
    while agent.outbox.backlog().records and time.monotonic() < deadline:
        result = agent.uplink.upload_once()
        if result.outcome.value not in ("acked", "quarantined"):
            break


def register(app: typer.Typer) -> None:
    app.command("run")(run)
