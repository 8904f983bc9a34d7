"""Curvature and grade of a recorded GPS track, and the ``auto`` treatment segments they imply.

Report §3.6: "the software automatically calculates road curvature and road grade angle by
use of recorded GPS measurements" and designates curved sections (and grades) as segments of
default applicator use. Here the track (lon/lat from RMC/GGA, altitude from GGA) is

1. projected to a local transverse Mercator centred on the track (pyproj), metres east/north,
   with standstill jitter thinned out and loops cut (:func:`cut_loops`: a parking lot);
2. resampled at a fixed distance step, then re-parameterised by the arc length of a first
   smoothing pass (raw chord lengths of a noisy track are too long by about σ²/spacing);
3. differentiated with Savitzky-Golay filters over a window given in metres (scipy.signal):
   curvature ``κ = (x'y'' − y'x'') / (x'² + y'²)^{3/2}`` (1/m, positive = left turn) and
   grade ``100 · dz/ds`` (percent, positive = uphill in the direction of travel);
4. thresholded: a curve where ``|κ| > 1 / curve_radius_max_m``, a grade where
   ``|grade| > grade_min_pct``, kept when longer than a minimum length.

Pure functions, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray
from pyproj import Transformer
from scipy.signal import savgol_filter
from shapely import LineString, Point

from domain.vocabulary import SegmentKind

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GeometryParams:
    """Tuning of the curvature/grade estimate; distances in metres, grade in percent."""

    step_m: float = 5.0
    """resampling step along the track"""
    curve_window_m: float = 200.0
    """Savitzky-Golay window for position derivatives (σ_κ ≈ 5e-4 /m at 3 m GPS noise)"""
    grade_window_m: float = 400.0
    """Savitzky-Golay window for the altitude derivative (GGA altitude is noisier)"""
    curve_radius_max_m: float = 400.0
    """a stretch with a smaller radius than this is a curve segment"""
    grade_min_pct: float = 4.0
    """a stretch steeper than this (up or down) is a grade segment"""
    min_curve_m: float = 30.0
    min_grade_m: float = 60.0
    merge_gap_m: float = 30.0
    """segments of the same kind and sense closer than this are merged"""
    hysteresis: float = 0.7
    """a segment lasts while the value stays above this fraction of its threshold"""
    min_spacing_m: float = 2.0
    """fixes closer than this to the last kept one are dropped (truck standing still)"""
    grade_cap_pct: float = 15.0
    """steepest plausible road grade: an altitude change faster than this over distance
    (beyond the altitude noise) is a receiver step, removed before fitting"""
    step_window_m: float = 30.0
    """the step detector compares altitude medians over this distance either side"""
    min_grade_fit_m: float = 150.0
    """no grade is fitted over less road than this (a short slice gives no grade)"""
    curve_sub_m: float = 40.0
    """``min_radius_m`` is the tightest circle fitted over this much of the curve"""

    def __post_init__(self) -> None:
        for name in ("step_m", "curve_window_m", "grade_window_m", "curve_radius_max_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.grade_min_pct <= 0:
            raise ValueError(f"grade_min_pct must be > 0, got {self.grade_min_pct}")


@lru_cache(maxsize=256)
def _transformers(lon0_deg: float, lat0_deg: float) -> tuple[Transformer, Transformer]:
    crs = (
        f"+proj=tmerc +lat_0={lat0_deg} +lon_0={lon0_deg} +k=1 +x_0=0 +y_0=0 "
        "+ellps=WGS84 +units=m +no_defs"
    )
    return (
        Transformer.from_crs("EPSG:4326", crs, always_xy=True),
        Transformer.from_crs(crs, "EPSG:4326", always_xy=True),
    )


class LocalProjection:
    """Transverse Mercator centred on a point: metres east (x) and north (y) of it.

    Scale error stays below 1e-4 within 60 km of the centre, plenty for a route.
    """

    def __init__(self, lon0_deg: float, lat0_deg: float) -> None:
        if not (-180 <= lon0_deg <= 180 and -90 <= lat0_deg <= 90):
            raise ValueError(f"centre out of range: lon={lon0_deg}, lat={lat0_deg}")
        self.lon0_deg = lon0_deg
        self.lat0_deg = lat0_deg
        self._fwd, self._inv = _transformers(lon0_deg, lat0_deg)

    @classmethod
    def centred_on(cls, lon_deg: ArrayLike, lat_deg: ArrayLike) -> LocalProjection:
        """Centred on the middle of the points' extent, rounded to 0.01° (about 1 km) so
        that nearby tracks share one cached transformer (making one costs ~40 ms)."""
        lon = np.asarray(lon_deg, dtype=float)
        lat = np.asarray(lat_deg, dtype=float)
        return cls(
            round(float((lon.min() + lon.max()) / 2), 2),
            round(float((lat.min() + lat.max()) / 2), 2),
        )

    def forward(self, lon_deg: ArrayLike, lat_deg: ArrayLike) -> tuple[FloatArray, FloatArray]:
        x, y = self._fwd.transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        return np.asarray(x, float), np.asarray(y, float)

    def inverse(self, x_m: ArrayLike, y_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        lon, lat = self._inv.transform(np.asarray(x_m, float), np.asarray(y_m, float))
        return np.asarray(lon, float), np.asarray(lat, float)


@dataclass
class TrackProfile:
    """A smoothed track sampled every ``step_m`` metres of arc length ``s_m``."""

    projection: LocalProjection
    s_m: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    z_m: FloatArray | None
    curvature_per_m: FloatArray
    grade_pct: FloatArray | None
    x_raw_m: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))
    y_raw_m: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))
    z_raw_m: FloatArray | None = field(repr=False, default=None)
    """positions and altitude interpolated at ``s_m`` before smoothing (for segment fits)"""
    edge_m: float = 0.0
    """the first and last ``edge_m`` have one-sided derivative windows: not classified"""

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1]) if self.s_m.size else 0.0

    def lonlat(self) -> tuple[FloatArray, FloatArray]:
        return self.projection.inverse(self.x_m, self.y_m)


@dataclass(frozen=True)
class AutoSegment:
    """An automatically found treatment segment: ``start_m``..``end_m`` along the track."""

    kind: SegmentKind
    start_m: float
    end_m: float
    params: dict[str, float | str]

    @property
    def length_m(self) -> float:
        return self.end_m - self.start_m


def _odd_window(window_m: float, step_m: float, n: int, polyorder: int) -> int:
    w = int(round(window_m / step_m)) | 1
    w = min(w, n if n % 2 else n - 1)
    return max(w, polyorder + 2 | 1)


def _thin(x: FloatArray, y: FloatArray, min_spacing_m: float) -> NDArray[np.intp]:
    keep = [0]
    lx, ly = x[0], y[0]
    for i in range(1, x.size):
        if np.hypot(x[i] - lx, y[i] - ly) >= min_spacing_m:
            keep.append(i)
            lx, ly = x[i], y[i]
    return np.asarray(keep, dtype=np.intp)


def _validate_track(lon: FloatArray, lat: FloatArray, alt: FloatArray | None) -> None:
    if lon.shape != lat.shape or lon.ndim != 1:
        raise ValueError(f"lon and lat must be 1-D of equal length, got {lon.shape}, {lat.shape}")
    if alt is not None and alt.shape != lon.shape:
        raise ValueError(f"alt must have the length of lon ({lon.size}), got {alt.size}")
    for name, a in (("lon", lon), ("lat", lat), ("alt", alt)):
        if a is not None and not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ValueError(f"{name}[{bad}] is not a finite number")
    if lon.size and (np.abs(lat).max() > 90 or np.abs(lon).max() > 180):
        raise ValueError("lon/lat out of range (degrees)")


def profile_track(
    lon_deg: ArrayLike,
    lat_deg: ArrayLike,
    alt_m: ArrayLike | None = None,
    params: GeometryParams | None = None,
) -> TrackProfile:
    """Smoothed curvature (and grade, with altitude) along a GPS track in driving order."""
    p = params or GeometryParams()
    lon = np.asarray(lon_deg, dtype=float)
    lat = np.asarray(lat_deg, dtype=float)
    alt = None if alt_m is None else np.asarray(alt_m, dtype=float)
    _validate_track(lon, lat, alt)
    proj = LocalProjection.centred_on(lon, lat) if lon.size else LocalProjection(0, 0)
    x, y = proj.forward(lon, lat)
    keep = _thin(x, y, p.min_spacing_m) if x.size else np.arange(0)
    keep = keep[cut_loops(x[keep], y[keep], LineParams())]  # a parking lot is no curve
    x, y = x[keep], y[keep]
    z = None if alt is None else alt[keep]
    if x.size < 3:
        raise ValueError(f"track needs at least 3 distinct positions, got {x.size}")

    # pass 1: uniform in chord length, smooth, measure the arc length of the smooth curve
    s0 = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    su = np.arange(0.0, s0[-1], p.step_m)
    if su.size < 5:
        raise ValueError(f"track too short for a profile: {s0[-1]:.1f} m")
    xu, yu = np.interp(su, s0, x), np.interp(su, s0, y)
    w = _odd_window(p.curve_window_m, p.step_m, su.size, 3)
    xs, ys = savgol_filter(xu, w, 3), savgol_filter(yu, w, 3)
    s1 = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))])

    # pass 2: resample the unsmoothed positions uniformly in that arc length, differentiate
    s = np.arange(0.0, s1[-1], p.step_m)
    if s.size < 5:
        raise ValueError(f"track too short for a profile: {s1[-1]:.1f} m")
    xr, yr = np.interp(s, s1, xu), np.interp(s, s1, yu)
    w = _odd_window(p.curve_window_m, p.step_m, s.size, 3)
    xf, yf = savgol_filter(xr, w, 3), savgol_filter(yr, w, 3)
    dx, dy = (savgol_filter(v, w, 3, deriv=1, delta=p.step_m) for v in (xr, yr))
    ddx, ddy = (savgol_filter(v, w, 3, deriv=2, delta=p.step_m) for v in (xr, yr))
    kappa = (dx * ddy - dy * ddx) / np.maximum(dx**2 + dy**2, 1e-12) ** 1.5

    z_s = grade = z_raw = None
    if z is not None and s1[-1] >= p.min_grade_fit_m:
        z_raw = remove_altitude_steps(np.interp(s, s1, np.interp(su, s0, z)), p)
        wg = _odd_window(p.grade_window_m, p.step_m, s.size, 1)
        z_s = savgol_filter(z_raw, wg, 1)
        grade = 100.0 * savgol_filter(z_raw, wg, 1, deriv=1, delta=p.step_m)
    edge_m = max(p.curve_window_m, p.grade_window_m if z is not None else 0.0) / 2
    return TrackProfile(proj, s, xf, yf, z_s, kappa, grade, xr, yr, z_raw, edge_m)


@dataclass(frozen=True)
class LineParams:
    """How a recorded track becomes a route line; distances in metres.

    The line follows the fixes (lightly smoothed), not the 200 m curvature smoothing: that
    cuts urban corners and comes out short."""

    min_step_m: float = 6.0
    """a fix closer than this to the last kept one is dropped (standstill jitter)"""
    loop_radius_m: float = 15.0
    loop_max_m: float = 400.0
    """a track that comes back within ``loop_radius_m`` of itself, heading the same way,
    after at most ``loop_max_m`` of driving made a loop (a parking lot, a turning circle):
    the loop is cut. Out-and-back driving (heading reversed) is kept: that is road."""
    loop_heading_deg: float = 60.0
    smooth_m: float = 24.0
    """Savitzky-Golay window (cubic) over the track resampled every ``resample_m``; it
    widens with the fixes' white jitter σ to ``smooth_per_jitter · σ`` (jitter makes a
    line zig-zag and come out long), at most ``smooth_max_m`` (wider cuts corners)"""
    smooth_per_jitter: float = 20.0
    smooth_max_m: float = 80.0
    resample_m: float = 2.0
    simplify_m: float = 0.5
    """vertices closer than this to the line through their neighbours are dropped"""


def thin_track(x_m: FloatArray, y_m: FloatArray, min_step_m: float) -> NDArray[np.intp]:
    """Indices of the fixes kept when each must be ``min_step_m`` from the last kept one."""
    return _thin(x_m, y_m, min_step_m)


def _heading(x: FloatArray, y: FloatArray) -> FloatArray:
    """Heading at each point (radians), from its neighbours."""
    gx, gy = np.gradient(x), np.gradient(y)
    return np.arctan2(gy, gx)


def jitter_m(x_m: FloatArray, y_m: FloatArray) -> float:
    """Robust white-noise σ of positions (metres): each point's offset from the chord of its
    neighbours has σ·√1.5 for white noise, and a curve adds little at fix spacing."""
    if x_m.size < 3:
        return 0.0
    ax, ay = x_m[:-2], y_m[:-2]
    bx, by = x_m[2:], y_m[2:]
    px, py = x_m[1:-1], y_m[1:-1]
    chord = np.hypot(bx - ax, by - ay)
    ok = chord > 0
    cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    off = np.abs(cross[ok]) / chord[ok]
    if off.size == 0:
        return 0.0
    return float(np.median(off) / (0.6745 * np.sqrt(1.5)))


def cut_loops(x_m: FloatArray, y_m: FloatArray, params: LineParams) -> NDArray[np.intp]:
    """Indices of the points left when every loop is cut (see :class:`LineParams`).

    A loop is a stretch i..j where point j lies within ``loop_radius_m`` of point i, was
    reached after more than ``3 · loop_radius_m`` and at most ``loop_max_m`` of driving,
    and the heading at j is within ``loop_heading_deg`` of the heading at i."""
    n = x_m.size
    if n < 4:
        return np.arange(n)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x_m), np.diff(y_m)))])
    h = _heading(x_m, y_m)
    cos_lim = np.cos(np.radians(params.loop_heading_deg))
    keep: list[int] = []
    i = 0
    while i < n:
        keep.append(i)
        lo = int(np.searchsorted(s, s[i] + 3 * params.loop_radius_m, side="right"))
        hi = int(np.searchsorted(s, s[i] + params.loop_max_m, side="right"))
        if lo < hi:
            d = np.hypot(x_m[lo:hi] - x_m[i], y_m[lo:hi] - y_m[i])
            same = np.cos(h[lo:hi] - h[i]) > cos_lim
            close = np.flatnonzero((d < params.loop_radius_m) & same)
            if close.size:
                i = lo + int(close[-1])  # jump past the loop to where it closes
                continue
        i += 1
    return np.asarray(keep, dtype=np.intp)


def route_line_xy(
    x_m: ArrayLike, y_m: ArrayLike, params: LineParams | None = None
) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
    """A route line (metres) through recorded fixes in driving order: standstill jitter
    thinned out, loops cut, lightly smoothed, simplified; corners kept.

    Returns the line's x, y and the indices of the fixes the line was made from."""
    p = params or LineParams()
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    keep = _thin(x, y, p.min_step_m) if x.size else np.arange(0)
    keep = keep[cut_loops(x[keep], y[keep], p)]
    xk, yk = x[keep], y[keep]
    if xk.size < 2:
        raise ValueError(f"track needs at least 2 distinct positions, got {xk.size}")
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xk), np.diff(yk)))])
    su = np.unique(np.concatenate([np.arange(0.0, s[-1], p.resample_m), [s[-1]]]))
    xu, yu = np.interp(su, s, xk), np.interp(su, s, yk)
    window_m = float(np.clip(p.smooth_per_jitter * jitter_m(xk, yk), p.smooth_m, p.smooth_max_m))
    w = int(round(window_m / p.resample_m)) | 1
    if su.size > w:
        xu, yu = savgol_filter(xu, w, 3), savgol_filter(yu, w, 3)
    simple = np.asarray(LineString(np.column_stack([xu, yu])).simplify(p.simplify_m).coords)
    return simple[:, 0], simple[:, 1], keep


