"""Vertical dynamics of truck and friction wheel, the lateral force, and the sensors.

Vertical model, driven by two road profiles (the truck's wheel tracks and the friction
wheel's track)::

    truck body  M  ── k_s, c_s ──  truck axle m_u ── k_tt, c_tt ── road under the truck
       │
    arm k_a, c_a, and the pressure servo δ (restores the static load at ~0.1 Hz)
       │
    friction wheel m_w ── tyre k_t, c_t (pushes, never pulls) ── road under the wheel

The body mode (≈1.6 Hz) and the wheel hop (≈10 Hz) are the two bands of Figure 2.5.
The friction wheel's mass is 1 % of the body's, so its reaction on the body is left out
(one-way coupling). The truck is linear and solved exactly for inputs held over each
step (zero-order hold: matrix exponential, diagonalised, one complex first-order
recursion per mode through :func:`scipy.signal.lfilter`). The friction wheel is stepped
on its own, because its tyre can only push: the vertical load
``Fz = Fz0 + k_t (z_r - z_w) + c_t (ż_r - ż_w)`` is clipped at zero, and while it is zero
the wheel flies under the arm's force until it lands. The mean load stays the static
load (the servo sees to it), so lift-off does not add load; it removes lateral force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, cont2discrete, lfilter, sosfilt, sosfilt_zi

from frictionlab.sim.truck import TruckParams

TRUCK_TIRE_DAMPING_NS_PER_M = 1500.0


@dataclass(frozen=True)
class Vertical:
    """Outputs of the vertical model on the internal grid."""

    fz_n: NDArray
    """Vertical tyre force on the friction wheel, N (0 while the wheel is in the air)."""
    wheel_acc_ms2: NDArray
    """Vertical acceleration of the wheel centre, gravity removed."""
    body_acc_ms2: NDArray
    """Vertical acceleration of the truck body at the arm's hinge."""


def truck_state_space(truck: TruckParams) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Continuous ``(A, B, C, D)`` of the quarter truck; x = [z_u, ż_u, z_b, ż_b],
    u = [z_road, ż_road] under the truck's wheels, y = [z_b, ż_b, z̈_b]."""
    big_m, m_u = truck.body_mass_kg, truck.axle_mass_kg
    k_tt, c_tt = truck.truck_tire_stiffness_n_per_m, TRUCK_TIRE_DAMPING_NS_PER_M
    w_b = 2 * math.pi * truck.body_freq_hz
    k_series = big_m * w_b**2  # body bounce on suspension and tyre springs in series
    if k_series >= k_tt:
        raise ValueError("body_freq_hz is too high for the truck tyre stiffness")
    k_s = k_series * k_tt / (k_tt - k_series)
    c_s = 2 * truck.body_damping * math.sqrt(k_series * big_m)
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(k_tt + k_s) / m_u, -(c_tt + c_s) / m_u, k_s / m_u, c_s / m_u],
            [0.0, 0.0, 0.0, 1.0],
            [k_s / big_m, c_s / big_m, -k_s / big_m, -c_s / big_m],
        ]
    )
    b = np.array([[0.0, 0.0], [k_tt / m_u, c_tt / m_u], [0.0, 0.0], [0.0, 0.0]])
    c = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], a[3]])
    d = np.zeros((3, 2))
    return a, b, c, d


def simulate_linear(
    a: NDArray, b: NDArray, c: NDArray, d: NDArray, u: NDArray, fs_hz: float
) -> NDArray:
    """Outputs ``(n_out, n)`` of a linear system for inputs ``u`` ``(n, n_in)``, zero state.

    Exact for inputs held over each step: ``x[k+1] = Ad x[k] + Bd u[k]`` in modal form.
    """
    ad, bd, *_ = cont2discrete((a, b, c, d), 1.0 / fs_hz, method="zoh")
    lam, vecs = np.linalg.eig(ad)
    w = np.linalg.solve(vecs, bd) @ u.T  # modal inputs
    q = np.empty_like(w)
    for i in range(lam.size):
        q[i] = lfilter([0.0, 1.0], [1.0, -lam[i]], w[i])  # q[k] = λ q[k-1] + w[k-1]
    return np.asarray(c @ (vecs @ q).real + d @ u.T)


