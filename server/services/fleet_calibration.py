"""Cross-calibration of the fleet's wheels: each wheel's bias and gain against the fleet.

Trucks that pass the same road piece within a short time on an unchanged surface must
read the same μ. The passes come from ``road_piece_stats`` (the map's snapping of
observations to pieces, ``server.services.map_refresh``): one pass is one run on one piece
within one UTC hour, and its μ is the mean of that run's observations from its first to
its last time on the piece. Passes are grouped into *cells*: one piece, one time bucket
(``fleet_calibration_bucket_s``), one surface state (a pass whose material landed on the
piece ends the state: later passes read a treated road). A wheel is one truck under one
calibration id. The fit is :mod:`server.services.wheel_fit`; the model is in docs/maps.md.

:func:`flagged_trucks` is what alerts call: the wheels flagged in a window.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from datetime import datetime

import numpy as np
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.vocabulary import QualityFlag
from server.errors import FieldProblem, InvalidInputError
from server.schemas.fleet_calibration import (
    Correction,
    FlaggedWheel,
    FleetCalibration,
    Thresholds,
    WheelEstimate,
)
from server.services import wheel_fit
from server.services.friction_map import Window
from server.settings import Settings

MAX_PASS_S = 60.0
"""A run longer than this on one ≤ 50 m piece within an hour (stopped, or two passes) is
left out: its mean is not one pass's."""
MIN_PASS_OBSERVATIONS = 3
"""A pass needs this many observations (0.6 s at 5 per second) for its mean."""
SUSPECT_FLAGS = (
    QualityFlag.NO_FIX,
    QualityFlag.DEAD_RECKONED,
    QualityFlag.SENSOR_GAP,
    QualityFlag.ACCEL_FALLBACK,
)
"""Observations with these flags are left out: their place or their μ is in doubt."""
MAX_PASSES = 200_000
"""A fit's bound (a bootstrap of 100 refits of this many passes takes some seconds)."""
BOOTSTRAP_REPLICATES = 100
BOOTSTRAP_SEED = 20_100_7
"""A fixed seed: the same data always give the same intervals."""


@dataclass(frozen=True)
class CalibrationConfig:
    bucket_s: float = 1800.0
    bias_mu: float = 0.05
    gain: float = 0.08
    min_pairs: int = 30

    @classmethod
    def from_settings(cls, settings: Settings) -> CalibrationConfig:
        return cls(
            settings.fleet_calibration_bucket_s,
            settings.fleet_calibration_bias_mu,
            settings.fleet_calibration_gain,
            settings.fleet_calibration_min_pairs,
        )

    @property
    def thresholds(self) -> Thresholds:
        return Thresholds(
            bias_mu=self.bias_mu, gain=self.gain, min_pairs=self.min_pairs, bucket_s=self.bucket_s
        )


@dataclass(frozen=True)
class PassRow:
    piece_id: int
    truck_id: int
    calibration_id: str | None
    first_t: datetime
    treated: bool
    mu: float


_PASSES_SQL = text(
    """
WITH st AS (
    SELECT piece_id, run_id, truck_id, first_t, last_t, treated
    FROM road_piece_stats
    WHERE hour >= date_trunc('hour', CAST(:since AS timestamptz), 'UTC') AND hour < :until
      AND first_t >= :since AND first_t < :until
      AND last_t - first_t <= make_interval(secs => :max_pass_s)
), shared AS (
    SELECT piece_id FROM st GROUP BY piece_id HAVING count(DISTINCT truck_id) >= 2
)
SELECT st.piece_id, st.truck_id, o.calibration_id, st.first_t, st.treated,
       avg(o.mu) AS mu
FROM st JOIN shared USING (piece_id)
JOIN observations o ON o.run_id = st.run_id AND o.t >= st.first_t AND o.t <= st.last_t
WHERE o.t >= :since AND o.t < CAST(:until AS timestamptz) + interval '1 hour'
  AND NOT (o.quality && CAST(:suspect AS varchar[]))
GROUP BY st.piece_id, st.run_id, st.truck_id, st.first_t, st.treated, o.calibration_id
HAVING count(*) >= :min_obs
ORDER BY st.piece_id, st.first_t, st.truck_id
"""
)