@dataclass(frozen=True)
class RouteTrack:
    """A route line made from a recorded track, and the fixes it was made from."""

    coords: list[list[float]]
    """the line: [lon, lat, z] (z = altitude when the track had one, else 0)"""
    keep: NDArray[np.intp]
    """indices of the track's fixes used (standstill and loops left out), in order"""


def route_from_track(
    lon_deg: ArrayLike,
    lat_deg: ArrayLike,
    alt_m: ArrayLike | None = None,
    params: LineParams | None = None,
) -> RouteTrack:
    """The route line of a recorded track (see :func:`route_line_xy`), in lon/lat.

    The altitude of each vertex is the median of the kept fixes' altitudes within
    ``smooth_m`` along the line (one bad GGA altitude does not make a bump)."""
    p = params or LineParams()
    lon = np.asarray(lon_deg, dtype=float)
    lat = np.asarray(lat_deg, dtype=float)
    alt = None if alt_m is None else np.asarray(alt_m, dtype=float)
    _validate_track(lon, lat, alt)
    if lon.size < 2:
        raise ValueError(f"track needs at least 2 distinct positions, got {lon.size}")
    proj = LocalProjection.centred_on(lon, lat)
    x, y = proj.forward(lon, lat)
    lx, ly, keep = route_line_xy(x, y, p)
    out_lon, out_lat = proj.inverse(lx, ly)
    z = np.zeros(lx.size)
    if alt is not None:
        line = LineString(np.column_stack([lx, ly]))
        s_fix = np.asarray(
            [line.project(Point(a, b)) for a, b in zip(x[keep], y[keep], strict=True)]
        )
        s_vtx = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(lx), np.diff(ly)))])
        order = np.argsort(s_fix, kind="stable")
        s_sorted, z_sorted = s_fix[order], alt[keep][order]
        for k, sv in enumerate(s_vtx):
            a = np.searchsorted(s_sorted, sv - p.smooth_m / 2)
            b = np.searchsorted(s_sorted, sv + p.smooth_m / 2, side="right")
            near = z_sorted[a:b] if b > a else z_sorted[[min(a, z_sorted.size - 1)]]
            z[k] = float(np.median(near))
    coords = [
        [float(a), float(b), round(float(c), 2)]
        for a, b, c in zip(out_lon, out_lat, z, strict=True)
    ]
    return RouteTrack(coords, keep)


