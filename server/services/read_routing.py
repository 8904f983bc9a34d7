"""Which database a read goes to: the streaming standby while it is up and caught up,
else the primary.

The rule (also in docs/scaling.md, "Read replicas"):

* Only the routers that take ``ReadSessionDep`` (maps, tiles, exports, runs) read the
  standby. Everything that writes, and everything the route editor reads back after its
  own save (routes, treatment segments, drafts, route packages, users, trucks, log-in),
  takes ``SessionDep``: always the primary. So read-your-own-writes holds by endpoint,
  with no marker to carry.
* The standby is used while it is in recovery (a hot standby, not a promoted copy) and
  either has replayed all WAL the primary had written when checked, or its last replayed
  commit is at most ``max_lag_s`` old.
* Anything else (standby down or refusing, not in recovery, too far behind, the check
  itself failing) sends reads to the primary: a slower answer, never an error.
* A verdict is reused for ``check_interval_s`` (on an injectable monotonic clock), so the
  check costs two tiny queries per interval, not per read.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from sqlalchemy import Engine, text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from server.db import make_read_engine, make_session_factory
from server.settings import Settings

log = logging.getLogger(__name__)

_PRIMARY_LSN = text("SELECT pg_current_wal_lsn()::text")
_STANDBY_STATE = text(
    "SELECT pg_is_in_recovery(), "
    "pg_wal_lsn_diff(CAST(:lsn AS pg_lsn), pg_last_wal_replay_lsn()), "
    "extract(epoch FROM now() - pg_last_xact_replay_timestamp())"
)


@dataclass(frozen=True)
class StandbyState:
    """The outcome of one check: whether reads go to the standby, and why."""

    use_standby: bool
    reason: str
    lag_s: float | None = None
    """0 when caught up; else the age of the last replayed commit; None when unknown"""


def measure(primary: Engine, standby: Engine, max_lag_s: float) -> StandbyState:
    """Check the standby against the primary (lag: pg_last_wal_replay_lsn vs the primary's
    pg_current_wal_lsn, then pg_last_xact_replay_timestamp)."""
    try:
        with primary.connect() as conn:
            lsn = conn.execute(_PRIMARY_LSN).scalar_one()
    except SQLAlchemyError as exc:
        return StandbyState(False, f"primary WAL position unreadable ({type(exc).__name__})")
    try:
        with standby.connect() as conn:
            in_recovery, behind_bytes, age_s = conn.execute(_STANDBY_STATE, {"lsn": lsn}).one()
    except SQLAlchemyError as exc:
        return StandbyState(False, f"standby unreachable ({type(exc).__name__})")
    if not in_recovery:
        return StandbyState(False, "the read database is not a standby (not in recovery)")
    if behind_bytes is not None and behind_bytes <= 0:
        return StandbyState(True, "caught up", 0.0)
    lag_s = None if age_s is None else max(float(age_s), 0.0)
    if lag_s is None or lag_s > max_lag_s:
        shown = "unknown" if lag_s is None else f"{lag_s:.1f} s"
        return StandbyState(False, f"standby lags {shown} (bound {max_lag_s:g} s)", lag_s)
    return StandbyState(True, "within the lag bound", lag_s)


class ReadRouting:
    """Hands out the session factory of the standby while it is fit to read, else None
    (the caller then reads on the primary)."""

    def __init__(
        self,
        primary: Engine,
        standby: Engine | None,
        *,
        max_lag_s: float,
        check_interval_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._primary = primary
        self._standby = standby
        self._factory = make_session_factory(standby) if standby is not None else None
        self._max_lag_s = max_lag_s
        self._interval_s = check_interval_s
        self._clock = clock
        self._lock = threading.Lock()
        self._state: StandbyState | None = None
        self._checked_at = 0.0

    @classmethod
    def from_settings(cls, settings: Settings, primary: Engine) -> ReadRouting:
        url = settings.resolved_read_url()
        return cls(
            primary,
            make_read_engine(url) if url else None,
            max_lag_s=settings.read_max_lag_s,
            check_interval_s=settings.read_check_interval_s,
        )

    def state(self) -> StandbyState:
        """The current verdict, re-checked when older than ``check_interval_s``."""
        if self._standby is None:
            return StandbyState(False, "no DATABASE_READ_URL")
        with self._lock:
            now = self._clock()
            if self._state is None or now - self._checked_at >= self._interval_s:
                state = measure(self._primary, self._standby, self._max_lag_s)
                if self._state is None or state.use_standby != self._state.use_standby:
                    level = logging.INFO if state.use_standby else logging.WARNING
                    where = "the standby" if state.use_standby else "the primary"
                    log.log(level, "reads go to %s: %s", where, state.reason)
                self._state, self._checked_at = state, now
            return self._state

    def standby_factory(self) -> sessionmaker[Session] | None:
        """The standby's session factory when reads may go there now, else None."""
        return self._factory if self.state().use_standby else None

    def invalidate(self) -> None:
        """Forget the verdict (a read on the standby failed): the next read checks again."""
        with self._lock:
            self._state = None

    def dispose(self) -> None:
        if self._standby is not None:
            self._standby.dispose()
