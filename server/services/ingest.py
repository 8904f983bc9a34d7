"""Store a validated upload batch: idempotent by ``batch_id``, whole or nothing, fast.

Stages, in one transaction: look the batch id up (a retry answers the stored result);
make sure the months' partitions exist; upsert the run; record the batch; COPY the
observations; insert the events; move the truck's last state forward. The truck is
acknowledged only after the commit.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass
from datetime import datetime, timedelta

import psycopg
from sqlalchemy import Engine, insert, text
from sqlalchemy.orm import Session

from domain.upload import ObservationIn, UploadAck, UploadBatch
from server.errors import ConflictError
from server.models import ApplicatorEvent
from server.services import partitions

POSITION_CLOCK_TOLERANCE_S = 60.0
"""A fix dated more than this after receipt never becomes the truck's last position."""

_COPY_OBSERVATIONS = (
    "COPY observations (run_id, t, fix_time, received_at, geom, mu, speed_mps, heading_deg, "
    "applicator_on, applicator_reason, quality, calibration_id) FROM STDIN"
)


def batch_digest(batch: UploadBatch) -> str:
    """SHA-256 of the batch's canonical JSON: equal content, equal digest, however sent."""
    return hashlib.sha256(batch.model_dump_json().encode()).hexdigest()


def ewkb_point_hex(lon: float, lat: float) -> str:
    """Hex EWKB of a 2-D point in SRID 4326 (what PostGIS parses fastest from text COPY)."""
    return struct.pack("<BIIdd", 1, 0x20000001, 4326, lon, lat).hex()


@dataclass(frozen=True)
class _Stored:
    truck_id: int
    content_sha256: str
    run_id: int
    observation_count: int
    event_count: int
    received_at: datetime


def _stored_batch(session: Session, batch: UploadBatch) -> _Stored | None:
    row = session.execute(
        text(
            "SELECT truck_id, content_sha256, run_id, observation_count, event_count, "
            "received_at FROM upload_batches WHERE batch_id = :b"
        ),
        {"b": batch.batch_id},
    ).first()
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


def _upsert_run(session: Session, truck_id: int, batch: UploadBatch, received_at: datetime) -> int:
    ends = (batch.observations[:1], batch.observations[-1:], batch.events[:1], batch.events[-1:])
    times = [r.t for records in ends for r in records]
    return int(
        session.execute(
            text(
                "INSERT INTO runs (truck_id, client_run_id, calibration_id, started_at, ended_at,"
                " observation_count, event_count, first_received_at, last_received_at) "
                "VALUES (:truck, :client, :cal, :start, :end, :n_obs, :n_ev, :rx, :rx) "
                "ON CONFLICT (truck_id, client_run_id) DO UPDATE SET "
                "started_at = LEAST(runs.started_at, EXCLUDED.started_at), "
                "ended_at = GREATEST(runs.ended_at, EXCLUDED.ended_at), "
                "observation_count = runs.observation_count + EXCLUDED.observation_count, "
                "event_count = runs.event_count + EXCLUDED.event_count, "
                "calibration_id = COALESCE(EXCLUDED.calibration_id, runs.calibration_id), "
                "last_received_at = GREATEST(runs.last_received_at, EXCLUDED.last_received_at) "
                "RETURNING id"
            ),
            {
                "truck": truck_id,
                "client": batch.run_id,
                "cal": batch.calibration_id,
                "start": min(times),
                "end": max(times),
                "n_obs": len(batch.observations),
                "n_ev": len(batch.events),
                "rx": received_at,
            },
        ).scalar_one()
    )


def _record_batch(
    session: Session, truck_id: int, run_id: int, batch: UploadBatch, digest: str, rx: datetime
) -> bool:
    """Insert the batch row; False when a concurrent request stored the same id first."""
    inserted = session.execute(
        text(
            "INSERT INTO upload_batches (batch_id, truck_id, run_id, content_sha256, "
            "observation_count, event_count, received_at) "
            "VALUES (:b, :truck, :run, :sha, :n_obs, :n_ev, :rx) "
            "ON CONFLICT (batch_id) DO NOTHING RETURNING id"
        ),
        {
            "b": batch.batch_id,
            "truck": truck_id,
            "run": run_id,
            "sha": digest,
            "n_obs": len(batch.observations),
            "n_ev": len(batch.events),
            "rx": rx,
        },
    ).first()
    return inserted is not None


