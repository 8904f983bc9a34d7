"""Store a checked upload batch: idempotent by ``batch_id``, whole or nothing, fast.

Either format (``upload-batch/1`` or ``/2``) arrives as a ``copy_format.PreparedBatch``.
Stages, in one transaction on the request's connection, in three round trips plus the
commit: (1) one statement upserts the run, records the batch id, moves the truck's last
state forward and says whether the months' partitions exist (when the batch id is taken,
roll back and answer the stored result, or 409 if the content differs; when a partition
is missing, roll back, create it and start again); (2) COPY the observations; (3) COPY
the events, if any. The truck is acknowledged only after the commit. The hot path uses
psycopg directly (prepared statements, binary COPY); see docs/server.md for the figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from uuid import UUID

import psycopg
from sqlalchemy import Engine
from sqlalchemy.orm import Session

from domain.upload import UploadAck
from server.db import driver_connection
from server.errors import ConflictError
from server.services import partitions
from server.services.copy_format import (
    EVENT_COLUMNS,
    OBSERVATION_COLUMNS,
    PreparedBatch,
    event_rows,
)

POSITION_CLOCK_TOLERANCE_S = 60.0
"""A fix dated more than this after receipt never becomes the truck's last position."""


@dataclass(frozen=True)
class _Stored:
    truck_id: int
    content_sha256: str
    run_id: int
    observation_count: int
    event_count: int
    received_at: datetime


def _stored_batch(conn: psycopg.Connection, batch_id: UUID) -> _Stored | None:
    row = conn.execute(
        "SELECT truck_id, content_sha256, run_id, observation_count, event_count, received_at "
        "FROM upload_batches WHERE batch_id = %s",
        (batch_id,),
    ).fetchone()
    return _Stored(*row) if row else None


def _answer_retry(stored: _Stored, truck_id: int, batch: PreparedBatch) -> UploadAck:
    if stored.truck_id != truck_id:
        raise ConflictError(f"batch_id {batch.batch_id} was already used by another truck")
    if stored.content_sha256 != batch.digest:
        raise ConflictError(
            f"batch_id {batch.batch_id} was already stored with different content; "
            "a new batch needs a new batch_id"
        )
    return UploadAck(
        batch_id=batch.batch_id,
        run_id=stored.run_id,
        observations_stored=stored.observation_count,
        events_stored=stored.event_count,
        duplicate=True,
        received_at=stored.received_at,
    )


_MOVES = (
    "(%(pt)s::timestamptz IS NOT NULL"
    " AND (last_position_time IS NULL OR last_position_time < %(pt)s))"
)
_TRUCK_STATE = {
    "last_position_time": "%(pt)s",
    "last_position": "ST_SetSRID(ST_MakePoint(%(lon)s, %(lat)s), 4326)",
    "last_mu": "%(mu)s",
    "last_speed_mps": "%(speed)s",
    "last_heading_deg": "%(heading)s",
    "last_applicator_on": "%(on)s",
    "last_applicator_reason": "%(reason)s",
}
_MOVE_TRUCK = (
    "UPDATE trucks SET last_report_at = GREATEST(last_report_at, %(rx)s), "
    + ", ".join(
        f"{col} = CASE WHEN {_MOVES} THEN {new} ELSE {col} END" for col, new in _TRUCK_STATE.items()
    )
    + " WHERE id = %(truck)s AND EXISTS (SELECT 1 FROM batch) RETURNING 1"
)
"""Last report time always; the state columns only when the position moves forward;
nothing when the batch id was taken (a retry)."""

_RUN_AND_BATCH = f"""
WITH run AS (
    INSERT INTO runs (truck_id, client_run_id, calibration_id, started_at, ended_at,
                      observation_count, event_count, first_received_at, last_received_at)
    VALUES (%(truck)s, %(client)s, %(cal)s, %(start)s, %(end)s, %(n_obs)s, %(n_ev)s,
            %(rx)s, %(rx)s)
    ON CONFLICT (truck_id, client_run_id) DO UPDATE SET
        started_at = LEAST(runs.started_at, EXCLUDED.started_at),
        ended_at = GREATEST(runs.ended_at, EXCLUDED.ended_at),
        observation_count = runs.observation_count + EXCLUDED.observation_count,
        event_count = runs.event_count + EXCLUDED.event_count,
        calibration_id = COALESCE(EXCLUDED.calibration_id, runs.calibration_id),
        last_received_at = GREATEST(runs.last_received_at, EXCLUDED.last_received_at)
    RETURNING id
), batch AS (
    INSERT INTO upload_batches (batch_id, truck_id, run_id, content_sha256,
                                observation_count, event_count, received_at)
    SELECT %(batch)s, %(truck)s, run.id, %(sha)s, %(n_obs)s, %(n_ev)s, %(rx)s FROM run
    ON CONFLICT (batch_id) DO NOTHING
    RETURNING id
), moved AS ({_MOVE_TRUCK})
SELECT run.id, (SELECT count(*) FROM batch),
       (SELECT count(*) FROM pg_class WHERE relname = ANY(%(parts)s) AND relispartition)
FROM run
"""
"""Stage 1 in one round trip: run, batch id, truck state, and the partition check."""