def simulate_wheel(
    truck: TruckParams,
    road: NDArray,
    road_rate: NDArray,
    body: NDArray,
    body_rate: NDArray,
    fs_hz: float,
) -> tuple[NDArray, NDArray]:
    """Step the friction wheel (semi-implicit Euler at ``fs_hz``): ``(Fz, z̈_w)``.

    States are deviations from the static equilibrium: wheel height z_w and speed, and the
    servo's slow correction δ of the arm's length.
    """
    m, fz0 = truck.wheel_mass_kg, truck.vertical_load_n
    k_t, c_t = truck.tire_stiffness_n_per_m, truck.tire_damping_ns_per_m
    k_a, c_a = truck.arm_stiffness_n_per_m, truck.arm_damping_ns_per_m
    w_s = 2 * math.pi * truck.servo_bandwidth_hz
    dt = 1.0 / fs_hz
    n = road.size
    fz_out, acc_out = [0.0] * n, [0.0] * n
    z = v = dl = 0.0
    for k, (zr, vr, zb, vb) in enumerate(
        zip(road.tolist(), road_rate.tolist(), body.tolist(), body_rate.tolist(), strict=True)
    ):
        fz = fz0 + k_t * (zr - z) + c_t * (vr - v)
        if fz < 0.0:
            fz = 0.0  # the tyre cannot pull: the wheel is in the air
        arm = k_a * (zb - z - dl) + c_a * (vb - v)
        acc = (fz - fz0 + arm) / m
        v += acc * dt
        z += v * dt
        dl += w_s * (zb - z - dl) * dt
        fz_out[k], acc_out[k] = fz, acc
    return np.asarray(fz_out), np.asarray(acc_out)


def simulate_vertical(truck: TruckParams, u: NDArray, fs_hz: float) -> Vertical:
    """Run truck and wheel on inputs ``u`` ``(n, 4)``: [z, ż] under the truck, then the wheel."""
    z_b, v_b, a_b = simulate_linear(*truck_state_space(truck), u[:, :2], fs_hz)
    fz, acc = simulate_wheel(truck, u[:, 2], u[:, 3], z_b, v_b, fs_hz)
    return Vertical(fz_n=fz, wheel_acc_ms2=acc, body_acc_ms2=a_b)


def relax(
    target: NDArray, v: NDArray, fs_hz: float, length_m: float, contact: NDArray | None = None
) -> NDArray:
    """First-order lag in distance: ``dF/ds = (target - F) / length`` (tyre relaxation).

    In time the lag is ``length / v``: short at speed, and the force holds still when the
    truck stands (the carcass keeps its deflection). Where ``contact`` is False (the wheel
    in the air) there is no force, and after landing it builds up again over ``length``.
    """
    alpha = (1.0 - np.exp(-np.maximum(v, 0.0) / (fs_hz * length_m))).tolist()
    x = target.tolist()
    touching = [True] * len(x) if contact is None else contact.tolist()
    out = [0.0] * len(x)
    y = x[0] if v[0] > 0 else 0.0
    for k, (xk, ak, on) in enumerate(zip(x, alpha, touching, strict=True)):
        y = y + ak * (xk - y) if on else 0.0
        out[k] = y
    return np.asarray(out)


def load_sensitivity(fz: NDArray, fz0: float, eps: float) -> NDArray:
    """Friction falls as load rises: ``μ(Fz) = μ (1 - eps (Fz - Fz0) / Fz0)``.

    The lateral force ``μ(Fz) Fz`` is then concave in the load, so its mean drops as the
    load's variance grows (the mean-variance relation the BQMF exploits, report §2.13).
    """
    return np.asarray(np.clip(1.0 - eps * (fz - fz0) / fz0, 0.5, 1.5))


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
