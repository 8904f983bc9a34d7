"""Vertical dynamics of truck and friction wheel, the lateral force, and the sensors.

Vertical model (seven states, linear, driven by two road profiles)::

    truck body  M  ── k_s, c_s ──  truck axle m_u ── k_tt, c_tt ── road under the truck
       │
    arm k_a, c_a, and the pressure servo δ (restores the static load at ~0.1 Hz)
       │
    friction wheel m_w ── tyre k_t, c_t ── road under the friction wheel

The body mode (≈1.6 Hz) and the wheel hop (≈10 Hz) are the two bands of Figure 2.5.
The friction wheel's mass is 1 % of the body's, so its reaction on the body is left out
(one-way coupling). The dynamic vertical load is the tyre's deflection force,
``Fz = Fz0 + k_t (z_r - z_w) + c_t (ż_r - ż_w)``, clipped at zero when the wheel lifts off.

The linear system is solved exactly for inputs held over each step (zero-order hold):
discretised with the matrix exponential, diagonalised, each mode run through
:func:`scipy.signal.lfilter` (one complex first-order recursion per mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, cont2discrete, lfilter, sosfilt, sosfilt_zi

from edge_agent.sim.truck import TruckParams

TRUCK_TIRE_DAMPING_NS_PER_M = 1500.0


@dataclass(frozen=True)
class Vertical:
    """Outputs of the vertical model on the internal grid."""

    fz_dyn_n: NDArray
    """Dynamic part of the vertical tyre force (positive: more load)."""
    wheel_acc_ms2: NDArray
    """Vertical acceleration of the wheel centre, gravity removed."""
    body_acc_ms2: NDArray


def state_space(truck: TruckParams) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Continuous ``(A, B, C, D)``; x = [z_u, ż_u, z_b, ż_b, z_w, ż_w, δ],
    u = [z_truck_road, ż_truck_road, z_wheel_road, ż_wheel_road],
    y = [Fz_dyn, z̈_w, z̈_b]."""
    big_m, m_u, m_w = truck.body_mass_kg, truck.axle_mass_kg, truck.wheel_mass_kg
    k_tt, c_tt = truck.truck_tire_stiffness_n_per_m, TRUCK_TIRE_DAMPING_NS_PER_M
    w_b = 2 * math.pi * truck.body_freq_hz
    k_series = big_m * w_b**2  # body bounce on suspension and tyre springs in series
    if k_series >= k_tt:
        raise ValueError("body_freq_hz is too high for the truck tyre stiffness")
    k_s = k_series * k_tt / (k_tt - k_series)
    c_s = 2 * truck.body_damping * math.sqrt(k_series * big_m)
    k_t, c_t = truck.tire_stiffness_n_per_m, truck.tire_damping_ns_per_m
    k_a, c_a = truck.arm_stiffness_n_per_m, truck.arm_damping_ns_per_m
    w_s = 2 * math.pi * truck.servo_bandwidth_hz

    a = np.zeros((7, 7))
    b = np.zeros((7, 4))
    a[0, 1] = 1.0
    a[1] = [-(k_tt + k_s) / m_u, -(c_tt + c_s) / m_u, k_s / m_u, c_s / m_u, 0, 0, 0]
    b[1] = [k_tt / m_u, c_tt / m_u, 0, 0]
    a[2, 3] = 1.0
    a[3] = [k_s / big_m, c_s / big_m, -k_s / big_m, -c_s / big_m, 0, 0, 0]
    a[4, 5] = 1.0
    a[5] = [0, 0, k_a / m_w, c_a / m_w, -(k_t + k_a) / m_w, -(c_t + c_a) / m_w, -k_a / m_w]
    b[5] = [0, 0, k_t / m_w, c_t / m_w]
    a[6] = [0, 0, w_s, 0, -w_s, 0, -w_s]
    c = np.zeros((3, 7))
    d = np.zeros((3, 4))
    c[0] = [0, 0, 0, 0, -k_t, -c_t, 0]
    d[0] = [0, 0, k_t, c_t]
    c[1], d[1] = a[5], b[5]
    c[2], d[2] = a[3], b[3]
    return a, b, c, d


def simulate_vertical(truck: TruckParams, u: NDArray, fs_hz: float) -> Vertical:
    """Run the vertical model on inputs ``u`` (shape ``(n, 4)``), zero initial state."""
    a, b, c, d = state_space(truck)
    ad, bd, *_ = cont2discrete((a, b, c, d), 1.0 / fs_hz, method="zoh")
    lam, vecs = np.linalg.eig(ad)
    w = np.linalg.solve(vecs, bd) @ u.T  # modal inputs, (7, n)
    q = np.empty_like(w)
    for i in range(lam.size):
        q[i] = lfilter([0.0, 1.0], [1.0, -lam[i]], w[i])  # q[k] = λ q[k-1] + w[k-1]
    x = (vecs @ q).real
    y = c @ x + d @ u.T
    return Vertical(fz_dyn_n=y[0], wheel_acc_ms2=y[1], body_acc_ms2=y[2])


def relax(target: NDArray, v: NDArray, fs_hz: float, length_m: float) -> NDArray:
    """First-order lag in distance: ``dF/ds = (target - F) / length`` (tyre relaxation).

    In time the lag is ``length / v``: short at speed, and the force holds still when the
    truck stands (the carcass keeps its deflection).
    """
    alpha = (1.0 - np.exp(-np.maximum(v, 0.0) / (fs_hz * length_m))).tolist()
    x = target.tolist()
    out = [0.0] * len(x)
    y = x[0] if v[0] > 0 else 0.0
    for k, (xk, ak) in enumerate(zip(x, alpha, strict=True)):
        y += ak * (xk - y)
        out[k] = y
    return np.asarray(out)


def delay(x: NDArray, seconds: float, fs_hz: float) -> NDArray:
    """Transport delay by whole internal samples (1 ms at the 1 kHz internal rate)."""
    n = int(round(seconds * fs_hz))
    if n <= 0:
        return x
    return np.concatenate([np.full(n, x[0]), x[:-n]])


def antialias(x: NDArray, corner_hz: float, fs_hz: float) -> NDArray:
    """The ADC front end: 4th-order Butterworth low-pass, started in its steady state."""
    sos = butter(4, corner_hz, fs=fs_hz, output="sos")
    y, _ = sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])
    return np.asarray(y)
