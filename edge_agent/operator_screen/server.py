"""The operator screen's small web server (report Figures 3.21-3.24), served by the agent.

Standard library only (``http.server`` in a thread): the cab's kiosk browser loads
``/`` and polls ``/api/state`` a few times a second. Everything the page needs is in
``static/`` (Leaflet vendored from npm with its licence), so it works with no network.

=====================  =================================================================
GET  /                 the page
GET  /static/...       its script, style and Leaflet
GET  /api/state        the agent's state (indicator, μ, speed, backlog, warnings, ...)
GET  /api/route        the route package's routes and treatment segments as GeoJSON
GET  /api/config       display constants (μ classes, units) and the Force ON timeout
POST /api/mode         ``{"mode": "auto" | "stopped" | "map"}``
POST /api/manual       ``{"manual": "auto" | "on" | "off"}`` (override, always wins; Force ON
                       goes back to auto after ``force_on_timeout_s``)
POST /api/mark         ``{"kind": "stop_sign" | "bridge" | ...}`` in map-creation mode
POST /api/map/save     save the recording as a route draft (and send it to the server)
=====================  =================================================================
"""

from __future__ import annotations

import json
import logging
import math
import mimetypes
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Protocol

from domain.display import display_config
from domain.units import UnitSystem
from domain.vocabulary import MU_THRESHOLD_DEFAULT
from edge_agent.control import ManualMode

log = logging.getLogger(__name__)

STATIC = Path(__file__).parent / "static"
MAX_BODY = 16 * 1024
FORCE_ON_TIMEOUT_S = 120.0
"""Force ON lasts this long unless the operator renews it (a forgotten override must
not spread material for the rest of the shift)"""


class ScreenAgent(Protocol):
    """What the screen needs from the agent."""

    def state_json(self) -> dict[str, Any]: ...

    def set_mode(self, mode: str) -> None: ...

    def set_manual(self, manual: ManualMode) -> None: ...

    def mark(self, kind: str) -> dict[str, Any]: ...


def _finite(obj: Any) -> Any:
    """NaN and infinities become null: browsers' JSON.parse refuses them."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


class ScreenError(ValueError):
    """A request the screen cannot act on (answered 400 with the message)."""


class OperatorScreen:
    """Serves the page for ``agent`` on ``host:port`` (port 0: any free port)."""

    def __init__(
        self,
        agent: ScreenAgent,
        host: str = "127.0.0.1",
        port: int = 8470,
        route_geojson: Callable[[], dict[str, Any]] | None = None,
        save_recording: Callable[[], dict[str, Any]] | None = None,
        *,
        force_on_timeout_s: float = FORCE_ON_TIMEOUT_S,
        units: UnitSystem = UnitSystem.US,
        mu_threshold: float = MU_THRESHOLD_DEFAULT,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.agent = agent
        self.force_on_timeout_s = force_on_timeout_s
        self._clock = clock
        self._forced_until: float | None = None
        self._config = {
            **display_config(mu_threshold, units),
            "force_on_timeout_s": force_on_timeout_s,
        }
        self._route = route_geojson or (lambda: {"type": "FeatureCollection", "features": []})
        self._save = save_recording
        self.httpd = ThreadingHTTPServer((host, port), self._handler())
        self.httpd.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host!s}:{port}"

    def start(self) -> None:
        self._thread = threading.Thread(
            target=self.httpd.serve_forever, args=(0.1,), name="operator-screen", daemon=True
        )
        self._thread.start()

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    # -- actions --------------------------------------------------------------------------

    def post(self, path: str, body: dict[str, Any]) -> dict[str, Any]:
        if path == "/api/mode":
            self.agent.set_mode(str(body.get("mode")))
        elif path == "/api/manual":
            try:
                manual = ManualMode(str(body.get("manual")))
            except ValueError:
                raise ScreenError(
                    f"manual must be one of {[m.value for m in ManualMode]}"
                ) from None
            self.agent.set_manual(manual)
            on = manual is ManualMode.ON
            self._forced_until = self._clock() + self.force_on_timeout_s if on else None
        elif path == "/api/mark":
            return {"mark": self.agent.mark(str(body.get("kind")))}
        elif path == "/api/map/save":
            if self._save is None:
                raise ScreenError("saving a recording is not configured")
            return self._save()
        else:
            raise FileNotFoundError(path)
        return self.state()

    def state(self) -> dict[str, Any]:
        """The agent's state, with the Force ON countdown; an expired Force ON goes to auto."""
        st = self.agent.state_json()
        if self._forced_until is not None and st.get("manual") == ManualMode.ON.value:
            left = self._forced_until - self._clock()
            if left <= 0:
                log.info("Force ON timed out after %.0f s: back to auto", self.force_on_timeout_s)
                self.agent.set_manual(ManualMode.AUTO)
                self._forced_until = None
                st = self.agent.state_json()
            else:
                st["force_on_remaining_s"] = round(left, 1)
        return st

    def get(self, path: str) -> tuple[int, Any]:
        """(status, JSON-able object or a static file's path) for a GET."""
        if path == "/api/state":
            return 200, self.state()
        if path == "/api/route":
            return 200, self._route()
        if path == "/api/config":
            return 200, self._config
        if path in ("/", "/index.html"):
            return 200, STATIC / "index.html"
        if path.startswith("/static/"):
            target = (STATIC / path[len("/static/") :]).resolve()
            if STATIC.resolve() in target.parents and target.is_file():
                return 200, target
            return 404, {"detail": f"no such file {path}"}
        return 404, {"detail": f"no such page {path}"}

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        screen = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (http.server's name)
                code, payload = screen.get(self.path.split("?")[0])
                if isinstance(payload, Path):
                    self._file(payload)
                else:
                    self._json(code, payload)

            def do_POST(self) -> None:  # noqa: N802
                length = int(self.headers.get("Content-Length") or 0)
                if length > MAX_BODY:
                    self._json(413, {"detail": f"body over {MAX_BODY} bytes"})
                    return
                try:
                    body = json.loads(self.rfile.read(length) or b"{}")
                    if not isinstance(body, dict):
                        raise ScreenError("the body must be a JSON object")
                    self._json(200, screen.post(self.path, body))
                except FileNotFoundError:
                    self._json(404, {"detail": f"no such action {self.path}"})
                except (ValueError, json.JSONDecodeError) as exc:
                    self._json(400, {"detail": str(exc)})

            def _json(self, code: int, obj: Any) -> None:
                data = json.dumps(_finite(obj), allow_nan=False, default=str).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Cache-Control", "no-store")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def _file(self, path: Path) -> None:
                data = path.read_bytes()
                kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, fmt: str, *args: Any) -> None:
                log.debug("screen: " + fmt, *args)

        return Handler
