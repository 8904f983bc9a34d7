"""The road: geometry along a lat/lon polyline, surface friction, and ISO 8608 roughness.

Everything is a function of distance ``s`` along the road (metres), so the same road
driven at another speed is the same road: the skid-pad runs at 20-40 mph share one
roughness realisation, and the noise on the signals grows with speed for the physical
reason, the same wavelengths arriving faster (report §2.11, conclusion 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d

from edge_agent.gps.geo import EARTH_RADIUS_M
from frictionlab.sim.model import Bump, Road, Surface

N0_CYCLES_PER_M = 0.1
"""ISO 8608 reference spatial frequency."""
N_MIN_CYCLES_PER_M = 0.011
"""Longest wavelength generated (~90 m): longer ones are grade, which the servo follows."""


@dataclass(frozen=True)
class Geometry:
    """The road's centre line on a 1 m grid of distance ``s`` (0 at the first vertex)."""

    s: NDArray
    lat: NDArray
    lon: NDArray
    elevation_m: NDArray
    heading_deg: NDArray
    """Direction of travel, degrees clockwise from true north."""
    curvature: NDArray
    """1/m, positive for a left-hand curve."""
    grade: NDArray
    """Rise over run, positive uphill."""

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def at(self, s: NDArray) -> dict[str, NDArray]:
        """Interpolated geometry at distances ``s`` (clamped to the road's ends)."""
        sc = np.clip(s, 0.0, self.length_m)
        heading = np.degrees(np.unwrap(np.radians(self.heading_deg)))
        return {
            "lat": np.interp(sc, self.s, self.lat),
            "lon": np.interp(sc, self.s, self.lon),
            "elevation_m": np.interp(sc, self.s, self.elevation_m),
            "heading_deg": np.interp(sc, self.s, heading) % 360.0,
            "curvature": np.interp(sc, self.s, self.curvature),
            "grade": np.interp(sc, self.s, self.grade),
        }


def build_geometry(road: Road, *, ds: float = 1.0) -> Geometry:
    """Resample the polyline at ``ds`` and round its corners.

    The vertices are joined by straight chords, then the path is smoothed with a Gaussian
    of ``road.curve_smoothing_m``: a corner becomes a curve whose radius grows with the
    smoothing (a 90° corner with 15 m smoothing is a ~25 m radius curve), as a driver
    would take it. Elevation is smoothed over 20 m, so grades are those of a built road.
    """
    pts = np.asarray(road.points, dtype=float)
    lat0, lon0 = pts[0, 0], pts[0, 1]
    coslat = np.cos(np.radians(lat0))
    x = np.radians(pts[:, 1] - lon0) * EARTH_RADIUS_M * coslat  # east
    y = np.radians(pts[:, 0] - lat0) * EARTH_RADIUS_M  # north
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    if chord[-1] <= 0:
        raise ValueError("road polyline has zero length")
    sigma = road.curve_smoothing_m
    pad = 4 * sigma + ds
    u = np.arange(-pad, chord[-1] + pad + ds / 2, ds)
    xu, yu = _extend(u, chord, x), _extend(u, chord, y)
    zu = np.interp(u, chord, pts[:, 2])
    if sigma > 0:
        xu = gaussian_filter1d(xu, sigma / ds, mode="nearest")
        yu = gaussian_filter1d(yu, sigma / ds, mode="nearest")
    zu = gaussian_filter1d(zu, 20.0 / ds, mode="nearest")
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xu), np.diff(yu)))])
    s0, s1 = np.interp(0.0, u, arc), np.interp(chord[-1], u, arc)
    s = np.arange(0.0, s1 - s0 + ds / 2, ds)
    xs, ys, zs = (np.interp(s + s0, arc, v) for v in (xu, yu, zu))
    heading = np.arctan2(np.gradient(xs), np.gradient(ys))  # clockwise from north
    curvature = -np.gradient(np.unwrap(heading), ds)
    grade = np.gradient(zs, ds)
    lat = lat0 + np.degrees(ys / EARTH_RADIUS_M)
    lon = lon0 + np.degrees(xs / (EARTH_RADIUS_M * coslat))
    return Geometry(s, lat, lon, zs, np.degrees(heading) % 360.0, curvature, grade)


def _extend(u: NDArray, chord: NDArray, v: NDArray) -> NDArray:
    """Interpolate along the chords and continue the first and last chord straight on."""
    out = np.interp(u, chord, v)
    g0 = (v[1] - v[0]) / (chord[1] - chord[0])
    g1 = (v[-1] - v[-2]) / (chord[-1] - chord[-2])
    out = np.where(u < 0, v[0] + g0 * u, out)
    return np.where(u > chord[-1], v[-1] + g1 * (u - chord[-1]), out)


