"""The drive: distance, speed and accelerations over time from a scenario's speed profile.

Curves limit the speed (``v² κ <= max_lat_accel``) and the truck reaches each new speed
with bounded acceleration and braking; speeds given by time are smoothed over a quarter
of a second, since no truck changes its acceleration instantly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d

from frictionlab.sim.model import Speed, Weave
from frictionlab.sim.road import Geometry


@dataclass(frozen=True)
class Motion:
    """Kinematics on the simulator's internal time grid (``t`` = 0 at the run's start).

    Samples with ``t < 0`` are the pre-roll: the truck already driving before recording
    starts, so the vehicle dynamics are in their steady state at ``t = 0``.
    """

    t: NDArray
    s: NDArray
    """Distance of the friction wheel along the road, m (negative in the pre-roll)."""
    v: NDArray
    """Speed, m/s."""
    a_long: NDArray
    """Longitudinal acceleration (dv/dt), m/s²."""
    duration_s: float


def drive(speed: Speed, geom: Geometry, fs_hz: float, preroll_s: float) -> Motion:
    """Integrate the speed profile into distance over a time grid at ``fs_hz``."""
    if speed.kind == "by_time":
        return _drive_by_time(speed, geom, fs_hz, preroll_s)
    return _drive_by_distance(speed, geom, fs_hz, preroll_s)


def _drive_by_distance(speed: Speed, geom: Geometry, fs_hz: float, preroll_s: float) -> Motion:
    s = geom.s
    knots_s = np.array([k[0] for k in speed.knots])
    knots_v = np.array([k[1] for k in speed.knots])
    v_target = np.interp(s, knots_s, knots_v) if len(knots_s) > 1 else np.full_like(s, knots_v[0])
    kappa = np.maximum(np.abs(geom.curvature), 1e-9)
    v_lim = np.minimum(v_target, np.sqrt(speed.max_lat_accel_ms2 / kappa))
    v = _limit_accel(v_lim, np.diff(s), speed.max_accel_ms2, speed.max_brake_ms2)
    v = np.maximum(v, 0.5)
    t_of_s = np.concatenate([[0.0], np.cumsum(2 * np.diff(s) / (v[1:] + v[:-1]))])
    duration = float(t_of_s[-1])
    t = np.arange(-preroll_s, duration, 1.0 / fs_hz)
    dist = np.where(t < 0, v[0] * t, np.interp(t, t_of_s, s))
    vt = np.interp(dist, s, v)
    return Motion(t, dist, vt, np.gradient(vt, 1.0 / fs_hz), duration)


def _limit_accel(v: NDArray, ds: NDArray, accel: float, brake: float) -> NDArray:
    """Forward pass bounds acceleration, backward pass bounds braking (v² = v0² + 2 a ds)."""
    out = v.astype(float).tolist()
    step = ds.tolist()
    for i in range(1, len(out)):
        out[i] = min(out[i], math.sqrt(out[i - 1] ** 2 + 2 * accel * step[i - 1]))
    for i in range(len(out) - 2, -1, -1):
        out[i] = min(out[i], math.sqrt(out[i + 1] ** 2 + 2 * brake * step[i]))
    return np.asarray(out)


def _drive_by_time(speed: Speed, geom: Geometry, fs_hz: float, preroll_s: float) -> Motion:
    knots_t = np.array([k[0] for k in speed.knots])
    knots_v = np.array([k[1] for k in speed.knots])
    dt = 1.0 / fs_hz
    duration = float(knots_t[-1])
    t = np.arange(-preroll_s, duration, dt)
    v = np.interp(t, knots_t, knots_v)
    v = np.maximum(gaussian_filter1d(v, 0.25 * fs_hz, mode="nearest"), 0.0)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    dist -= np.interp(0.0, t, dist)
    if dist[-1] > geom.length_m:
        end = int(np.searchsorted(dist, geom.length_m))
        t, v, dist = t[:end], v[:end], dist[:end]
        duration = float(t[-1])
    return Motion(t, dist, v, np.gradient(v, dt), duration)


def lateral_acceleration(motion: Motion, geom: Geometry, weaves: tuple[Weave, ...]) -> NDArray:
    """Lateral acceleration of the truck, m/s², positive to the left.

    Curves give ``v² κ``; weaving adds ``A sin(2π t / T)``, faded in and out over half a
    period so the steering starts and ends smoothly.
    """
    kappa = np.interp(np.clip(motion.s, 0, geom.length_m), geom.s, geom.curvature)
    a = motion.v**2 * kappa
    for w in weaves:
        if w.by == "distance":
            t0, t1 = np.interp([w.start, w.end], motion.s, motion.t)
        else:
            t0, t1 = w.start, w.end
        tau = motion.t - t0
        inside = (motion.t >= t0) & (motion.t <= t1)
        ramp = min(w.period_s / 2, (t1 - t0) / 2)
        fade = np.clip(np.minimum(tau, t1 - motion.t) / ramp, 0.0, 1.0)
        taper = 0.5 * (1 - np.cos(np.pi * fade))
        a = a + np.where(inside, w.amplitude_ms2 * np.sin(2 * np.pi * tau / w.period_s), 0) * taper
    return np.asarray(a)
