"""``edge-agent validate``: the scenario library through every estimator, as a report.

For each scenario of :func:`frictionlab.sim.scenario_library` the simulator makes the
run and, for the same truck, a labelled calibration run; ``calibrate`` fits the
calibration from the labelled run only, and ``replay`` runs every method over the
scenario run with it. The outputs are scored against the simulator's truth
(:mod:`frictionlab.validation.metrics`) and written as ``report.md`` with PNG figures
in the style of the report's Figures 2.13-2.18, 2.22 and 3.5.
"""

from __future__ import annotations

import csv
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from domain.units import MPS_PER_MPH
from domain.vocabulary import MU_THRESHOLD_DEFAULT
from edge_agent.calibration import Calibration
from edge_agent.estimator import METHODS, Decision
from frictionlab.fitting import calibrate_run
from frictionlab.replay import replay_run
from frictionlab.validation.metrics import Score, Truth, score

if TYPE_CHECKING:
    from frictionlab.sim import Scenario

SPEED_BAND_MPS = (20 * MPS_PER_MPH - 0.5, 40 * MPS_PER_MPH + 0.5)
"""Onsets counted for the latency targets: 20-40 mph (with half a m/s of slack)."""

COLORS = {"lms": "tab:blue", "xcorr": "tab:orange", "bqmf": "tab:green", "lowpass": "tab:red"}


@dataclass
class MethodResult:
    method: str
    score: Score
    real_time_factor: float
    t: np.ndarray
    mu: np.ndarray
    accel_fallback_s: float
    decisions: list[Decision] = field(default_factory=list)
    duration_s: float = 0.0
    cpu_s: float = 0.0


@dataclass
class ScenarioResult:
    name: str
    description: str
    truth: Truth
    calibration: Calibration
    force_t: np.ndarray
    force_mu: np.ndarray
    methods: dict[str, MethodResult] = field(default_factory=dict)