def _median_jumps(z: FloatArray, n: int) -> FloatArray:
    """``median(z[k:k+n]) - median(z[k-n:k])`` for k = n .. len(z) - n."""
    med = np.median(sliding_window_view(z, n), axis=1)  # med[i] = median(z[i:i+n])
    return np.asarray(med[n:] - med[:-n], dtype=float)


def remove_altitude_steps(z_m: FloatArray, params: GeometryParams) -> FloatArray:
    """Altitude sampled every ``step_m`` with its receiver steps taken out.

    At each sample the medians of the altitude over ``step_window_m`` before and after it
    are compared. A road changes height by at most ``grade_cap_pct`` of that distance; a
    difference beyond that plus 5 σ of the differences' own spread (σ robustly, from their
    median absolute deviation) is a step of the receiver (a new satellite set, a cold
    start, a jump while standing), and everything after it is shifted back by its size."""
    z = np.asarray(z_m, dtype=float).copy()
    n = int(round(params.step_window_m / params.step_m))
    if n < 1 or z.size < 2 * n + 2:
        return z
    jumps = _median_jumps(z, n)
    spread = 1.4826 * float(np.median(np.abs(jumps - np.median(jumps))))
    allow = params.grade_cap_pct / 100 * params.step_window_m + 5 * spread
    for _ in range(100):
        k = int(np.argmax(np.abs(jumps)))
        if abs(jumps[k]) <= allow:
            break
        centre = k + n  # the jump compares z[centre-n:centre] with z[centre:centre+n]
        lo, hi = max(1, centre - n), min(z.size - 1, centre + n)
        at = lo + int(np.argmax(np.abs(np.diff(z[lo - 1 : hi + 1]))))
        size = float(np.median(z[at : at + n]) - np.median(z[max(0, at - n) : at]))
        if size == 0.0:
            break
        z[at:] -= size
        jumps = _median_jumps(z, n)
    return z


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Index ranges [i, j) where ``mask`` is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _stretches(
    profile: TrackProfile,
    values: FloatArray,
    limit: float,
    params: GeometryParams,
    min_len_m: float,
) -> list[tuple[int, int]]:
    """Index ranges where ``values`` exceed ``limit``, with hysteresis: a stretch starts
    where the value passes ``limit`` and lasts while it stays above ``hysteresis · limit``
    (noise near the limit neither splits a segment nor makes one flicker)."""
    inner = (profile.s_m >= profile.edge_m) & (profile.s_m <= profile.length_m - profile.edge_m)
    stay = (values > params.hysteresis * limit) & inner
    enter = values > limit
    step_m = params.step_m
    merged: list[tuple[int, int]] = []
    for i, j in _runs(stay):
        if not enter[i:j].any():
            continue
        if merged and (i - merged[-1][1]) * step_m < params.merge_gap_m:
            merged[-1] = (merged[-1][0], j)
        else:
            merged.append((i, j))
    return [(i, j) for i, j in merged if (j - i) * step_m >= min_len_m]


