"""What the truck exchanges with the fleet server besides its uploads (those are the uplink's).

* :class:`PackageRefresher`: asks for a newer route package every ``PACKAGE_REFRESH_S``
  (the server answers 304 while the ETag holds), in a background thread, and hands it to
  the agent; a failed refresh keeps the package the truck has.
* :func:`send_route_draft`: the map recording written as GeoJSON and posted as a route
  draft (the operator screen's "save" button).
* :func:`drain_uplink`: at stop, a few seconds for the uplink to send what is left (the
  outbox keeps the rest for the next start).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import httpx

from edge_agent.runtime.build import load_package
from edge_agent.runtime.config import AgentConfig

if TYPE_CHECKING:
    from edge_agent.runtime.agent import Agent

log = logging.getLogger(__name__)

PACKAGE_REFRESH_S = 300.0
"""How often the truck asks for a newer route package."""


class PackageRefresher:
    """Asks the server for a newer route package every ``PACKAGE_REFRESH_S`` (ETag)."""

    def __init__(
        self,
        agent: Agent,
        cfg: AgentConfig,
        clock: Callable[[], float] = time.monotonic,
        period_s: float = PACKAGE_REFRESH_S,
    ) -> None:
        self.agent, self.cfg = agent, cfg
        self.token = cfg.server.resolved_token()
        self._clock, self.period_s = clock, period_s
        self.last = clock()
        self._busy = threading.Lock()

    def maybe_refresh(self) -> threading.Thread | None:
        """Start a refresh when one is due and none is running; returns its thread."""
        if not (self.cfg.server.url and self.token):
            return None
        if self._clock() - self.last < self.period_s or self._busy.locked():
            return None
        self.last = self._clock()
        thread = threading.Thread(target=self.refresh, name="route-package", daemon=True)
        thread.start()
        return thread

    def refresh(self) -> None:
        with self._busy:
            try:
                tracker, status = load_package(self.cfg, self.token)
            except Exception:  # a bad package must not stop the truck
                log.exception("route package refresh failed")
                return
            self.agent.set_route(tracker, status)


def send_route_draft(agent: Agent, cfg: AgentConfig) -> dict[str, Any]:
    """Save the last map recording under ``storage/drafts`` and post it as a route draft.

    Returns what the operator screen shows: ``detail`` (what happened) and ``sent``.
    """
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


def drain_uplink(
    agent: Agent, timeout_s: float, clock: Callable[[], float] = time.monotonic
) -> None:
    """Give the uplink ``timeout_s`` to send what is left (the outbox keeps the rest)."""
    if agent.uplink is None:
        return
    deadline = clock() + timeout_s
    while agent.outbox.backlog().records and clock() < deadline:
        result = agent.uplink.upload_once()
        if result.outcome.value not in ("acked", "quarantined"):
            break