def _run_and_batch(
    conn: psycopg.Connection, truck_id: int, batch: PreparedBatch, rx: datetime
) -> tuple[int, bool, bool]:
    """The run's id; False when the batch id was recorded before (a retry, or a concurrent
    request just now); False when a partition the observations need is missing."""
    p = batch.newest_position
    params: dict[str, object] = {
        "truck": truck_id,
        "client": batch.run_id,
        "cal": batch.calibration_id,
        "start": batch.first_t,
        "end": batch.last_t,
        "n_obs": batch.observation_count,
        "n_ev": len(batch.events),
        "rx": rx,
        "batch": batch.batch_id,
        "sha": batch.digest,
        "parts": [partitions.partition_name(*m) for m in batch.months],
        "pt": p.time if p else None,
        "lon": p.lon if p else None,
        "lat": p.lat if p else None,
        "mu": p.mu if p else None,
        "speed": p.speed_mps if p else None,
        "heading": p.heading_deg if p else None,
        "on": p.applicator_on if p else None,
        "reason": p.applicator_reason if p else None,
    }
    row = conn.execute(_RUN_AND_BATCH, params).fetchone()
    assert row is not None
    return int(row[0]), bool(row[1]), int(row[2]) == len(batch.months)


def _copy(conn: psycopg.Connection, table: str, columns: str, data: bytes, binary: bool) -> None:
    options = " (FORMAT BINARY)" if binary else ""
    if data:
        with conn.cursor() as cur, cur.copy(f"COPY {table} ({columns}) FROM STDIN{options}") as cp:
            cp.write(data)


def _overlap_error(conn: psycopg.Connection, batch: PreparedBatch, truck_id: int) -> ConflictError:
    """Name the first observation whose device time is already stored for the run."""
    times = batch.observation_times()
    rows = conn.execute(
        "SELECT o.t FROM observations o JOIN runs r ON r.id = o.run_id "
        "WHERE r.truck_id = %s AND r.client_run_id = %s AND o.t = ANY(%s)",
        (truck_id, batch.run_id, times),
    ).fetchall()
    stored = {r[0] for r in rows}
    index = next((i for i, t in enumerate(times) if t in stored), None)
    where = f"observations[{index}].t" if index is not None else "observations"
    return ConflictError(
        f"{where}: run {batch.run_id!r} already has an observation at this device time "
        "(sent before under another batch_id)"
    )


def store_batch(
    session: Session, engine: Engine, truck_id: int, batch: PreparedBatch, received_at: datetime
) -> UploadAck:
    """Store ``batch`` from truck ``truck_id`` whole, or answer the earlier result of a retry.

    Raises ``ConflictError`` when the batch id was used with other content or by another
    truck, or when observations overlap ones stored earlier for the run.
    """
    conn = driver_connection(session)
    # optimistic: a new batch into existing partitions is the common case
    run_id, recorded, partitioned = _run_and_batch(conn, truck_id, batch, received_at)
    if recorded and not partitioned:  # a new month: make it, then start again
        session.rollback()
        partitions.create_months(engine, batch.months)
        conn = driver_connection(session)
        run_id, recorded, partitioned = _run_and_batch(conn, truck_id, batch, received_at)
    if not recorded:  # stored before (a retry), or by a concurrent request just now
        session.rollback()
        stored = _stored_batch(driver_connection(session), batch.batch_id)
        assert stored is not None
        return _answer_retry(stored, truck_id, batch)
    try:
        data = batch.copy_rows(run_id, truck_id, received_at)
        _copy(conn, "observations", OBSERVATION_COLUMNS, data, binary=True)
    except psycopg.errors.UniqueViolation:
        session.rollback()
        raise _overlap_error(driver_connection(session), batch, truck_id) from None
    events = event_rows(run_id, truck_id, batch.events, received_at)
    _copy(conn, "applicator_events", EVENT_COLUMNS, events, binary=False)
    session.commit()
    return UploadAck(
        batch_id=batch.batch_id,
        run_id=run_id,
        observations_stored=batch.observation_count,
        events_stored=len(batch.events),
        duplicate=False,
        received_at=received_at,
    )
