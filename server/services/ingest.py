"""Store a validated upload batch: idempotent by ``batch_id``, whole or nothing, fast.

Stages, in one transaction on the request's connection: make sure the months' partitions
exist; upsert the run and record the batch id (one statement; when the id is taken, roll
back and answer the stored result, or 409 if the content differs); COPY the observations
and events; move the truck's last state forward (one statement). The truck is
acknowledged only after the commit. The hot path uses psycopg directly (prepared
statements, binary COPY); see docs/server.md for the figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from uuid import UUID

import psycopg
from sqlalchemy import Engine
from sqlalchemy.orm import Session

from domain.upload import ObservationIn, UploadAck, UploadBatch
from server.errors import ConflictError
from server.services import partitions
from server.services.copy_format import (
    EVENT_COLUMNS,
    OBSERVATION_COLUMNS,
    content_digest,
    event_rows,
    observation_rows,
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


def _driver_connection(session: Session) -> psycopg.Connection:
    """The psycopg connection under the session (same transaction)."""
    raw = session.connection().connection.driver_connection
    assert isinstance(raw, psycopg.Connection)
    return raw


def _stored_batch(conn: psycopg.Connection, batch_id: UUID) -> _Stored | None:
    row = conn.execute(
        "SELECT truck_id, content_sha256, run_id, observation_count, event_count, received_at "
        "FROM upload_batches WHERE batch_id = %s",
        (batch_id,),
    ).fetchone()
    return _Stored(*row) if row else None


def _answer_retry(stored: _Stored, truck_id: int, digest: str, batch: UploadBatch) -> UploadAck:
    if stored.truck_id != truck_id:
        raise ConflictError(f"batch_id {batch.batch_id} was already used by another truck")
    if stored.content_sha256 != digest:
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


_RUN_AND_BATCH = """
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
)
SELECT run.id, (SELECT count(*) FROM batch) FROM run
"""


def _upsert_run_and_record_batch(
    conn: psycopg.Connection, truck_id: int, batch: UploadBatch, digest: str, rx: datetime
) -> tuple[int, bool]:
    """The run's id, and False when a concurrent request recorded this batch id first."""
    ends = (batch.observations[:1], batch.observations[-1:], batch.events[:1], batch.events[-1:])
    times = [r.t for records in ends for r in records]
    row = conn.execute(
        _RUN_AND_BATCH,
        {
            "truck": truck_id,
            "client": batch.run_id,
            "cal": batch.calibration_id,
            "start": min(times),
            "end": max(times),
            "n_obs": len(batch.observations),
            "n_ev": len(batch.events),
            "rx": rx,
            "batch": batch.batch_id,
            "sha": digest,
        },
    ).fetchone()
    assert row is not None
    return int(row[0]), bool(row[1])


def _copy(conn: psycopg.Connection, table: str, columns: str, data: bytes, binary: bool) -> None:
    options = " (FORMAT BINARY)" if binary else ""
    if data:
        with conn.cursor() as cur, cur.copy(f"COPY {table} ({columns}) FROM STDIN{options}") as cp:
            cp.write(data)


def latest_position(batch: UploadBatch, received_at: datetime) -> ObservationIn | None:
    """The batch's newest observation by position time (GPS fix, else device time),
    ignoring fixes dated after receipt plus ``POSITION_CLOCK_TOLERANCE_S``."""
    horizon = received_at + timedelta(seconds=POSITION_CLOCK_TOLERANCE_S)
    usable = [o for o in batch.observations if (o.fix_time or o.t) <= horizon]
    return max(usable, key=lambda o: o.fix_time or o.t, default=None)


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
_UPDATE_TRUCK = (
    "UPDATE trucks SET last_report_at = GREATEST(last_report_at, %(rx)s), "
    + ", ".join(
        f"{col} = CASE WHEN {_MOVES} THEN {new} ELSE {col} END" for col, new in _TRUCK_STATE.items()
    )
    + " WHERE id = %(truck)s"
)
"""Last report time always; the state columns only when the position moves forward."""


def _move_truck_state(
    conn: psycopg.Connection, truck_id: int, batch: UploadBatch, received_at: datetime
) -> None:
    newest = latest_position(batch, received_at)
    params: dict[str, object] = {"rx": received_at, "truck": truck_id, "pt": None}
    params.update(lon=None, lat=None, mu=None, speed=None, heading=None, on=None, reason=None)
    if newest is not None:
        params.update(
            pt=newest.fix_time or newest.t,
            lon=newest.lon,
            lat=newest.lat,
            mu=newest.mu,
            speed=newest.speed_mps,
            heading=newest.heading_deg,
            on=newest.applicator_on,
            reason=newest.applicator_reason.value,
        )
    conn.execute(_UPDATE_TRUCK, params)


def _overlap_error(conn: psycopg.Connection, batch: UploadBatch, truck_id: int) -> ConflictError:
    """Name the first observation whose device time is already stored for the run."""
    rows = conn.execute(
        "SELECT o.t FROM observations o JOIN runs r ON r.id = o.run_id "
        "WHERE r.truck_id = %s AND r.client_run_id = %s AND o.t = ANY(%s)",
        (truck_id, batch.run_id, [o.t for o in batch.observations]),
    ).fetchall()
    stored = {r[0] for r in rows}
    index = next((i for i, o in enumerate(batch.observations) if o.t in stored), None)
    where = f"observations[{index}].t" if index is not None else "observations"
    return ConflictError(
        f"{where}: run {batch.run_id!r} already has an observation at this device time "
        "(sent before under another batch_id)"
    )


def store_batch(
    session: Session, engine: Engine, truck_id: int, batch: UploadBatch, received_at: datetime
) -> UploadAck:
    """Store ``batch`` from truck ``truck_id`` whole, or answer the earlier result of a retry.

    Raises ``ConflictError`` when the batch id was used with other content or by another
    truck, or when observations overlap ones stored earlier for the run.
    """
    rows = observation_rows(batch)
    digest = content_digest(batch, rows)
    conn = _driver_connection(session)
    if batch.observations:
        # a batch spans ≤ MAX_BATCH_SPAN_S (domain.upload), so this is one month or two
        months = partitions.months_touched(o.t for o in batch.observations)
        partitions.ensure_months(engine, session.connection(), months)
    # optimistic: a new batch is the common case; a retry shows up as a batch-id conflict
    run_id, recorded = _upsert_run_and_record_batch(conn, truck_id, batch, digest, received_at)
    if not recorded:  # stored before (a retry), or by a concurrent request just now
        session.rollback()
        stored = _stored_batch(_driver_connection(session), batch.batch_id)
        assert stored is not None
        return _answer_retry(stored, truck_id, digest, batch)
    try:
        data = rows.copy_data(run_id, received_at)
        _copy(conn, "observations", OBSERVATION_COLUMNS, data, binary=True)
    except psycopg.errors.UniqueViolation:
        session.rollback()
        raise _overlap_error(_driver_connection(session), batch, truck_id) from None
    events = event_rows(run_id, batch, received_at)
    _copy(conn, "applicator_events", EVENT_COLUMNS, events, binary=False)
    _move_truck_state(conn, truck_id, batch, received_at)
    session.commit()
    return UploadAck(
        batch_id=batch.batch_id,
        run_id=run_id,
        observations_stored=len(batch.observations),
        events_stored=len(batch.events),
        duplicate=False,
        received_at=received_at,
    )
