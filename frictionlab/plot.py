"""A run's signals, spectrum and accelerometer-force lag, as a PNG (``edge-agent plot RUN``).

The panels follow the report's figures: the load cell before and after a 5 Hz low-pass
(Figure 2.6), the force spectrum with its 1-2 Hz and 10 Hz bands (Figure 2.5), the
10 Hz low-passed force and vertical acceleration together (Figure 2.9) and their
cross-correlation over lags in samples (Figure 2.10). With a simulated run's truth.csv
beside the log, the true μ and speed are drawn too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfilt, welch

from edge_agent.runlog import SensorBlock, open_run
from frictionlab.sim.engine import Truth
from frictionlab.sim.output import TRUTH_FILE, read_truth

BANDS_HZ = ((1.0, 2.0), (8.0, 12.0))
"""The two noise bands of Figure 2.5, shaded on the spectrum."""


def _filled(x: NDArray) -> NDArray:
    """NaN readings bridged linearly, for filtering and spectra."""
    bad = np.isnan(x)
    if not bad.any() or bad.all():
        return np.nan_to_num(x)
    k = np.arange(x.size)
    return np.where(bad, np.interp(k, k[~bad], x[~bad]), x)


def _lowpass(x: NDArray, corner_hz: float, rate_hz: float) -> NDArray:
    sos = butter(2, corner_hz, fs=rate_hz, output="sos")
    return np.asarray(sosfilt(sos, x - x[0]) + x[0])


def _vibration(x: NDArray, rate_hz: float) -> NDArray:
    """0.5-10 Hz: the vibration, without the steady force and its steps at surface changes."""
    sos = butter(2, (0.5, 10.0), btype="bandpass", fs=rate_hz, output="sos")
    return np.asarray(sosfilt(sos, x - x[0]))


def lag_correlation(u: NDArray, d: NDArray, max_lag: int = 15) -> tuple[NDArray, NDArray]:
    """Correlation coefficient of ``d(n)`` with ``u(n - p)`` for p in ``-max_lag..max_lag``.

    A peak at p > 0 means the force follows the accelerometer by p samples.
    """
    lags = np.arange(-max_lag, max_lag + 1)
    n = u.size
    cc = []
    for p in lags:
        a = u[max_lag - p : n - max_lag - p]
        b = d[max_lag : n - max_lag]
        cc.append(np.corrcoef(a, b)[0, 1])
    return lags, np.asarray(cc)


def plot_run(run_dir: Path, out: Path, start_s: float = 0.0, end_s: float | None = None) -> Path:
    """Draw the run's figure into ``out`` (PNG) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = open_run(run_dir)
    rate = run.meta.sample_rate_hz
    block = run.sensors().read_all()
    if len(block) < 4 * rate:
        raise ValueError(f"{run.sensors_path}: fewer than 4 s of samples to plot")
    t0 = block.t[0]
    sel = (block.t - t0 >= start_s) & ((block.t - t0 <= end_s) if end_s is not None else True)
    b = SensorBlock.from_columns(block.columns()[sel])
    t = b.t - t0
    force = _filled(b.force_lat_n)
    acc = _filled(b.acc_vert_ms2)
    truth = read_truth(run_dir / TRUTH_FILE) if (run_dir / TRUTH_FILE).is_file() else None

    fig = plt.figure(figsize=(13, 12), constrained_layout=True)
    grid = fig.add_gridspec(5, 3, height_ratios=[1.3, 1, 1, 0.8, 1.2])
    ax_f = fig.add_subplot(grid[0, :])
    ax_f.plot(t, force, color="0.7", lw=0.5, label="load cell (raw)")
    ax_f.plot(t, _lowpass(force, 5.0, rate), color="tab:blue", lw=1.0, label="2nd-order LPF 5 Hz")
    ax_f.set_ylabel("force_lat_n [N]")
    ax_f.set_title(f"{run_dir.name}: {run.meta.truck_id}, {len(b)} samples at {rate:g} Hz")
    if truth is not None:
        ax_mu = ax_f.twinx()
        ax_mu.plot(truth.t - t0, truth.mu_true, color="k", lw=1.2, label="true μ")
        ax_mu.set_ylim(0, 1.2)
        ax_mu.set_xlim(t[0], t[-1])
        ax_mu.set_ylabel("μ (truth)")
        ax_mu.legend(loc="upper right")
    ax_f.legend(loc="upper left")
    _signal(fig.add_subplot(grid[1, :], sharex=ax_f), t, acc, rate, "acc_vert_ms2 [m/s²]")
    ax_l = fig.add_subplot(grid[2, :], sharex=ax_f)
    ax_l.plot(t, b.acc_long_ms2, color="tab:purple", lw=0.5, alpha=0.8, label="acc_long_ms2")
    ax_l.plot(t, b.acc_lat_ms2, color="tab:green", lw=0.5, alpha=0.8, label="acc_lat_ms2")
    ax_l.set_ylabel("[m/s²]")
    ax_l.legend(loc="upper left")
    ax_v = fig.add_subplot(grid[3, :], sharex=ax_f)
    if truth is not None:
        ax_v.plot(truth.t - t0, truth.speed_mps, color="k", lw=1.0)
    ax_v.set_ylabel("speed [m/s]")
    ax_v.set_xlabel("time since start of run [s]")
    steady = _steady_part(b.t, truth)
    _spectrum(fig.add_subplot(grid[4, 0]), force[steady], acc[steady], rate, steady.stop > 0)
    _overlay(fig.add_subplot(grid[4, 1]), t, force, acc, rate, steady)
    _xcorr(fig.add_subplot(grid[4, 2]), force[steady], acc[steady], rate)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _signal(ax: Any, t: NDArray, x: NDArray, rate: float, label: str) -> None:
    ax.plot(t, x, color="0.7", lw=0.5, label="raw")
    ax.plot(t, _lowpass(x, 10.0, rate), color="tab:orange", lw=0.8, label="LPF 10 Hz")
    ax.set_ylabel(label)
    ax.legend(loc="upper left")