def friction(road: Road, s: NDArray) -> tuple[NDArray, NDArray]:
    """True μ at distances ``s`` and the index of the surface (-1: the default surface).

    Within a stretch μ ramps linearly from the surface before it over the stretch's
    ``transition_m``; after the stretch it ramps back to the default over the same length.
    """
    s = np.asarray(s, dtype=float)
    mu = np.full(s.shape, road.default_mu)
    which = np.full(s.shape, -1, dtype=int)
    prev_end, prev_mu = -np.inf, road.default_mu
    for i, st in enumerate(road.surfaces):
        before = prev_mu if np.isclose(prev_end, st.start_m) else road.default_mu
        _ramp_in(mu, which, s, st, before, i)
        nxt = road.surfaces[i + 1] if i + 1 < len(road.surfaces) else None
        if nxt is None or not np.isclose(nxt.start_m, st.end_m):
            _ramp_out(mu, s, st, road.default_mu)
        prev_end, prev_mu = st.end_m, st.mu
    return mu, which


def _ramp_in(mu: NDArray, which: NDArray, s: NDArray, st: Surface, before: float, i: int) -> None:
    inside = (s >= st.start_m) & (s < st.end_m)
    frac = np.clip((s - st.start_m) / max(st.transition_m, 1e-9), 0.0, 1.0)
    mu[inside] = (before + (st.mu - before) * frac)[inside]
    which[inside] = i


def _ramp_out(mu: NDArray, s: NDArray, st: Surface, default_mu: float) -> None:
    after = (s >= st.end_m) & (s < st.end_m + st.transition_m)
    frac = np.clip((s - st.end_m) / max(st.transition_m, 1e-9), 0.0, 1.0)
    mu[after] = (st.mu + (default_mu - st.mu) * frac)[after]


def roughness_profile(
    s_min: float,
    s_max: float,
    gd0: float,
    rng: np.random.Generator,
    *,
    dx: float = 0.025,
    coherence_wavelength_m: float = 5.0,
    rng_other: np.random.Generator | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    """Two parallel road profiles with ISO 8608 spectrum ``Gd(n) = gd0 (n/n0)^-2``.

    Spectral synthesis: every spatial frequency ``n_k`` between 0.011 cycle/m and the
    grid's Nyquist limit gets amplitude ``sqrt(2 Gd(n_k) Δn)`` and a uniform random phase.
    The second profile (the truck's wheel tracks, a metre to either side) shares the first
    one's long waves and not its short ones: coherence ``γ(n) = 1 / (1 + (n λc)²)``, which
    is ½ at the wavelength ``λc = coherence_wavelength_m``.
    Returns the distance grid and the two heights (m).
    """
    n_pts = int(np.ceil((s_max - s_min) / dx)) + 1
    n_fft = int(2 ** np.ceil(np.log2(n_pts)))
    freqs = np.fft.rfftfreq(n_fft, dx)
    dn = 1.0 / (n_fft * dx)
    band = freqs >= N_MIN_CYCLES_PER_M
    gd = np.zeros_like(freqs)
    gd[band] = gd0 * (freqs[band] / N0_CYCLES_PER_M) ** -2.0
    amp = 0.5 * n_fft * np.sqrt(2.0 * gd * dn)
    own = np.exp(1j * rng.uniform(0.0, 2 * np.pi, freqs.shape))
    other_rng = rng_other if rng_other is not None else rng
    other = np.exp(1j * other_rng.uniform(0.0, 2 * np.pi, freqs.shape))
    gamma = 1.0 / (1.0 + (freqs * coherence_wavelength_m) ** 2)
    z1 = np.fft.irfft(amp * own, n_fft)[:n_pts]
    z2 = np.fft.irfft(amp * (gamma * own + np.sqrt(1 - gamma**2) * other), n_fft)[:n_pts]
    return s_min + dx * np.arange(n_pts), z1, z2


def add_bumps(s: NDArray, z: NDArray, bumps: tuple[Bump, ...]) -> NDArray:
    """Raised-cosine bumps (negative height: potholes) centred at ``at_m``."""
    out = z.copy()
    for b in bumps:
        rel = (s - (b.at_m - b.length_m / 2)) / b.length_m
        inside = (rel >= 0) & (rel <= 1)
        out[inside] += 0.5 * b.height_m * (1 - np.cos(2 * np.pi * rel[inside]))
    return out


def envelope(z: NDArray, dx: float, contact_length_m: float) -> NDArray:
    """The tyre's enveloping of short wavelengths: a moving average over the contact patch.

    In the spatial-frequency domain, multiplication by ``sinc(n * contact_length)``.
    """
    n = z.shape[0]
    n_fft = int(2 ** np.ceil(np.log2(n)))
    spec = np.fft.rfft(z, n_fft)
    freqs = np.fft.rfftfreq(n_fft, dx)
    return np.fft.irfft(spec * np.sinc(freqs * contact_length_m), n_fft)[:n]