def _copy_observations(
    session: Session, run_id: int, batch: UploadBatch, received_at: datetime
) -> None:
    raw = session.connection().connection.driver_connection
    assert isinstance(raw, psycopg.Connection)
    cal = batch.calibration_id
    with raw.cursor() as cur, cur.copy(_COPY_OBSERVATIONS) as copy:
        for o in batch.observations:
            copy.write_row(
                (
                    run_id,
                    o.t,
                    o.fix_time,
                    received_at,
                    ewkb_point_hex(o.lon, o.lat),
                    o.mu,
                    o.speed_mps,
                    o.heading_deg,
                    o.applicator_on,
                    o.applicator_reason.value,
                    [q.value for q in o.quality],
                    cal,
                )
            )


def _insert_events(session: Session, run_id: int, batch: UploadBatch, rx: datetime) -> None:
    if not batch.events:
        return
    rows = [
        {
            "run_id": run_id,
            "t": e.t,
            "received_at": rx,
            "event": e.event,
            "reason": e.reason.value,
            "geom": None if e.lat is None else f"SRID=4326;POINT({e.lon} {e.lat})",
        }
        for e in batch.events
    ]
    session.execute(insert(ApplicatorEvent), rows)


def latest_position(batch: UploadBatch, received_at: datetime) -> ObservationIn | None:
    """The batch's newest observation by position time (GPS fix, else device time),
    ignoring fixes dated after receipt plus ``POSITION_CLOCK_TOLERANCE_S``."""
    horizon = received_at + timedelta(seconds=POSITION_CLOCK_TOLERANCE_S)
    usable = [o for o in batch.observations if (o.fix_time or o.t) <= horizon]
    return max(usable, key=lambda o: o.fix_time or o.t, default=None)


def _move_truck_state(
    session: Session, truck_id: int, batch: UploadBatch, received_at: datetime
) -> None:
    session.execute(
        text("UPDATE trucks SET last_report_at = GREATEST(last_report_at, :rx) WHERE id = :truck"),
        {"rx": received_at, "truck": truck_id},
    )
    newest = latest_position(batch, received_at)
    if newest is None:
        return
    session.execute(
        text(
            "UPDATE trucks SET last_position_time = :pt, "
            "last_position = ST_SetSRID(ST_MakePoint(:lon, :lat), 4326), last_mu = :mu, "
            "last_speed_mps = :speed, last_heading_deg = :heading, "
            "last_applicator_on = :on, last_applicator_reason = :reason "
            "WHERE id = :truck AND (last_position_time IS NULL OR last_position_time < :pt)"
        ),
        {
            "pt": newest.fix_time or newest.t,
            "lon": newest.lon,
            "lat": newest.lat,
            "mu": newest.mu,
            "speed": newest.speed_mps,
            "heading": newest.heading_deg,
            "on": newest.applicator_on,
            "reason": newest.applicator_reason.value,
            "truck": truck_id,
        },
    )


def _overlap_error(session: Session, run_id: int, batch: UploadBatch) -> ConflictError:
    """Name the first observation whose device time is already stored for the run."""
    stored = set(
        session.execute(
            text("SELECT t FROM observations WHERE run_id = :r AND t = ANY(:ts)"),
            {"r": run_id, "ts": [o.t for o in batch.observations]},
        ).scalars()
    )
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
    digest = batch_digest(batch)
    stored = _stored_batch(session, batch)
    if stored is not None:
        return _answer_retry(stored, truck_id, digest, batch)
    if batch.observations:
        months = partitions.months_between(batch.observations[0].t, batch.observations[-1].t)
        partitions.ensure_months(engine, session.connection(), months)
    run_id = _upsert_run(session, truck_id, batch, received_at)
    if not _record_batch(session, truck_id, run_id, batch, digest, received_at):
        session.rollback()  # a concurrent request stored this batch id first
        stored = _stored_batch(session, batch)
        assert stored is not None
        return _answer_retry(stored, truck_id, digest, batch)
    try:
        _copy_observations(session, run_id, batch, received_at)
    except psycopg.errors.UniqueViolation:
        session.rollback()
        raise _overlap_error(session, run_id, batch) from None
    _insert_events(session, run_id, batch, received_at)
    _move_truck_state(session, truck_id, batch, received_at)
    session.commit()
    return UploadAck(
        batch_id=batch.batch_id,
        run_id=run_id,
        observations_stored=len(batch.observations),
        events_stored=len(batch.events),
        duplicate=False,
        received_at=received_at,
    )
