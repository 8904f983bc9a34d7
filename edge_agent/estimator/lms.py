"""Adaptive feed-forward vibration canceller (report §2.9, eq. 2.6-2.15).

The filtered load-cell signal d(n) is modelled as the output of a short FIR filter
on the filtered vertical acceleration u(n) (eq. 2.6) whose weights are identified
on line by LMS (eq. 2.14). The spec's accelerometer is gravity-removed, so u has
zero mean and a plain FIR on u cannot carry the static lateral force, which is the
part that holds the friction. The canceller therefore has one extra *bias tap*
``h0`` on a constant regressor of 1:

    y(n) = h0(n) + sum_l h_l(n) u(n - l) + g(n) x(n)  (eq. 2.6 with a bias tap)
    e(n) = d(n) - y(n)                                 (eq. 2.7)
    h_l(n) = h_l(n-1) + rho * u(n - l) * e(n)          (eq. 2.14; NLMS: / (eps + |u|^2))
    h0(n)  = h0(n-1) + rho_0 * e(n)                    (the bias tap, its own step)
    g(n)   = g(n-1) + rho_x * x(n) * e(n) / (eps + x^2) (optional lateral reference)

``h0`` is the vibration-free static force, and friction follows from it by the
report's affine map mu = -a (h0 + b) (eq. 2.15). The map is linear, so the chain
applies it to d before the canceller: then h0 is mu itself and the step sizes do
not depend on the truck's load or load-cell gain (docs/estimator.md).

The optional second reference x(n) is the lateral accelerometer (§2.12 b): steering
then moves the tap g and not h0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LmsOutput:
    """Arrays returned by :meth:`LmsCanceller.run` (one value per sample)."""

    bias: np.ndarray
    error: np.ndarray


class LmsCanceller:
    """LMS / NLMS feed-forward canceller: ``n_taps`` taps on u, a bias tap, a lateral tap.

    Parameters
    ----------
    n_taps : FIR taps on the reference u(n) .. u(n - n_taps + 1) (report: 4).
    step : rho of eq. 2.14 (report: 0.005). With ``normalized`` it is the NLMS step.
    bias_step : step of the bias tap h0 (fraction of the error taken per sample).
    normalized : divide the tap update by ``eps + sum u^2`` (normalised LMS).
    eps : regularisation of the NLMS normaliser, in units of u squared.
    lateral_step : NLMS step of the lateral-reference tap; 0 disables adaptation of g.
    lateral_gain : initial value of g.
    tap_spacing : samples between taps, D: taps on u(n), u(n - D), ... (report: 1). A
        spacing > 1 lets 4 taps span a quarter period of the 1-2 Hz body band.
    n_extra : further reference signals, one tap each (0-2), adapted like the u taps:
        the chain passes the integrated acceleration (velocity, displacement).
    """

    def __init__(
        self,
        n_taps: int = 4,
        step: float = 0.005,
        bias_step: float = 0.05,
        normalized: bool = False,
        eps: float = 1e-3,
        lateral_step: float = 0.0,
        lateral_gain: float = 0.0,
        tap_spacing: int = 1,
        n_extra: int = 0,
    ) -> None:
        if tap_spacing < 1:
            raise ValueError(f"tap_spacing must be >= 1; got {tap_spacing}")
        if n_taps < 1:
            raise ValueError(f"n_taps must be >= 1; got {n_taps}")
        if not 0 <= n_extra <= 2:
            raise ValueError(f"n_extra must be 0, 1 or 2; got {n_extra}")
        if not 0.0 <= bias_step < 2.0:
            raise ValueError(f"bias_step must be in [0, 2); got {bias_step}")
        self.n_taps = n_taps
        self.step_size = float(step)
        self.bias_step = float(bias_step)
        self.normalized = normalized
        self.eps = float(eps)
        self.lateral_step = float(lateral_step)
        self.lateral_gain = float(lateral_gain)
        self.tap_spacing = int(tap_spacing)
        self.weights = [0.0] * n_taps
        self.n_extra = n_extra
        self.extra_weights = [0.0] * n_extra
        self.bias = 0.0
        self._span = (n_taps - 1) * self.tap_spacing + 1
        self._u = [0.0] * self._span  # newest first
        self._started = False

    def reset(self) -> None:
        """Clear the reference history (after a gap); keep the weights."""
        self._u = [0.0] * self._span
        self._started = False

    def step(
        self,
        d: float,
        u: float,
        x: float = 0.0,
        adapt: bool = True,
        extra: tuple[float, ...] = (),
    ) -> tuple[float, float]:
        """One sample: returns (bias tap h0 after the update, error e(n)).

        ``adapt=False`` freezes the taps on u (accelerometer not trusted); the bias
        tap keeps tracking so the static force is still followed.
        """
        hist = self._u
        hist.insert(0, u)
        hist.pop()
        buf = hist[:: self.tap_spacing]
        w = self.weights
        n_taps = self.n_taps
        if not self._started:
            # start the bias at the first sample's vibration-free value: causal
            y0 = self.lateral_gain * x
            for i in range(n_taps):
                y0 += w[i] * buf[i]
            for i, v in enumerate(extra):
                y0 += self.extra_weights[i] * v
            self.bias = d - y0
            self._started = True
        ex = list(extra) + [0.0] * (2 - len(extra))
        we = self.extra_weights + [0.0] * (2 - self.n_extra)
        y = self.bias + self.lateral_gain * x
        for i in range(n_taps):
            y += w[i] * buf[i]
        y += we[0] * ex[0]
        y += we[1] * ex[1]
        e = d - y
        if adapt:
            g = self.step_size * e
            if self.normalized:
                p = self.eps
                for i in range(n_taps):
                    p += buf[i] * buf[i]
                p += ex[0] * ex[0]
                p += ex[1] * ex[1]
                g = g / p
            for i in range(n_taps):
                w[i] += g * buf[i]
            for i in range(self.n_extra):
                self.extra_weights[i] += g * ex[i]
        if self.lateral_step:
            self.lateral_gain += self.lateral_step * x * e / (self.eps + x * x)
        self.bias += self.bias_step * e
        return self.bias, e

    def run(
        self,
        d: np.ndarray,
        u: np.ndarray,
        x: np.ndarray | None = None,
        adapt: np.ndarray | None = None,
        extra: tuple[np.ndarray, ...] = (),
    ) -> LmsOutput:
        """Run over arrays; the same numbers as calling :meth:`step` per sample."""
        d_list = np.asarray(d, dtype=float).tolist()
        u_list = np.asarray(u, dtype=float).tolist()
        n = len(d_list)
        x_list = [0.0] * n if x is None else np.asarray(x, dtype=float).tolist()
        adapt_list = [True] * n if adapt is None else np.asarray(adapt, dtype=bool).tolist()
        if len(extra) != self.n_extra:
            raise ValueError(f"expected {self.n_extra} extra references; got {len(extra)}")
        ex = [np.asarray(e, dtype=float).tolist() for e in extra]
        ex += [[0.0] * n for _ in range(2 - len(ex))]
        bias_out = [0.0] * n
        err_out = [0.0] * n
        k0 = 0
        if not self._started and n:
            first = tuple(e[0] for e in ex[: self.n_extra])
            bias_out[0], err_out[0] = self.step(
                d_list[0], u_list[0], x_list[0], adapt_list[0], first
            )
            k0 = 1
        if self.n_taps == 4:
            self._run4(d_list, u_list, x_list, adapt_list, bias_out, err_out, k0, ex[0], ex[1])
        else:
            step = self.step
            for k in range(k0, n):
                bias_out[k], err_out[k] = step(
                    d_list[k],
                    u_list[k],
                    x_list[k],
                    adapt_list[k],
                    tuple(e[k] for e in ex[: self.n_extra]),
                )
        return LmsOutput(np.array(bias_out), np.array(err_out))

    def _run4(
        self,
        d: list[float],
        u: list[float],
        x: list[float],
        adapt: list[bool],
        bias_out: list[float],
        err_out: list[float],
        k0: int,
        ex0: list[float],
        ex1: list[float],
    ) -> None:
        """:meth:`step` unrolled for 4 taps, the same operations in the same order."""
        if k0 >= len(d):
            return
        w0, w1, w2, w3 = self.weights
        we0, we1 = (self.extra_weights + [0.0, 0.0])[:2]
        n_extra = self.n_extra
        sp = self.tap_spacing
        span = self._span
        # the last span-1 references (oldest first), then the new ones
        ext = self._u[::-1][1:] + u[k0:]
        bias, lat = self.bias, self.lateral_gain
        rho, rho_b, rho_x, eps = self.step_size, self.bias_step, self.lateral_step, self.eps
        normalized = self.normalized
        for k in range(k0, len(d)):
            j = k - k0 + span - 1
            u0 = ext[j]
            u1 = ext[j - sp]
            u2 = ext[j - 2 * sp]
            u3 = ext[j - 3 * sp]
            xk = x[k]
            y = bias + lat * xk
            y += w0 * u0
            y += w1 * u1
            y += w2 * u2
            y += w3 * u3
            e0 = ex0[k]
            e1 = ex1[k]
            y += we0 * e0
            y += we1 * e1
            e = d[k] - y
            if adapt[k]:
                g = rho * e
                if normalized:
                    p = eps
                    p += u0 * u0
                    p += u1 * u1
                    p += u2 * u2
                    p += u3 * u3
                    p += e0 * e0
                    p += e1 * e1
                    g = g / p
                w0 += g * u0
                w1 += g * u1
                w2 += g * u2
                w3 += g * u3
                if n_extra:
                    we0 += g * e0
                    if n_extra == 2:
                        we1 += g * e1
            if rho_x:
                lat += rho_x * xk * e / (eps + xk * xk)
            bias += rho_b * e
            bias_out[k] = bias
            err_out[k] = e
        self.weights = [w0, w1, w2, w3]
        self.extra_weights = [we0, we1][:n_extra]
        self._u = ext[::-1][:span]
        self.bias, self.lateral_gain = bias, lat