def load_passes(session: Session, window: Window) -> list[PassRow]:
    """The passes in the window over pieces that at least two trucks passed."""
    rows = session.execute(
        _PASSES_SQL,
        {
            "since": window.since,
            "until": window.until,
            "max_pass_s": MAX_PASS_S,
            "min_obs": MIN_PASS_OBSERVATIONS,
            "suspect": [f.value for f in SUSPECT_FLAGS],
        },
    ).all()
    return [PassRow(r[0], r[1], r[2], r[3], bool(r[4]), float(r[5])) for r in rows]


Unit = tuple[int, str | None]
"""A wheel: (truck id, calibration id on its data)."""


def cells_of(passes: list[PassRow], bucket_s: float) -> list[int]:
    """Each pass's cell: piece, time bucket, surface state (passes sorted by piece, time).

    The pass that treated the piece still read the untreated road (the wheel runs ahead
    of the applicator); the passes after it start a new state.
    """
    keys: dict[tuple[int, int, int], int] = {}
    out = []
    state: dict[tuple[int, int], int] = defaultdict(int)
    for p in passes:
        bucket = int(p.first_t.timestamp() // bucket_s)
        key = (p.piece_id, bucket)
        out.append(keys.setdefault((*key, state[key]), len(keys)))
        if p.treated:
            state[key] += 1
    return out


@dataclass(frozen=True)
class Shared:
    """The passes in cells read by at least two wheels, as the fit takes them."""

    passes: wheel_fit.Passes
    units: list[Unit]
    rows: list[PassRow]


def shared_passes(passes: list[PassRow], bucket_s: float) -> Shared:
    cell_of = cells_of(passes, bucket_s)
    units_in: dict[int, set[Unit]] = defaultdict(set)
    for p, c in zip(passes, cell_of, strict=True):
        units_in[c].add((p.truck_id, p.calibration_id))
    keep = [i for i, c in enumerate(cell_of) if len(units_in[c]) >= 2]
    units = sorted(
        {(passes[i].truck_id, passes[i].calibration_id) for i in keep},
        key=lambda u: (u[0], u[1] or ""),
    )
    unit_ix = {u: k for k, u in enumerate(units)}
    cell_ix: dict[int, int] = {}
    cells = [cell_ix.setdefault(cell_of[i], len(cell_ix)) for i in keep]
    rows = [passes[i] for i in keep]
    return Shared(
        wheel_fit.Passes(
            np.asarray(cells, dtype=np.intp),
            np.asarray([unit_ix[(r.truck_id, r.calibration_id)] for r in rows], dtype=np.intp),
            np.asarray([r.mu for r in rows], dtype=float),
            len(units),
        ),
        units,
        rows,
    )


def pair_counts(p: wheel_fit.Passes) -> tuple[np.ndarray, np.ndarray]:
    """Per wheel: pairs of its passes with other wheels' in the same cell; cells shared."""
    key, n = np.unique(p.cell.astype(np.int64) * p.n_units + p.unit, return_counts=True)
    cell, unit = key // p.n_units, key % p.n_units
    others = np.bincount(cell, n, minlength=p.n_cells)[cell] - n
    pairs = np.bincount(unit, n * others, minlength=p.n_units).astype(np.int64)
    cells = np.bincount(unit, others > 0, minlength=p.n_units).astype(np.int64)
    return pairs, cells


def _interval(samples: np.ndarray) -> tuple[float, float]:
    finite = samples[np.isfinite(samples)]
    lo, hi = np.percentile(finite, [2.5, 97.5]) if finite.size else (np.nan, np.nan)
    return float(lo), float(hi)


def _judge(
    cfg: CalibrationConfig,
    pairs: int,
    bias: float,
    bias_ci: tuple[float, float],
    gain: float,
    gain_ci: tuple[float, float] | None,
) -> list[str]:
    """Why a wheel is flagged: a drift beyond a threshold that its interval confirms."""
    if pairs < cfg.min_pairs:
        return []
    reasons = []
    if abs(bias) >= cfg.bias_mu and not bias_ci[0] <= 0.0 <= bias_ci[1]:
        reasons.append(f"bias {bias:+.3f} μ (threshold {cfg.bias_mu:.3f})")
    if gain_ci is not None and abs(gain - 1.0) >= cfg.gain and not gain_ci[0] <= 1 <= gain_ci[1]:
        reasons.append(f"gain {gain:.3f} (threshold ±{cfg.gain:.0%})")
    return reasons


def _latest_calibration(rows: list[PassRow]) -> dict[int, str | None]:
    latest: dict[int, tuple[datetime, str | None]] = {}
    for r in rows:
        if r.truck_id not in latest or r.first_t > latest[r.truck_id][0]:
            latest[r.truck_id] = (r.first_t, r.calibration_id)
    return {t: c for t, (_, c) in latest.items()}


def _truck_names(session: Session, ids: list[int]) -> dict[int, str]:
    rows = session.execute(text("SELECT id, name FROM trucks WHERE id = ANY(:ids)"), {"ids": ids})
    return {int(r[0]): str(r[1]) for r in rows}


def calibrate(session: Session, window: Window, cfg: CalibrationConfig) -> FleetCalibration:
    """Every wheel in the window against the fleet (``GET /api/v1/fleet/calibration``)."""
    passes = load_passes(session, window)
    if len(passes) > MAX_PASSES:
        raise InvalidInputError(
            f"the window holds {len(passes)} passes over shared road; at most {MAX_PASSES} "
            "are fitted at once: give a shorter window (since, until)",
            [FieldProblem(field="since", message="window too large", type="too_many_passes")],
        )
    shared = shared_passes(passes, cfg.bucket_s)
    p = shared.passes
    empty = FleetCalibration(
        since=window.since,
        until=window.until,
        mu_ref=None,
        scale_mu=None,
        cells=0,
        passes=0,
        thresholds=cfg.thresholds,
        wheels=[],
    )
    if p.n_units < 2:
        return empty
    fit = wheel_fit.fit(p)
    boot_bias, boot_gain = wheel_fit.bootstrap(
        p, BOOTSTRAP_REPLICATES, np.random.default_rng(BOOTSTRAP_SEED), fit
    )
    pairs, cells = pair_counts(p)
    passes_per_unit = np.bincount(p.unit, minlength=p.n_units)
    names = _truck_names(session, sorted({u[0] for u in shared.units}))
    current = _latest_calibration(shared.rows)
    wheels = []
    for k, (truck_id, cal_id) in enumerate(shared.units):
        bias, gain = float(fit.bias_mu[k]), float(fit.gain[k])
        bias_ci = _interval(boot_bias[:, k])
        gain_ci = _interval(boot_gain[:, k]) if fit.gain_fitted[k] else None
        reasons = _judge(cfg, int(pairs[k]), bias, bias_ci, gain, gain_ci)
        if pairs[k] < cfg.min_pairs:
            note = f"not judged: {int(pairs[k])} pairs, {cfg.min_pairs} needed"
        else:
            note = None
        wheels.append(
            WheelEstimate(
                truck_id=truck_id,
                truck_name=names.get(truck_id, str(truck_id)),
                calibration_id=cal_id,
                current=current.get(truck_id) == cal_id,
                passes=int(passes_per_unit[k]),
                cells=int(cells[k]),
                pairs=int(pairs[k]),
                bias_mu=round(bias, 4),
                bias_ci_mu=(round(bias_ci[0], 4), round(bias_ci[1], 4)),
                gain=round(gain, 4),
                gain_ci=(round(gain_ci[0], 4), round(gain_ci[1], 4)) if gain_ci else None,
                flagged=bool(reasons),
                reasons=reasons or ([note] if note else []),
                correction=Correction(
                    gain=round(1.0 / gain, 5), offset_mu=round(-float(fit.offset_mu[k]) / gain, 5)
                ),
            )
        )
    return empty.model_copy(
        update={
            "mu_ref": round(fit.mu_ref, 4),
            "scale_mu": round(fit.scale_mu, 4),
            "cells": p.n_cells,
            "passes": int(p.mu.size),
            "wheels": wheels,
        }
    )


def flagged_trucks(
    session: Session, window: Window, cfg: CalibrationConfig | None = None
) -> list[FlaggedWheel]:
    """The trucks whose current wheel (the calibration id of their latest data in the
    window) is flagged: what a "wheel flagged" alert reports."""
    result = calibrate(session, window, cfg or CalibrationConfig())
    return [
        FlaggedWheel(
            truck_id=w.truck_id,
            truck_name=w.truck_name,
            calibration_id=w.calibration_id,
            bias_mu=w.bias_mu,
            gain=w.gain,
            pairs=w.pairs,
            reasons=w.reasons,
        )
        for w in result.wheels
        if w.flagged and w.current
    ]
