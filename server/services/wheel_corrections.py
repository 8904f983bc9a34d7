"""Accepting the fleet's correction of a truck's wheel, and what its route package carries.

An admin accepts the estimate of the truck's *current* wheel over a window (the
calibration id of its latest data there). The correction is recorded with who and when;
the truck's route package then carries it (``wheel_correction``), the truck applies it and
stamps its data with the correction's new calibration id. When the estimate came from
data that an earlier correction already produced, the two compose (the new one goes on
top), so the truck always applies one affine map to its own calibration's μ.
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import select, text
from sqlalchemy.orm import Session

from domain.route_package import WheelCorrectionAdvice
from server.errors import ConflictError, FieldProblem, InvalidInputError, NotFoundError
from server.models.wheel_corrections import WheelCorrection
from server.schemas.fleet_calibration import WheelCorrectionOut
from server.services.fleet_calibration import CalibrationConfig, calibrate
from server.services.friction_map import Window

FLEET_ID_MARK = "+fleet-"
"""A correction's calibration id is ``<base id>+fleet-<n>`` (``fleet-<n>`` without one)."""
GAIN_RANGE = (0.5, 2.0)
"""A correction's gain must lie within (domain.route_package.WheelCorrectionAdvice)."""
OFFSET_RANGE_MU = (-0.5, 0.5)


def active(session: Session, truck_id: int) -> WheelCorrection | None:
    """The truck's latest accepted correction not revoked."""
    return session.scalars(
        select(WheelCorrection)
        .where(WheelCorrection.truck_id == truck_id, WheelCorrection.revoked_at.is_(None))
        .order_by(WheelCorrection.id.desc())
        .limit(1)
    ).first()


def advice(session: Session, truck_id: int) -> WheelCorrectionAdvice | None:
    """What the truck's route package carries."""
    c = active(session, truck_id)
    if c is None:
        return None
    return WheelCorrectionAdvice(
        calibration_id=c.calibration_id,
        base_calibration_id=c.base_calibration_id,
        gain=c.gain,
        offset_mu=c.offset_mu,
        bias_mu=c.bias_mu,
        pairs=c.pairs,
        accepted_at=c.accepted_at,
        accepted_by=c.accepted_by,
    )


def _base_of(calibration_id: str | None, current: WheelCorrection | None) -> str | None:
    """The truck's own calibration id under the data's calibration id."""
    if current is not None and calibration_id == current.calibration_id:
        return current.base_calibration_id
    return calibration_id


def accept(
    session: Session, truck_id: int, window: Window, cfg: CalibrationConfig, by: str
) -> WheelCorrectionOut:
    """Record the correction of the truck's current wheel estimated over ``window``."""
    if session.execute(text("SELECT 1 FROM trucks WHERE id = :t"), {"t": truck_id}).first() is None:
        raise NotFoundError(f"truck {truck_id} does not exist")
    wheel = next(
        (w for w in calibrate(session, window, cfg).wheels if w.truck_id == truck_id and w.current),
        None,
    )
    if wheel is None:
        raise ConflictError(
            f"truck {truck_id} shared no road piece with another truck between "
            f"{window.since.isoformat()} and {window.until.isoformat()}: nothing to accept"
        )
    if wheel.pairs < cfg.min_pairs:
        raise ConflictError(
            f"truck {truck_id}'s estimate rests on {wheel.pairs} pairs of passes; "
            f"{cfg.min_pairs} are needed (FRICTIONMAP_FLEET_CALIBRATION_MIN_PAIRS)"
        )
    current = active(session, truck_id)
    gain, offset = wheel.correction.gain, wheel.correction.offset_mu
    if current is not None and wheel.calibration_id == current.calibration_id:
        # the data were already corrected: new ∘ old
        gain, offset = gain * current.gain, gain * current.offset_mu + offset
    in_range = OFFSET_RANGE_MU[0] <= offset <= OFFSET_RANGE_MU[1]
    if not (GAIN_RANGE[0] < gain < GAIN_RANGE[1] and in_range):
        raise ConflictError(
            f"the correction gain {gain:.3f}, offset {offset:+.3f} μ is beyond what a "
            f"wheel correction may be (gain {GAIN_RANGE}, offset {OFFSET_RANGE_MU}): "
            "recalibrate the wheel by hand"
        )
    base = _base_of(wheel.calibration_id, current)
    next_id = int(
        session.execute(
            text("SELECT nextval(pg_get_serial_sequence('wheel_corrections', 'id'))")
        ).scalar_one()
    )
    new_id = f"{base[:48]}{FLEET_ID_MARK}{next_id}" if base else f"{FLEET_ID_MARK[1:]}{next_id}"
    row = WheelCorrection(
        id=next_id,
        truck_id=truck_id,
        calibration_id=new_id,
        base_calibration_id=base,
        estimated_calibration_id=wheel.calibration_id,
        gain=gain,
        offset_mu=offset,
        bias_mu=wheel.bias_mu,
        wheel_gain=wheel.gain,
        pairs=wheel.pairs,
        since=window.since,
        until=window.until,
        accepted_by=by,
    )
    session.add(row)
    session.commit()
    session.refresh(row)
    return WheelCorrectionOut.model_validate(row, from_attributes=True)


def revoke(session: Session, truck_id: int, by: str, now: datetime | None = None) -> None:
    """Withdraw the truck's active correction (its package then carries none)."""
    current = active(session, truck_id)
    if current is None:
        raise NotFoundError(f"truck {truck_id} has no accepted wheel correction")
    current.revoked_at = now or datetime.now(UTC)
    current.revoked_by = by
    session.commit()


def history(session: Session, truck_id: int | None) -> list[WheelCorrectionOut]:
    q = select(WheelCorrection).order_by(WheelCorrection.id.desc()).limit(500)
    if truck_id is not None:
        q = q.where(WheelCorrection.truck_id == truck_id)
    return [WheelCorrectionOut.model_validate(r, from_attributes=True) for r in session.scalars(q)]


def check_window(since: datetime, until: datetime, max_days: float) -> Window:
    """``since < until``, at most ``max_days`` apart (bounds the work of a fit)."""
    if since >= until:
        raise InvalidInputError(
            f"since {since.isoformat()} is not before until {until.isoformat()}",
            [FieldProblem(field="since", message="must be before until", type="out_of_order")],
        )
    if (until - since).total_seconds() > max_days * 86_400:
        raise InvalidInputError(
            f"the window spans more than {max_days:g} days",
            [
                FieldProblem(
                    field="since",
                    message=f"at most {max_days:g} days before until",
                    type="too_long",
                )
            ],
        )
    return Window(since, until)
