"""Slippery spots along a run and whether the applicator's material covered them.

A slippery spot is a contiguous stretch where μ < threshold (0.4 in report §3.1), measured
in distance along the run; its ends are where μ crosses the threshold, interpolated between
samples. Treatment is judged by where material *landed*, not by the on/off flag at the
wheel (report §3.3-3.5): the applicator sits ``wheel_to_applicator_m`` behind the friction
wheel and material reaches the road ``delay_s`` after the command, so a command at time t
treats the road at ``s_wheel(t + delay_s) − wheel_to_applicator_m``. At the truck speed
where ``v · delay_s = wheel_to_applicator_m`` a spot is covered from its start (the report's
"zero delay at 25 mph"); faster, its first metres are left untreated.

Pure functions on numpy arrays; times in seconds (any common origin), distances in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import Geod

from domain.vocabulary import MU_THRESHOLD_DEFAULT, TreatmentStatus

FloatArray = NDArray[np.float64]
_GEOD = Geod(ellps="WGS84")

FULL_TOLERANCE_M = 0.5
"""untreated (or treated) length at or below this counts as none"""


@dataclass(frozen=True)
class Stretch:
    """A slippery stretch ``start_m``..``end_m`` along the run; samples ``i0``..``i1``."""

    start_m: float
    end_m: float
    i0: int
    i1: int
    min_mu: float

    @property
    def length_m(self) -> float:
        return self.end_m - self.start_m


@dataclass(frozen=True)
class Coverage:
    status: TreatmentStatus
    treated_m: float
    untreated_m: float
    untreated: tuple[tuple[float, float], ...]
    """the untreated stretches (start_m, end_m) within the spot"""


def run_distance_m(lon_deg: ArrayLike, lat_deg: ArrayLike) -> FloatArray:
    """Cumulative geodesic distance along a track of positions, metres (WGS 84)."""
    lon = np.asarray(lon_deg, dtype=float)
    lat = np.asarray(lat_deg, dtype=float)
    if lon.size == 0:
        return np.zeros(0)
    _, _, d = _GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    return np.concatenate([[0.0], np.cumsum(np.asarray(d, dtype=float))])


def _crossing(s0: float, s1: float, mu0: float, mu1: float, threshold: float) -> float:
    if mu0 == mu1:
        return (s0 + s1) / 2
    f = (mu0 - threshold) / (mu0 - mu1)
    return s0 + min(max(f, 0.0), 1.0) * (s1 - s0)


def find_stretches(
    s_m: ArrayLike,
    mu: ArrayLike,
    threshold: float = MU_THRESHOLD_DEFAULT,
    *,
    merge_gap_m: float = 5.0,
    max_sample_gap_m: float = 100.0,
) -> list[Stretch]:
    """Contiguous stretches with μ < ``threshold`` along increasing distance ``s_m``.

    Stretches closer than ``merge_gap_m`` merge (one noisy sample does not split a spot);
    a stretch never bridges a gap between samples longer than ``max_sample_gap_m`` (no data
    there), and its ends are not interpolated across such a gap.
    """
    s = np.asarray(s_m, dtype=float)
    m = np.asarray(mu, dtype=float)
    if s.shape != m.shape:
        raise ValueError(f"s_m and mu differ in length: {s.size} != {m.size}")
    if s.size > 1 and np.any(np.diff(s) < 0):
        bad = int(np.flatnonzero(np.diff(s) < 0)[0]) + 1
        raise ValueError(f"s_m[{bad}] decreases; samples must be in driving order")
    low = m < threshold
    gap = np.concatenate([[False], np.diff(s) > max_sample_gap_m])
    edges = np.diff(np.concatenate([[0], low.astype(np.int8), [0]]))
    raw: list[tuple[int, int]] = []
    starts = np.flatnonzero(edges == 1).tolist()
    stops = np.flatnonzero(edges == -1).tolist()
    for i, j in zip(starts, stops, strict=True):
        # split a run of low samples wherever the data has a gap
        bounds: list[int] = [i, *(k for k in range(i + 1, j) if gap[k]), j]
        raw.extend(zip(bounds[:-1], bounds[1:], strict=True))
    out: list[Stretch] = []
    for i, j in raw:
        start = s[i] if i == 0 or gap[i] else _crossing(s[i - 1], s[i], m[i - 1], m[i], threshold)
        last = j - 1
        end = (
            s[last] if j == s.size or gap[j] else _crossing(s[last], s[j], m[last], m[j], threshold)
        )
        if out and start - out[-1].end_m < merge_gap_m and not gap[i]:
            prev = out.pop()
            low_mu = min(prev.min_mu, float(m[i:j].min()))
            out.append(Stretch(prev.start_m, float(end), prev.i0, last, low_mu))
        else:
            out.append(Stretch(float(start), float(end), i, last, float(m[i:j].min())))
    return out


def on_intervals_from_flags(t_s: ArrayLike, applicator_on: ArrayLike) -> list[tuple[float, float]]:
    """Time intervals (t_on, t_off) when the applicator was commanded on, from per-sample flags.

    The command is taken to change at the sample where the flag changes."""
    t = np.asarray(t_s, dtype=float)
    on = np.asarray(applicator_on, dtype=bool)
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [
        (float(t[i]), float(t[j]) if j < t.size else float(t[-1]))
        for i, j in zip(starts, stops, strict=True)
    ]


def on_intervals_from_events(
    events: Sequence[tuple[float, bool]], t_end_s: float
) -> list[tuple[float, float]]:
    """Time intervals from (t_s, is_on) command events in time order; an unmatched on lasts
    until ``t_end_s``; repeated ons or offs are ignored."""
    out: list[tuple[float, float]] = []
    t_on: float | None = None
    for t, is_on in sorted(events):
        if is_on and t_on is None:
            t_on = t
        elif not is_on and t_on is not None:
            out.append((t_on, t))
            t_on = None
    if t_on is not None and t_end_s > t_on:
        out.append((t_on, t_end_s))
    return out


def landed_intervals_m(
    t_s: ArrayLike,
    s_m: ArrayLike,
    on_intervals_s: Sequence[tuple[float, float]],
    *,
    wheel_to_applicator_m: float,
    delay_s: float,
) -> list[tuple[float, float]]:
    """Stretches of road (in the wheel's run distance) where material landed.

    Material commanded at t lands at ``s(t + delay_s) − wheel_to_applicator_m`` with s the
    wheel's distance at a time (interpolated; held at the ends of the run). Report §3.3."""
    if wheel_to_applicator_m < 0 or delay_s < 0:
        raise ValueError(
            "wheel_to_applicator_m and delay_s must be >= 0, "
            f"got {wheel_to_applicator_m}, {delay_s}"
        )
    t = np.asarray(t_s, dtype=float)
    s = np.asarray(s_m, dtype=float)
    if t.size == 0:
        return []
    out: list[tuple[float, float]] = []
    for t_on, t_off in on_intervals_s:
        a, b = np.interp([t_on + delay_s, t_off + delay_s], t, s) - wheel_to_applicator_m
        if b > a:
            if out and a <= out[-1][1]:
                out[-1] = (out[-1][0], max(out[-1][1], float(b)))
            else:
                out.append((float(a), float(b)))
    return out


def coverage(
    start_m: float,
    end_m: float,
    landed_m: Sequence[tuple[float, float]],
    tolerance_m: float = FULL_TOLERANCE_M,
) -> Coverage:
    """How much of the spot ``start_m``..``end_m`` the landed stretches cover."""
    length = max(end_m - start_m, 0.0)
    untreated: list[tuple[float, float]] = []
    cursor = start_m
    for a, b in sorted(landed_m):
        if b <= cursor or a >= end_m:
            continue
        if a > cursor:
            untreated.append((cursor, min(a, end_m)))
        cursor = max(cursor, b)
        if cursor >= end_m:
            break
    if cursor < end_m:
        untreated.append((cursor, end_m))
    untreated_m = sum(b - a for a, b in untreated)
    treated_m = length - untreated_m
    if untreated_m <= tolerance_m:
        status = TreatmentStatus.FULLY
    elif treated_m <= tolerance_m:
        status = TreatmentStatus.NOT
    else:
        status = TreatmentStatus.PARTLY
    return Coverage(status, round(treated_m, 3), round(untreated_m, 3), tuple(untreated))


def treated_mask(s_m: ArrayLike, landed_m: Sequence[tuple[float, float]]) -> NDArray[np.bool_]:
    """For each wheel position, whether material landed there during the run."""
    s = np.asarray(s_m, dtype=float)
    mask = np.zeros(s.shape, dtype=bool)
    for a, b in landed_m:
        mask |= (s >= a) & (s <= b)
    return mask