def _steady_part(t: NDArray, truth: Truth | None) -> slice:
    """Samples of the longest stretch of constant true μ (the whole run without truth).

    Spectra and correlations of the vibration are then not swamped by the force's steps
    at surface changes.
    """
    if truth is None:
        return slice(0, t.size)
    mu = np.interp(t, truth.t, truth.mu_true)
    change = np.flatnonzero(np.abs(np.diff(mu)) > 1e-6) + 1
    edges = np.concatenate([[0], change, [t.size]])
    k = int(np.argmax(np.diff(edges)))
    return slice(int(edges[k]), int(edges[k + 1]))


def _spectrum(ax: Any, force: NDArray, acc: NDArray, rate: float, steady: bool) -> None:
    nper = int(min(4096, 2 ** np.floor(np.log2(force.size / 4))))
    f, pf = welch(force - force.mean(), fs=rate, nperseg=nper)
    _, pa = welch(acc - acc.mean(), fs=rate, nperseg=nper)
    for lo, hi in BANDS_HZ:
        ax.axvspan(lo, hi, color="0.9")
    ax.semilogy(f, pf, color="tab:blue", label="force [N²/Hz]")
    ax.semilogy(f, pa, color="tab:orange", label="acc_vert [(m/s²)²/Hz]")
    ax.set_xlim(0, 30)
    ax.set_xlabel("frequency [Hz]")
    what = "longest steady stretch" if steady else "whole run"
    ax.set_title(f"spectrum, {what}; Fig. 2.5 bands shaded", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)


def _overlay(ax: Any, t: NDArray, force: NDArray, acc: NDArray, rate: float, steady: slice) -> None:
    n = int(2 * rate)
    first = min(steady.start + int(2 * rate), max(steady.stop - n, steady.start))
    sl = slice(first, min(force.size, first + n))
    fl, al = _vibration(force, rate)[sl], _vibration(acc, rate)[sl]
    fz = (fl - fl.mean()) / (fl.std() or 1.0)
    az = (al - al.mean()) / (al.std() or 1.0)
    sign = 1.0 if np.corrcoef(fz, az)[0, 1] >= 0 else -1.0
    ax.plot(t[sl], fz, color="tab:blue", lw=1.0, label="force, 0.5-10 Hz")
    ax.plot(t[sl], sign * az, color="tab:orange", lw=1.0, label=f"{'+' if sign > 0 else '-'}acc")
    ax.set_title("normalised, 2 s (cf. Fig. 2.9)", fontsize=10)
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=8)


def _xcorr(ax: Any, force: NDArray, acc: NDArray, rate: float) -> None:
    lags, cc = lag_correlation(_vibration(acc, rate), _vibration(force, rate))
    best = int(lags[np.argmax(np.abs(cc))])
    ax.stem(lags, np.abs(cc))
    ax.axvline(best, color="tab:red", lw=1)
    ax.set_xlabel("force lag behind acc_vert [samples], both 0.5-10 Hz")
    ax.set_ylabel("|correlation|")
    ax.set_title(
        f"peak at {best} samples = {1000 * best / rate:.0f} ms (cf. Fig. 2.10)", fontsize=10
    )