def read_truth(path: Path) -> Truth:
    """truth.csv (t,distance_m,mu_true,surface,speed_mps,...) to arrays."""
    with path.open(encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        col = {name: k for k, name in enumerate(header)}
        rows = [
            (r[col["t"]], r[col["mu_true"]], r[col["speed_mps"]], r[col["surface"]])
            for r in reader
            if r
        ]
    a = np.array([r[:3] for r in rows], dtype=float).reshape(-1, 3)
    return Truth(t=a[:, 0], mu=a[:, 1], speed_mps=a[:, 2], surface=tuple(r[3] for r in rows))


def read_mu(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """mu.csv to (t, mu)."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=(0, 1), ndmin=2)
    return data[:, 0], data[:, 1]


def run_scenario(
    scenario: Scenario,
    work: Path,
    methods: Sequence[str] = METHODS,
) -> ScenarioResult:
    """Simulate, calibrate from the labelled run, replay every method, score."""
    from edge_agent.runlog import open_run
    from frictionlab.sim import simulate, simulate_calibration
    from frictionlab.sim.output import LABELS_FILE, TRUTH_FILE

    simulate(scenario, work / "run")
    simulate_calibration(scenario, work / "cal")
    cal = calibrate_run(work / "cal", work / "cal" / LABELS_FILE)
    truth = read_truth(work / "run" / TRUTH_FILE)
    run = open_run(work / "run")
    rate_hz = run.meta.sample_rate_hz
    block = run.sensors().read_all()
    force_mu = -cal.a * (block.force_lat_n + cal.b)
    res = ScenarioResult(scenario.name, scenario.description, truth, cal, block.t, force_mu)
    for m in methods:
        out = work / f"out-{m}"
        summary = replay_run(work / "run", out, method=m, calibration=cal)
        # speed: the best of a few identical replays (as timeit), so one hiccup of a
        # shared machine does not stand for the code's cost; outputs are identical
        cpu_s = min(
            [summary.cpu_s]
            + [
                replay_run(work / "run", out, method=m, calibration=cal).cpu_s
                for _ in range(SPEED_REPEATS - 1)
            ]
        )
        t, mu = read_mu(out / "mu.csv")
        sc_m = score(truth, t, mu, summary.decisions, MU_THRESHOLD_DEFAULT)
        res.methods[m] = MethodResult(
            method=m,
            score=sc_m,
            real_time_factor=summary.duration_s / cpu_s if cpu_s > 0 else float("inf"),
            t=t,
            mu=mu,
            accel_fallback_s=summary.accel_fallback_samples / rate_hz,
            decisions=summary.decisions,
            duration_s=summary.duration_s,
            cpu_s=cpu_s,
        )
    return res


def _fmt(x: float | None, unit: float = 1000.0, digits: int = 0) -> str:
    if x is None or not np.isfinite(x):
        return "–"
    return f"{x * unit:.{digits}f}"


def band_latencies(res: ScenarioResult, method: str) -> list[float | None]:
    """Latencies (s; None = miss) of the ice onsets at 20-40 mph (the latency target)."""
    sc = res.methods[method].score
    lo, hi = SPEED_BAND_MPS
    return [
        lat
        for p, lat in zip(sc.patches, sc.latencies_s, strict=True)
        if p.is_ice and lo <= p.speed_mps <= hi
    ]


def plot_scenario(res: ScenarioResult, png: Path) -> None:
    """Raw and filtered force, mu per method vs truth, applicator commands (Fig. 2.13, 3.5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from edge_agent.estimator.lowpass import ButterworthLowpass

    t0 = res.truth.t[0]
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True, height_ratios=[2, 3, 1.4])
    ax = axes[0]
    rate = 1.0 / np.median(np.diff(res.force_t)) if res.force_t.size > 1 else 250.0
    filled = np.where(np.isfinite(res.force_mu), res.force_mu, np.nanmean(res.force_mu))
    filt = ButterworthLowpass(5.0, rate).run(filled)
    ax.plot(res.force_t - t0, res.force_mu, color="0.75", lw=0.5, label="raw force (as mu)")
    ax.plot(res.force_t - t0, filt, color="0.3", lw=0.8, label="5 Hz low-pass")
    ax.set_ylabel("force / F_z")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{res.name}: {res.description}"[:110], fontsize=10)
    ax = axes[1]
    ax.plot(res.truth.t - t0, res.truth.mu, color="k", lw=1.5, label="true mu at the wheel")
    for m, r in res.methods.items():
        ax.plot(r.t - t0, r.mu, color=COLORS.get(m), lw=0.9, label=m)
    ax.axhline(MU_THRESHOLD_DEFAULT, color="k", ls=":", lw=0.8)
    ax.set_ylim(-0.05, 1.1)
    ax.set_ylabel("mu")
    ax.legend(loc="lower left", fontsize=8, ncol=5)
    ax = axes[2]
    low = res.truth.mu < MU_THRESHOLD_DEFAULT
    ax.fill_between(res.truth.t - t0, 0, len(res.methods), where=low, color="0.85", step="post")
    for k, (m, r) in enumerate(res.methods.items()):
        on = _on_signal(r, res.truth.t)
        ax.plot(res.truth.t - t0, k + 0.8 * on, color=COLORS.get(m), lw=1.0)
    ax.set_yticks([k + 0.4 for k in range(len(res.methods))], list(res.methods))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("applicator")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


def _on_signal(r: MethodResult, t: np.ndarray) -> np.ndarray:
    """The applicator command (0/1) at times t from the decisions."""
    on = np.zeros(t.size)
    for sw in r.decisions:
        k = int(np.searchsorted(t, sw.t))
        on[k:] = 1.0 if sw.on else 0.0
    return on


def plot_onset(res: ScenarioResult, png: Path) -> bool:
    """Zoom on the first onset: mu per method and the commands (Fig. 2.17-2.18, 3.19)."""
    patches = next(iter(res.methods.values())).score.patches
    if not patches:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = patches[0]
    t0 = p.t_start
    fig, ax = plt.subplots(figsize=(8, 4))
    sel = (res.truth.t > t0 - 1.0) & (res.truth.t < t0 + 1.5)
    ax.plot(res.truth.t[sel] - t0, res.truth.mu[sel], color="k", lw=1.5, label="true mu")
    for m, r in res.methods.items():
        s = (r.t > t0 - 1.0) & (r.t < t0 + 1.5)
        ax.plot(r.t[s] - t0, r.mu[s], color=COLORS.get(m), lw=1.0, label=m)
        for sw in r.decisions:
            if sw.on and t0 - 1.0 < sw.t < t0 + 1.5:
                ax.axvline(sw.t - t0, color=COLORS.get(m), ls="--", lw=0.8)
    ax.axhline(MU_THRESHOLD_DEFAULT, color="k", ls=":", lw=0.8)
    ax.set_xlabel("time from true mu < 0.4 at the wheel [s] (dashed: applicator_on)")
    ax.set_ylabel("mu")
    ax.set_title(f"{res.name}: first onset at {p.speed_mps / MPS_PER_MPH:.0f} mph", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return True


SPEED_REPEATS = 3
"""Replays per scenario and method; the real-time factor is taken from the fastest."""

FALSE_ALARM_SCENARIOS = (
    "black_ice_vs_wet",
    "weaving_dry",
    "accel_brake_0_30_0",
    "rough_road_bumps_45mph",
)
"""The scenarios the issue's zero-false-alarm target names: wet, weaving, accel/decel, rough."""


@dataclass(frozen=True)
class Summary:
    """The issue's targets, measured over the whole library."""

    lms_latencies_s: list[float]
    lms_misses: int
    lowpass_latencies_s: list[float]
    false_alarms_by_scenario: dict[str, int]
    lms_steady_mae: float
    lms_min_rtf: float
    lms_total_rtf: float


def summarise(results: Sequence[ScenarioResult], default: str = "lms") -> Summary:
    """Pool the default estimator's and the baseline's figures over the library."""
    lat, low_lat, misses = [], [], 0
    for r in results:
        if default in r.methods:
            lat += [x for x in band_latencies(r, default) if x is not None]
            misses += r.methods[default].score.misses
        if "lowpass" in r.methods:
            low_lat += [x for x in band_latencies(r, "lowpass") if x is not None]
    maes = [r.methods[default].score.steady_mae for r in results if default in r.methods]
    weights = [r.methods[default].score.steady_samples for r in results if default in r.methods]
    finite = [(m, w) for m, w in zip(maes, weights, strict=True) if np.isfinite(m) and w > 0]
    mae = (
        float(np.average([m for m, _ in finite], weights=[w for _, w in finite]))
        if finite
        else float("nan")
    )
    return Summary(
        lms_latencies_s=lat,
        lms_misses=misses,
        lowpass_latencies_s=low_lat,
        false_alarms_by_scenario={
            r.name: r.methods[default].score.false_alarms for r in results if default in r.methods
        },
        lms_steady_mae=mae,
        lms_min_rtf=min(
            (r.methods[default].real_time_factor for r in results if default in r.methods),
            default=float("nan"),
        ),
        lms_total_rtf=sum(r.methods[default].duration_s for r in results if default in r.methods)
        / max(sum(r.methods[default].cpu_s for r in results if default in r.methods), 1e-9),
    )


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


HELDOUT_TRUCKS: dict[str, dict[str, float | int]] = {
    "A": {
        "loadcell_sign": 1,
        "loadcell_offset_n": -60.0,
        "loadcell_gain_error": -0.05,
        "meta_load_error": 0.04,
        "accel_body_coupling": 0.2,
    },
    "B": {
        "accel_lat_sign": -1,
        "body_freq_hz": 1.3,
        "wheel_mass_kg": 40.0,
        "arm_stiffness_n_per_m": 30000.0,
        "loadcell_gain_error": 0.04,
    },
    "C": {
        "body_freq_hz": 1.9,
        "tire_stiffness_n_per_m": 1.3e5,
        "accel_body_coupling": 0.8,
        "loadcell_offset_n": 25.0,
        "meta_load_error": -0.03,
    },
}
"""Trucks the estimator was not tuned on: each library scenario is simulated again with
another seed (another road profile and noise) and one of these truck variations, then
calibrated from its own labelled run like any new truck."""

HELDOUT_SEED_OFFSET = 777


@dataclass(frozen=True)
class HeldOutRow:
    truck: str
    scenario: str
    score: Score


def heldout_scenario(scenario: Scenario, truck: str) -> Scenario:
    """The scenario with another seed and the held-out truck variation ``truck``."""
    from dataclasses import replace

    return replace(
        scenario,
        seed=scenario.seed + HELDOUT_SEED_OFFSET,
        truck=replace(scenario.truck, **HELDOUT_TRUCKS[truck]),  # type: ignore[arg-type]
    )


def render_heldout(rows: Sequence[HeldOutRow]) -> list[str]:
    """Markdown for the held-out trucks (default estimator only)."""
    lat = [
        x
        for r in rows
        for p, x in zip(r.score.patches, r.score.latencies_s, strict=True)
        if x is not None and p.is_ice and SPEED_BAND_MPS[0] <= p.speed_mps <= SPEED_BAND_MPS[1]
    ]
    maes = [r.score.steady_mae for r in rows if np.isfinite(r.score.steady_mae)]
    lines = [
        "## Held-out trucks (not tuned on)",
        "",
        "Every scenario again with another seed and a truck variation, calibrated from its "
        "own labelled run: "
        + "; ".join(
            f"**{k}**: " + ", ".join(f"{a}={b}" for a, b in v.items())
            for k, v in HELDOUT_TRUCKS.items()
        )
        + ".",
        "",
        f"`lms`: ice-onset latency at 20-40 mph median {_fmt(_pct(lat, 50))} ms, "
        f"p90 {_fmt(_pct(lat, 90))} ms (n = {len(lat)}); "
        f"{sum(r.score.misses for r in rows)} missed patches; "
        f"{sum(r.score.false_alarms for r in rows)} false alarms; "
        f"steady mu MAE mean {np.mean(maes) if maes else float('nan'):.3f}, "
        f"max {max(maes) if maes else float('nan'):.3f}.",
        "",
        "| truck | scenario | patches | missed | false alarms | latencies [ms] | steady mu MAE |",
        "| --- | --- | ---: | ---: | ---: | --- | ---: |",
    ]
    for r in rows:
        lats = ", ".join(_fmt(x) for x in r.score.latencies_s) or "–"
        lines.append(
            f"| {r.truck} | {r.scenario} | {len(r.score.patches)} | {r.score.misses} | "
            f"{r.score.false_alarms} | {lats} | {r.score.steady_mae:.3f} |"
        )
    return lines + [""]


def render_markdown(
    results: Sequence[ScenarioResult],
    figures: dict[str, list[str]],
    heldout_rows: Sequence[HeldOutRow] = (),
) -> str:
    """The report: targets, then a table per scenario and method, then the figures."""
    s = summarise(results)
    med, p90 = _pct(s.lms_latencies_s, 50), _pct(s.lms_latencies_s, 90)
    low_med = _pct(s.lowpass_latencies_s, 50)
    fa_total = sum(s.false_alarms_by_scenario.values())
    fa_target = sum(s.false_alarms_by_scenario.get(name, 0) for name in FALSE_ALARM_SCENARIOS)
    others = {
        k: v for k, v in s.false_alarms_by_scenario.items() if v and k not in FALSE_ALARM_SCENARIOS
    }
    fa_elsewhere = f" ({', '.join(f'{k}: {v}' for k, v in others.items())})" if others else ""
    worst_mae = max(
        (r.methods["lms"].score.steady_mae for r in results if "lms" in r.methods),
        default=float("nan"),
    )

    def met(ok: bool) -> str:
        return "met" if ok else "**not met**"

    lines = [
        "# Friction estimator validation",
        "",
        "Generated by `edge-agent validate --out docs/validation` from the simulator's "
        "scenario library. Each scenario's truck is calibrated from its own simulated "
        "labelled run (`edge-agent calibrate`), then every estimator replays the scenario "
        "run causally (`edge-agent replay --calibration`). Latency is `applicator_on` minus "
        "the moment the true mu at the wheel crosses below 0.4; see "
        "`frictionlab/validation/metrics.py` for the exact definitions.",
        "",
        "## Targets (default estimator `lms`)",
        "",
        "| target | measured | |",
        "| --- | --- | --- |",
        f"| median latency <= 100 ms over the ice onsets at 20-40 mph | {_fmt(med)} ms "
        f"(n = {len(s.lms_latencies_s)}) | {met(med <= 0.100)} |",
        f"| p90 latency <= 150 ms | {_fmt(p90)} ms | {met(p90 <= 0.150)} |",
        f"| no missed patch | {s.lms_misses} missed | {met(s.lms_misses == 0)} |",
        f"| zero false alarms on the wet, weaving, accel/decel and rough-road scenarios "
        f"| {fa_target} on those ({', '.join(FALSE_ALARM_SCENARIOS)}); elsewhere in the "
        f"library {fa_total - fa_target}{fa_elsewhere} | {met(fa_target == 0)} |",
        f"| mu MAE <= 0.05 on steady stretches | {s.lms_steady_mae:.3f} (worst scenario "
        f"{worst_mae:.3f}) | {met(s.lms_steady_mae <= 0.05)} |",
        f"| replay >= 1000x real time, one core | {s.lms_total_rtf:.0f}x over the library "
        f"(slowest short run {s.lms_min_rtf:.0f}x; 10-min run: bench.md) | "
        f"{met(s.lms_total_rtf >= 1000)} |",
        f"| 0.5 Hz low-pass baseline slower (report: ~300 ms) | median {_fmt(low_med)} ms, "
        f"{_fmt(low_med - med)} ms slower | |",
        "",
        "Real-time factor: seconds of run per CPU second of the replay process (one core), "
        "reading sensors.csv and gps.nmea and writing mu.csv/events.csv included, the "
        f"fastest of {SPEED_REPEATS} identical replays (as `timeit`: the machine is shared). "
        "These runs are short (30-360 s), so opening the run and building the chain weigh "
        "in; the 10-minute run and the per-sample `step()` times are in [bench.md](bench.md).",
        "",
        "## Per scenario and estimator",
        "",
        "| scenario | method | patches | missed | false alarms | latency median [ms] "
        "| latency max [ms] | steady mu MAE | steady mu sd | accel fallback [s] | x real time |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in results:
        for m, mr in r.methods.items():
            sc = mr.score
            lats = [x for x in sc.latencies_s if x is not None]
            lines.append(
                f"| {r.name} | {m} | {len(sc.patches)} | {sc.misses} | {sc.false_alarms} | "
                f"{_fmt(_pct(lats, 50))} | {_fmt(max(lats) if lats else None)} | "
                f"{sc.steady_mae:.3f} | {sc.steady_sigma:.3f} | {mr.accel_fallback_s:.1f} | "
                f"{mr.real_time_factor:.0f} |"
            )
    lines += ["", "## Calibration per scenario truck", ""]
    lines += [
        "| scenario | N per unit mu (-1/a) | offset -b [N] | lateral [mu per m/s^2] | BQMF K |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for r in results:
        c = r.calibration
        lines.append(
            f"| {r.name} | {-1.0 / c.a:.1f} | {-c.b:.1f} | {c.lateral_gain:+.4f} | {c.bqmf_k:g} |"
        )
    if heldout_rows:
        lines += ["", *render_heldout(heldout_rows)]
    lines += ["", "## Figures", ""]
    for r in results:
        lines += [f"### {r.name}", "", r.description, ""]
        lines += [f"![{r.name}]({png})" for png in figures.get(r.name, [])]
        lines.append("")
    return "\n".join(lines)


def validate(
    out_dir: Path,
    scenarios: Sequence[Path],
    methods: Sequence[str] = METHODS,
    progress: Callable[[str], object] | None = None,
    heldout: bool = True,
) -> list[ScenarioResult]:
    """Run the scenarios, write ``out_dir/report.md`` and its PNGs; return the results."""
    from frictionlab.sim import load_scenario

    out_dir.mkdir(parents=True, exist_ok=True)
    results: list[ScenarioResult] = []
    figures: dict[str, list[str]] = {}
    heldout_rows: list[HeldOutRow] = []
    for path in scenarios:
        if progress is not None:
            progress(path.stem)
        scenario = load_scenario(path)
        with tempfile.TemporaryDirectory(prefix="frictionmap-validate-") as tmp:
            res = run_scenario(scenario, Path(tmp), methods)
        if heldout:
            for truck in HELDOUT_TRUCKS:
                if progress is not None:
                    progress(f"{path.stem} on held-out truck {truck}")
                with tempfile.TemporaryDirectory(prefix="frictionmap-validate-") as tmp:
                    ho = run_scenario(heldout_scenario(scenario, truck), Path(tmp), ["lms"])
                heldout_rows.append(HeldOutRow(truck, scenario.name, ho.methods["lms"].score))
        results.append(res)
        pngs = [f"{res.name}.png"]
        plot_scenario(res, out_dir / pngs[0])
        if plot_onset(res, out_dir / f"{res.name}-onset.png"):
            pngs.append(f"{res.name}-onset.png")
        figures[res.name] = pngs
    text = render_markdown(results, figures, heldout_rows)
    (out_dir / "report.md").write_text(text, encoding="utf-8")
    return results