def _core(i: int, j: int, margin: float) -> tuple[int, int]:
    """The stretch [i, j) without ``margin`` samples at each end, where the smoothing window
    reaches outside it; the middle half when that leaves too little."""
    m = int(margin)
    if j - i - 2 * m >= 5:
        return i + m, j - m
    q = (j - i) // 4
    return i + q, j - q if j - i >= 8 else j


def fit_circle_radius(x_m: FloatArray, y_m: FloatArray) -> float:
    """Radius of the least-squares circle through points (algebraic Kåsa fit), metres."""
    if x_m.size < 3:
        raise ValueError(f"a circle needs at least 3 points, got {x_m.size}")
    xc, yc = x_m.mean(), y_m.mean()
    u, v = x_m - xc, y_m - yc
    a = np.column_stack([u, v, np.ones_like(u)])
    sol, *_ = np.linalg.lstsq(a, u**2 + v**2, rcond=None)
    cu, cv = sol[0] / 2, sol[1] / 2
    return float(np.sqrt(sol[2] + cu**2 + cv**2))


MIN_TRUCK_RADIUS_M = 12.0
"""Tightest turning radius of a plow truck (a tandem-axle dump truck turns in about a
24 m circle, curb to curb). No curve segment is tighter: a tighter fit is a manoeuvre
(a parking lot, a turnaround) or GPS noise, not a road curve."""


