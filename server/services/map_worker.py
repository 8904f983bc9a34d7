"""A background thread that keeps the friction map current between reads.

Uploads queue their runs for the map (``map_refresh``); reads drain the queue within a
time budget. This worker drains it every ``interval_s`` too, so the supervisor's map is
current when it is opened and reads rarely have work left to do.
"""

from __future__ import annotations

import logging
import threading

from sqlalchemy.orm import Session, sessionmaker

from server.services import map_refresh

log = logging.getLogger(__name__)


class MapRefreshWorker:
    """Drains the map-refresh queue every ``interval_s`` seconds until stopped."""

    def __init__(
        self, session_factory: sessionmaker[Session], threshold: float, interval_s: float
    ) -> None:
        self._factory = session_factory
        self._threshold = threshold
        self._interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="map-refresh", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)

    def _loop(self) -> None:
        while not self._stop.wait(self._interval_s):
            try:
                with self._factory() as session:
                    map_refresh.refresh_pending(session, self._threshold, budget_s=5.0)
            except Exception:  # the worker must outlive a failing database round
                log.exception("background map refresh failed; retrying")
