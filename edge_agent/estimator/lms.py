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
        d_arr = np.ascontiguousarray(d, dtype=float)
        u_arr = np.ascontiguousarray(u, dtype=float)
        n = len(d_arr)
        x_arr = np.zeros(n) if x is None else np.ascontiguousarray(x, dtype=float)
        adapt_arr = np.ones(n, bool) if adapt is None else np.ascontiguousarray(adapt, dtype=bool)
        if len(extra) != self.n_extra:
            raise ValueError(f"expected {self.n_extra} extra references; got {len(extra)}")
        ex = [np.ascontiguousarray(e, dtype=float) for e in extra]
        ex += [np.zeros(n) for _ in range(2 - len(ex))]
        bias_out = np.zeros(n)
        err_out = np.zeros(n)
        k0 = 0
        if not self._started and n:
            first = tuple(float(e[0]) for e in ex[: self.n_extra])
            bias_out[0], err_out[0] = self.step(
                float(d_arr[0]), float(u_arr[0]), float(x_arr[0]), bool(adapt_arr[0]), first
            )
            k0 = 1
        if self.n_taps == 4:
            self._run4(d_arr, u_arr, x_arr, adapt_arr, bias_out, err_out, k0, ex[0], ex[1])
        else:
            step = self.step
            for k in range(k0, n):
                bias_out[k], err_out[k] = step(
                    float(d_arr[k]),
                    float(u_arr[k]),
                    float(x_arr[k]),
                    bool(adapt_arr[k]),
                    tuple(float(e[k]) for e in ex[: self.n_extra]),
                )
        return LmsOutput(bias_out, err_out)

    def _run4(
        self,
        d: np.ndarray,
        u: np.ndarray,
        x: np.ndarray,
        adapt: np.ndarray,
        bias_out: np.ndarray,
        err_out: np.ndarray,
        k0: int,
        ex0: np.ndarray,
        ex1: np.ndarray,
    ) -> None:
        """:meth:`step` for 4 taps in the compiled loop (the same operations, same order)."""
        if k0 >= len(d):
            return
        span = self._span
        # the last span-1 references (oldest first), then the new ones
        ext = np.concatenate([np.array(self._u[::-1][1:], dtype=float), u[k0:]])
        state = np.array(
            [*self.weights, *(self.extra_weights + [0.0, 0.0])[:2], self.bias, self.lateral_gain]
        )
        # the batch path only (replay, validation): the 250 Hz loop never loads numba
        from edge_agent.estimator.kernels import lms4_loop

        lms4_loop(
            d,
            ext,
            x,
            adapt,
            ex0,
            ex1,
            bias_out,
            err_out,
            k0,
            span,
            self.tap_spacing,
            self.n_extra,
            self.normalized,
            state,
            self.step_size,
            self.bias_step,
            self.lateral_step,
            self.eps,
        )
        values = state.tolist()
        self.weights = values[0:4]
        self.extra_weights = values[4:6][: self.n_extra]
        self.bias, self.lateral_gain = values[6], values[7]
        self._u = ext[::-1][:span].tolist()