def _min_radius(x: FloatArray, y: FloatArray, sub_n: int, radius_m: float) -> float:
    """The tightest circle fitted over any ``sub_n`` consecutive points, never above the
    whole segment's ``radius_m`` (so ``min_radius_m <= radius_m`` by definition)."""
    tightest = radius_m
    if x.size > sub_n >= 3:
        step = max(1, sub_n // 4)
        for a in range(0, x.size - sub_n + 1, step):
            tightest = min(tightest, fit_circle_radius(x[a : a + sub_n], y[a : a + sub_n]))
    return tightest


def find_curve_segments(
    profile: TrackProfile, params: GeometryParams | None = None
) -> list[AutoSegment]:
    """Curves: stretches with radius below ``curve_radius_max_m``, left and right apart.

    ``radius_m`` is a circle fitted to the unsmoothed positions along the segment;
    ``min_radius_m`` the tightest circle over ``curve_sub_m`` of it (at most ``radius_m``).
    A curve tighter than :data:`MIN_TRUCK_RADIUS_M` is no road curve and not emitted;
    ``min_radius_m`` is not reported below it either.
    """
    p = params or GeometryParams()
    k = profile.curvature_per_m
    limit = 1.0 / p.curve_radius_max_m
    sub_n = max(3, int(round(p.curve_sub_m / p.step_m)))
    found: list[AutoSegment] = []
    for sense, signed in (("left", k), ("right", -k)):
        for i, j in _stretches(profile, signed, limit, p, p.min_curve_m):
            xr, yr = profile.x_raw_m[i:j], profile.y_raw_m[i:j]
            radius = fit_circle_radius(xr, yr)
            if radius < MIN_TRUCK_RADIUS_M:
                continue
            tightest = max(_min_radius(xr, yr, sub_n, radius), MIN_TRUCK_RADIUS_M)
            found.append(
                AutoSegment(
                    SegmentKind.CURVE,
                    float(profile.s_m[i]),
                    float(profile.s_m[j - 1]),
                    {
                        "radius_m": round(radius, 1),
                        "min_radius_m": round(tightest, 1),
                        "direction": sense,
                    },
                )
            )
    return sorted(found, key=lambda a: a.start_m)


def find_grade_segments(
    profile: TrackProfile, params: GeometryParams | None = None
) -> list[AutoSegment]:
    """Grades: stretches steeper than ``grade_min_pct`` (uphill positive, in the direction of
    the track). ``grade_pct`` is the slope of a line fitted to the (de-stepped) altitude over
    the stretch's core; ``max_grade_pct`` the steepest ``grade_window_m`` fit inside the
    stretch, and never less steep than ``grade_pct`` (same sign, ``|max| >= |grade|``)."""
    p = params or GeometryParams()
    if profile.grade_pct is None or profile.z_raw_m is None:
        return []
    g = profile.grade_pct
    found: list[AutoSegment] = []
    for signed in (g, -g):
        for i, j in _stretches(profile, signed, p.grade_min_pct, p, p.min_grade_m):
            a, b = _core(i, j, p.grade_window_m / 4 / p.step_m)
            slope = 100.0 * float(np.polyfit(profile.s_m[a:b], profile.z_raw_m[a:b], 1)[0])
            steepest = float(g[i:j][np.argmax(np.abs(g[i:j]))])
            if abs(steepest) < abs(slope):
                steepest = slope
            found.append(
                AutoSegment(
                    SegmentKind.GRADE,
                    float(profile.s_m[i]),
                    float(profile.s_m[j - 1]),
                    {
                        "grade_pct": round(slope, 2),
                        "max_grade_pct": round(steepest, 2),
                    },
                )
            )
    return sorted(found, key=lambda a: a.start_m)


def auto_segments(
    lon_deg: ArrayLike,
    lat_deg: ArrayLike,
    alt_m: ArrayLike | None = None,
    params: GeometryParams | None = None,
) -> tuple[TrackProfile, list[AutoSegment]]:
    """Profile of the track and its automatic curve and grade segments, in track order."""
    p = params or GeometryParams()
    prof = profile_track(lon_deg, lat_deg, alt_m, p)
    segs = find_curve_segments(prof, p) + find_grade_segments(prof, p)
    return prof, sorted(segs, key=lambda a: (a.start_m, a.kind))
