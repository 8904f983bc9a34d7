"""The on-disk outbox: observations and applicator events waiting for upload (SQLite, WAL).

Store-and-forward: the recorder puts records in, the uplink takes *batches* out and acks
them once the server has stored them.

* **Batches are made once.** :meth:`Outbox.next_batch` returns the oldest pending batch;
  only when there is none does it move the oldest records into a new one, in one
  transaction, with a fresh ``batch_id`` and its exact ``upload-batch/1`` JSON body. The
  batch survives restarts unchanged, so a retry after a timeout, a crash or a reboot
  re-sends the same id with the same content, which the server stores once (issue 5);
  the uplink may send it in its columnar ``upload-batch/2`` form, derived from these
  bytes deterministically (``domain.upload.columnar_from_v1``).
* **Size bound.** At most ``max_observations`` observations wait outside batches. When a
  put would exceed it, the *oldest* waiting observations are dropped and counted
  (``dropped_observations``, persisted); applicator events are never dropped (they are a
  few per minute, and they say where material went). At 5 observations/s the default
  bound of 2 million keeps about 4.6 days of driving offline (about 0.6 GB).
* **Quarantine.** A batch the server refuses for good (409 conflict, 4xx validation) is
  kept aside, never retried, and counted in the backlog for someone to look at.
* **Durability.** WAL journal with ``synchronous=FULL``: every commit is fsynced, so a
  power loss (the usual way a truck's computer stops: ignition off) loses nothing that
  was committed. ``NORMAL`` would be safe against a crashed or killed agent but could
  lose the last commits on power loss. The recorder commits about once a second (a group
  of observations per put), so the fsync per commit costs little on an SSD or SD card.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from domain.upload import (
    MAX_BATCH_SPAN_S,
    MAX_RECORDS_PER_BATCH,
    ApplicatorEventIn,
    ObservationIn,
)


def _within_span(rows: list[tuple[int, str, float, str]]) -> list[tuple[int, str, float, str]]:
    """The leading records that fit one batch's time span (``MAX_BATCH_SPAN_S``): after a
    clock jump or a day parked mid-run, the rest goes into the next batch."""
    lo = hi = rows[0][2]
    for i, row in enumerate(rows):
        lo, hi = min(lo, row[2]), max(hi, row[2])
        if hi - lo > MAX_BATCH_SPAN_S:
            return rows[:i]
    return rows


_SCHEMA = """
CREATE TABLE IF NOT EXISTS records (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    kind TEXT NOT NULL CHECK (kind IN ('observation', 'event')),
    run_id TEXT NOT NULL,
    calibration_id TEXT,
    t REAL NOT NULL,
    payload TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS records_observations ON records (id) WHERE kind = 'observation';
CREATE TABLE IF NOT EXISTS batches (
    batch_id TEXT PRIMARY KEY,
    run_id TEXT NOT NULL,
    created_at REAL NOT NULL,
    body TEXT NOT NULL,
    n_observations INTEGER NOT NULL,
    n_events INTEGER NOT NULL,
    first_t REAL,
    state TEXT NOT NULL DEFAULT 'pending' CHECK (state IN ('pending', 'quarantined')),
    attempts INTEGER NOT NULL DEFAULT 0,
    last_error TEXT
);
CREATE TABLE IF NOT EXISTS counters (name TEXT PRIMARY KEY, value INTEGER NOT NULL);
"""

MAX_OBSERVATIONS_DEFAULT = 2_000_000


class OutboxError(RuntimeError):
    """The outbox file cannot be opened or written."""


@dataclass(frozen=True)
class PendingBatch:
    batch_id: uuid.UUID
    run_id: str
    body: bytes
    n_observations: int
    n_events: int
    attempts: int


@dataclass(frozen=True)
class Backlog:
    """What waits for upload (quarantined batches apart); ``oldest_age_s`` None if nothing."""

    observations: int
    events: int
    pending_batches: int
    quarantined_batches: int
    dropped_observations: int
    duplicates_dropped: int
    oldest_age_s: float | None

    @property
    def records(self) -> int:
        return self.observations + self.events


class Outbox:
    """A SQLite outbox shared by the recorder and the uplink (thread-safe, one process)."""

    def __init__(
        self,
        path: Path,
        max_observations: int = MAX_OBSERVATIONS_DEFAULT,
        batch_max_records: int = 2000,
    ) -> None:
        if max_observations < 1:
            raise ValueError(f"max_observations must be >= 1, got {max_observations}")
        if not 1 <= batch_max_records <= MAX_RECORDS_PER_BATCH:
            raise ValueError(
                f"batch_max_records must be in 1..{MAX_RECORDS_PER_BATCH}, got {batch_max_records}"
            )
        self.path = path
        self.max_observations = max_observations
        self.batch_max_records = batch_max_records
        self._lock = threading.Lock()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("PRAGMA busy_timeout=5000")
            self._db.executescript(_SCHEMA)
        except (sqlite3.Error, OSError) as exc:
            raise OutboxError(f"outbox {path}: {exc}") from exc
        (self._waiting_obs,) = self._db.execute(
            "SELECT count(*) FROM records WHERE kind = 'observation'"
        ).fetchone()

    # -- in ---------------------------------------------------------------------------

    def put(
        self,
        run_id: str,
        observations: Sequence[ObservationIn] = (),
        events: Sequence[ApplicatorEventIn] = (),
        calibration_id: str | None = None,
    ) -> None:
        """Queue records in one transaction (all or nothing)."""
        rows = [
            ("observation", run_id, calibration_id, o.t.timestamp(), o.model_dump_json())
            for o in observations
        ] + [
            ("event", run_id, calibration_id, e.t.timestamp(), e.model_dump_json()) for e in events
        ]
        if not rows:
            return
        with self._lock:
            waiting = self._waiting_obs + len(observations)
            excess = waiting - self.max_observations
            with self._tx():
                self._db.executemany(
                    "INSERT INTO records (kind, run_id, calibration_id, t, payload) "
                    "VALUES (?, ?, ?, ?, ?)",
                    rows,
                )
                if excess > 0:  # the size bound: drop the oldest observations, never events
                    self._db.execute(
                        "DELETE FROM records WHERE id IN (SELECT id FROM records "
                        "WHERE kind = 'observation' ORDER BY id LIMIT ?)",
                        (excess,),
                    )
                    self._bump("dropped_observations", excess)
            self._waiting_obs = waiting - max(0, excess)

    # -- out --------------------------------------------------------------------------

    def next_batch(self) -> PendingBatch | None:
        """The oldest pending batch, made now from the oldest records if there is none."""
        with self._lock:
            row = self._db.execute(
                "SELECT batch_id, run_id, body, n_observations, n_events, attempts "
                "FROM batches WHERE state = 'pending' ORDER BY created_at, rowid LIMIT 1"
            ).fetchone()
            if row is None:
                with self._tx():
                    row = self._make_batch()
            if row is None:
                return None
            return PendingBatch(uuid.UUID(row[0]), row[1], row[2].encode(), *row[3:])

    def _make_batch(self) -> tuple[str, str, str, int, int, int] | None:
        head = self._db.execute(
            "SELECT run_id, calibration_id FROM records ORDER BY id LIMIT 1"
        ).fetchone()
        if head is None:
            return None
        run_id, calibration_id = head
        rows = self._db.execute(
            "SELECT id, kind, t, payload FROM records WHERE run_id = ? AND calibration_id IS ? "
            "ORDER BY id LIMIT ?",
            (run_id, calibration_id, self.batch_max_records),
        ).fetchall()
        rows = _within_span(rows)
        chosen: dict[str, list[tuple[float, str]]] = {"observation": [], "event": []}
        for _, kind, t, payload in rows:
            chosen[kind].append((t, payload))
        duplicates = 0
        lists: dict[str, list[str]] = {}
        for kind, items in chosen.items():
            items.sort(key=lambda item: item[0])  # stable: equal times keep their order
            kept: list[str] = []
            last_t: float | None = None
            for t, payload in items:
                if last_t is not None and t <= last_t:
                    duplicates += 1  # the wire format needs strictly increasing times
                    continue
                kept.append(payload)
                last_t = t
            lists[kind] = kept
        batch_id = str(uuid.uuid4())
        header = {"batch_id": batch_id, "run_id": run_id, "calibration_id": calibration_id}
        body = (
            json.dumps(header)[:-1]
            + ', "observations": ['
            + ",".join(lists["observation"])
            + '], "events": ['
            + ",".join(lists["event"])
            + "]}"
        )
        first_t = min((r[2] for r in rows), default=None)
        n_obs, n_ev = len(lists["observation"]), len(lists["event"])
        self._db.execute(
            "INSERT INTO batches (batch_id, run_id, created_at, body, n_observations, "
            "n_events, first_t) VALUES (?, ?, ?, ?, ?, ?, ?)",
            (batch_id, run_id, time.time(), body, n_obs, n_ev, first_t),
        )
        ids = [(r[0],) for r in rows]
        self._db.executemany("DELETE FROM records WHERE id = ?", ids)
        self._waiting_obs -= len(chosen["observation"])
        if duplicates:
            self._bump("duplicates_dropped", duplicates)
        return batch_id, run_id, body, n_obs, n_ev, 0

    def ack(self, batch_id: uuid.UUID) -> None:
        """The server stored the batch: forget it."""
        with self._lock, self._tx():
            self._db.execute("DELETE FROM batches WHERE batch_id = ?", (str(batch_id),))

    def failed_attempt(self, batch_id: uuid.UUID, error: str) -> None:
        """A transient failure; the batch stays pending, unchanged."""
        with self._lock, self._tx():
            self._db.execute(
                "UPDATE batches SET attempts = attempts + 1, last_error = ? WHERE batch_id = ?",
                (error[:2000], str(batch_id)),
            )

    def quarantine(self, batch_id: uuid.UUID, error: str) -> None:
        """A permanent refusal: keep the batch aside, never send it again."""
        with self._lock, self._tx():
            self._db.execute(
                "UPDATE batches SET state = 'quarantined', attempts = attempts + 1, "
                "last_error = ? WHERE batch_id = ?",
                (error[:2000], str(batch_id)),
            )

    def quarantined(self) -> list[tuple[uuid.UUID, str]]:
        """Quarantined batches and why the server refused them."""
        with self._lock:
            rows = self._db.execute(
                "SELECT batch_id, last_error FROM batches WHERE state = 'quarantined' "
                "ORDER BY created_at"
            ).fetchall()
        return [(uuid.UUID(b), e or "") for b, e in rows]

    # -- state ------------------------------------------------------------------------

    def backlog(self, now: float | None = None) -> Backlog:
        now = time.time() if now is None else now
        with self._lock:
            (obs, ev, first) = self._db.execute(
                "SELECT coalesce(sum(kind = 'observation'), 0), coalesce(sum(kind = 'event'), 0), "
                "min(t) FROM records"
            ).fetchone()
            (b_obs, b_ev, pending, b_first) = self._db.execute(
                "SELECT coalesce(sum(n_observations), 0), coalesce(sum(n_events), 0), "
                "count(*), min(first_t) FROM batches WHERE state = 'pending'"
            ).fetchone()
            (quarantined,) = self._db.execute(
                "SELECT count(*) FROM batches WHERE state = 'quarantined'"
            ).fetchone()
            counters = dict(self._db.execute("SELECT name, value FROM counters").fetchall())
        oldest = min((x for x in (first, b_first) if x is not None), default=None)
        return Backlog(
            observations=obs + b_obs,
            events=ev + b_ev,
            pending_batches=pending,
            quarantined_batches=quarantined,
            dropped_observations=counters.get("dropped_observations", 0),
            duplicates_dropped=counters.get("duplicates_dropped", 0),
            oldest_age_s=None if oldest is None else max(0.0, now - oldest),
        )

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- helpers ----------------------------------------------------------------------

    def _bump(self, name: str, by: int) -> None:
        self._db.execute(
            "INSERT INTO counters (name, value) VALUES (?, ?) "
            "ON CONFLICT (name) DO UPDATE SET value = value + excluded.value",
            (name, by),
        )

    def _tx(self) -> _Transaction:
        return _Transaction(self._db)


class _Transaction:
    def __init__(self, db: sqlite3.Connection) -> None:
        self._db = db

    def __enter__(self) -> None:
        self._db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *_: object) -> None:
        if exc_type is None:
            self._db.execute("COMMIT")
        else:
            self._db.execute("ROLLBACK")
