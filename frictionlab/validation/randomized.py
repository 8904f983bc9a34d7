"""Randomized validation: a seeded set of trucks and roads no tuning has seen.

For each run of :func:`frictionlab.sim.randomize.random_run` the simulator makes the run
and the same truck's labelled calibration drive; the calibration is fitted from the
labelled drive only (as for any new truck), then the estimator replays the run causally
(its batch path, bit-equal to the truck's ``step()``). Everything stays in memory.

Scored against the simulator's truth (:mod:`frictionlab.validation.metrics`):

* latency per onset (a patch of true mu < 0.4), by surface class (ice < 0.25 <= snow)
  and speed band at the onset; misses;
* false alarms (an ``applicator_on`` that belongs to no patch) by the road under the
  wheel at that moment: dry, wet, slush >= 0.45, or the grey zone 0.40-0.45 (not a
  target), per 100 km of that road;
* steady-stretch mu MAE;
* untreated metres of the patches against a zero-latency oracle on the same runs, by
  the controller's rule (:mod:`edge_agent.control`): a decision at ``t_on`` opens a
  demand at the wheel's position ``detection_delay_s`` earlier (the agent's 0.15 s),
  material lands from ``landing_m(s(t_on), v)`` (zero-velocity applicator,
  ``x = s - L + v delay``) or from the demand's start if that is still ahead, and until
  ``post_m`` past where the decision clears. The oracle decides at the true crossings.

``python -m frictionlab.validation.randomized --runs N --seed S`` or
``edge-agent validate --randomized N --seed S --out DIR`` print and write the table.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from domain.landing import LandingModel
from domain.units import MPS_PER_MPH
from domain.vocabulary import MU_THRESHOLD_DEFAULT, ApplicatorKind
from edge_agent.estimator import Decision, EstimatorConfig, make_estimator
from frictionlab.validation.metrics import Patch, Truth, score

THRESHOLD_MU = MU_THRESHOLD_DEFAULT
GREY_MU = 0.45
"""False alarms between the threshold and this are the grey zone: reported, not a target."""
SPEED_BANDS_MPH = ((0.0, 30.0), (30.0, 40.0), (40.0, 99.0))
BAND_NAMES = ("20-30 mph", "30-40 mph", "40-55 mph")
ROAD_CLASSES = ("dry", "wet", "slush>=0.45", "grey 0.40-0.45")
TARGET_ROADS = ROAD_CLASSES[:3]
"""Where the issue wants zero false alarms."""
AFTER_FAULT_S = 3.0
"""An onset this soon after an accelerometer burst ends (or during one) is 'after a fault'."""
BACKDATE_S = 0.15
"""The agent's controller back-dates a wheel decision by this (runtime config default)."""
PRE_M = POST_M = 0.5
"""The controller's default margins (ControllerConfig)."""
HELDOUT_SEED = 15
"""The held-out set reported in docs/validation (tuning used other seeds)."""
DEV_SEED = 1


@dataclass
class Onset:
    """One patch: its class, speed band, latency (s, None = missed), untreated metres."""

    run: int
    cls: str
    band: str
    mu_min: float
    speed_mph: float
    transition_m: float
    latency_s: float | None
    untreated_m: float
    oracle_untreated_m: float
    after_fault: bool


@dataclass
class FalseAlarm:
    run: int
    t_s: float
    """Seconds from the run's start."""
    road: str
    mu_true: float


@dataclass
class RunScore:
    """One run: its onsets, false alarms, km per road class, steady error."""

    index: int
    roughness: str
    onsets: list[Onset] = field(default_factory=list)
    false_alarms: list[FalseAlarm] = field(default_factory=list)
    km: dict[str, float] = field(default_factory=dict)
    mae_sum: float = 0.0
    mae_n: int = 0
    duration_s: float = 0.0


@dataclass
class PreparedRun:
    """A simulated run with its bursts applied and its fitted calibration."""

    index: int
    roughness: str
    meta: object
    sensors: object
    truth: Truth
    distance_m: np.ndarray
    landing: LandingModel
    bursts: list[tuple[float, float]]
    transitions: list[tuple[float, float]]
    calibration: object


def road_class(mu: float, surface: str) -> str:
    """The false-alarm class of the road under the wheel."""
    if mu < THRESHOLD_MU:
        return "low"
    if mu < GREY_MU:
        return "grey 0.40-0.45"
    if surface == "slush" or mu < 0.55:
        return "slush>=0.45"
    if surface == "wet_asphalt" or mu < 0.78:
        return "wet"
    return "dry"


def prepare(seed: int, index: int, config: EstimatorConfig | None = None) -> PreparedRun:
    """Simulate run ``index`` of ``seed`` and its calibration drive; fit the calibration."""
    from edge_agent.runlog.labels import Label
    from frictionlab.fitting import CalibrationSignals, fit_calibration
    from frictionlab.sim import simulate, simulate_calibration
    from frictionlab.sim.randomize import apply_accel_bursts, random_run, with_bursts

    rr = random_run(seed, index)
    sim = simulate(rr.scenario)
    tr = sim.truth
    t0 = float(tr.t[0])
    truth = Truth(t=tr.t, mu=tr.mu_true, speed_mps=tr.speed_mps, surface=tuple(tr.surface))
    low = tr.mu_true < THRESHOLD_MU
    onsets = np.flatnonzero(np.diff(low.astype(np.int8)) == 1) + 1
    duration = float(tr.t[-1] - t0)
    rr = with_bursts(rr, [float(tr.t[k] - t0) for k in onsets], duration)
    apply_accel_bursts(sim.sensors, rr.bursts)
    cal_sim = simulate_calibration(rr.scenario)
    b = cal_sim.sensors
    sig = CalibrationSignals(b.t, b.force_lat_n, b.acc_vert_ms2, b.acc_lat_ms2, b.acc_long_ms2)
    cal = fit_calibration(
        sig,
        [Label(*lab) for lab in cal_sim.labels],
        cal_sim.meta,
        config=config,
        methods=("lms",),
    )
    truck = rr.scenario.truck
    landing = LandingModel(
        truck.wheel_to_applicator_m, ApplicatorKind.ZERO_VELOCITY, truck.applicator_delay_s
    )
    return PreparedRun(
        index=index,
        roughness=rr.roughness_class,
        meta=sim.meta,
        sensors=sim.sensors,
        truth=truth,
        distance_m=tr.distance_m,
        landing=landing,
        bursts=[(t0 + x.start_s, t0 + x.end_s) for x in rr.bursts],
        transitions=[(st.start_m, st.transition_m) for st in rr.scenario.road.surfaces],
        calibration=cal,
    )


def _covered(
    prep: PreparedRun, demands: list[tuple[float, float, float]]
) -> list[tuple[float, float]]:
    """Landed stretches for demands ``(t_on, s_start, s_end)`` by the controller's rule."""
    out = []
    for t_on, a, b in demands:
        s_on = float(np.interp(t_on, prep.truth.t, prep.distance_m))
        v_on = float(np.interp(t_on, prep.truth.t, prep.truth.speed_mps))
        x_on = prep.landing.landing_m(s_on, v_on)
        out.append((max(x_on, a - PRE_M), b + POST_M))
    return out


def _untreated(a: float, b: float, covered: list[tuple[float, float]]) -> float:
    got = sum(max(0.0, min(b, hi) - max(a, lo)) for lo, hi in covered)
    return max(0.0, (b - a) - got)


def _estimator_demands(
    prep: PreparedRun, decisions: list[Decision]
) -> list[tuple[float, float, float]]:
    t, s = prep.truth.t, prep.distance_m
    out, t_on = [], None
    for d in decisions:
        if d.on:
            t_on = d.t
        elif t_on is not None:
            out.append(
                (t_on, float(np.interp(t_on - BACKDATE_S, t, s)), float(np.interp(d.t, t, s)))
            )
            t_on = None
    if t_on is not None:
        out.append((t_on, float(np.interp(t_on - BACKDATE_S, t, s)), float(s[-1])))
    return out


def evaluate(prep: PreparedRun, config: EstimatorConfig | None = None) -> RunScore:
    """Replay the prepared run through the ``lms`` chain and score it."""
    blk = prep.sensors
    est = make_estimator("lms", prep.meta, prep.calibration, config)  # type: ignore[arg-type]
    out = est.run(blk.t, blk.force_lat_n, blk.acc_vert_ms2, blk.acc_lat_ms2)  # type: ignore[attr-defined]
    keep = np.arange(0, out.t.size, 5)  # the 50 Hz rows of mu.csv
    sc = score(prep.truth, out.t[keep], out.mu[keep], out.decisions, THRESHOLD_MU)
    tr = prep.truth
    t0 = float(tr.t[0])
    res = RunScore(prep.index, prep.roughness, duration_s=float(tr.t[-1] - t0))
    covered = _covered(prep, _estimator_demands(prep, out.decisions))
    for p, lat in zip(sc.patches, sc.latencies_s, strict=True):
        a = float(np.interp(p.t_start, tr.t, prep.distance_m))
        b = float(np.interp(p.t_end, tr.t, prep.distance_m))
        oracle = _covered(prep, [(p.t_start, a, b)])
        res.onsets.append(_onset(prep, p, lat, _untreated(a, b, covered), _untreated(a, b, oracle)))
    for t_fa in sc.false_alarm_times:
        k = min(int(np.searchsorted(tr.t, t_fa)), tr.t.size - 1)
        res.false_alarms.append(
            FalseAlarm(
                prep.index, t_fa - t0, road_class(float(tr.mu[k]), tr.surface[k]), float(tr.mu[k])
            )
        )
    ds = np.concatenate([[0.0], np.diff(prep.distance_m)])
    classes = np.array([road_class(m, s) for m, s in zip(tr.mu.tolist(), tr.surface, strict=True)])
    for c in ROAD_CLASSES:
        res.km[c] = float(ds[classes == c].sum() / 1000.0)
    if sc.steady_samples:
        res.mae_sum, res.mae_n = sc.steady_mae * sc.steady_samples, sc.steady_samples
    return res


def _onset(
    prep: PreparedRun, p: Patch, lat: float | None, untreated: float, oracle: float
) -> Onset:
    mph = p.speed_mps / MPS_PER_MPH
    band = next(
        n for n, (lo, hi) in zip(BAND_NAMES, SPEED_BANDS_MPH, strict=True) if lo <= mph < hi
    )
    s0 = float(np.interp(p.t_start, prep.truth.t, prep.distance_m))
    trans = min(prep.transitions, key=lambda st: abs(st[0] + 0.5 * st[1] - s0), default=(0.0, 0.0))
    after = any(a - 0.1 <= p.t_start <= b + AFTER_FAULT_S for a, b in prep.bursts)
    return Onset(
        run=prep.index,
        cls="ice" if p.mu_min < 0.25 else "snow",
        band=band,
        mu_min=p.mu_min,
        speed_mph=mph,
        transition_m=trans[1],
        latency_s=lat,
        untreated_m=untreated,
        oracle_untreated_m=oracle,
        after_fault=after,
    )


# -- the table ---------------------------------------------------------------------------


@dataclass
class Summary:
    """The set's figures (JSON-able, so an earlier build's can sit beside them)."""

    label: str
    seed: int
    runs: int
    onsets: int
    missed: int
    latency_ms: dict[str, list[float | None]]
    """Row name -> [n, median, p90, p99, max] in ms (n as a float)."""
    false_alarms: dict[str, int]
    km: dict[str, float]
    fa_per_100km: dict[str, float]
    mae: float
    untreated_m: float
    oracle_untreated_m: float
    startup_false_alarms: int
    false_alarm_list: list[tuple[int, float, str, float]] = field(default_factory=list)
    worst_onsets: list[tuple[int, str, float, float, float, float | None]] = field(
        default_factory=list
    )
    by_roughness: dict[str, list[float]] = field(default_factory=dict)
    """ISO 8608 class -> [onsets, missed, false alarms on dry/wet/slush >= 0.45, km]."""


def _stats(lat_s: list[float]) -> list[float | None]:
    if not lat_s:
        return [0.0, None, None, None, None]
    ms = np.asarray(lat_s) * 1000.0
    return [float(ms.size), *(float(np.percentile(ms, q)) for q in (50, 90, 99)), float(ms.max())]


def summarise(scores: Sequence[RunScore], seed: int, label: str) -> Summary:
    onsets = [o for s in scores for o in s.onsets]
    hit = [o for o in onsets if o.latency_s is not None]
    rows: dict[str, list[float | None]] = {"all": _stats([o.latency_s for o in hit])}  # type: ignore[misc]
    for cls in ("ice", "snow"):
        rows[cls] = _stats([o.latency_s for o in hit if o.cls == cls])  # type: ignore[misc]
        for band in BAND_NAMES:
            rows[f"{cls} {band}"] = _stats(
                [o.latency_s for o in hit if o.cls == cls and o.band == band]  # type: ignore[misc]
            )
    rows["after an accel fault"] = _stats([o.latency_s for o in hit if o.after_fault])  # type: ignore[misc]
    rows["patches below 0.35"] = _stats([o.latency_s for o in hit if o.mu_min < 0.35])  # type: ignore[misc]
    rows["snow 0.35-0.40"] = _stats([o.latency_s for o in hit if o.mu_min >= 0.35])  # type: ignore[misc]
    by_roughness: dict[str, list[float]] = {}
    for c in ("A", "B", "C", "D"):
        runs_c = [s for s in scores if s.roughness == c]
        hit_c = [o.latency_s for s in runs_c for o in s.onsets if o.latency_s is not None]
        rows[f"ISO 8608 class {c} roads"] = _stats(hit_c)
        n_c = sum(len(s.onsets) for s in runs_c)
        fa_c = sum(1 for s in runs_c for f in s.false_alarms if f.road in TARGET_ROADS)
        km_c = sum(s.km.get(r, 0.0) for s in runs_c for r in ROAD_CLASSES)
        by_roughness[c] = [float(n_c), float(n_c - len(hit_c)), float(fa_c), km_c]
    fas = [f for s in scores for f in s.false_alarms]
    km = {c: sum(s.km.get(c, 0.0) for s in scores) for c in ROAD_CLASSES}
    fa = {c: sum(1 for f in fas if f.road == c) for c in ROAD_CLASSES}
    mae_n = sum(s.mae_n for s in scores)
    worst = sorted(hit, key=lambda o: -(o.latency_s or 0.0))[:8]
    return Summary(
        label=label,
        seed=seed,
        runs=len(scores),
        onsets=len(onsets),
        missed=len(onsets) - len(hit),
        latency_ms=rows,
        false_alarms=fa,
        km=km,
        fa_per_100km={c: 100.0 * fa[c] / km[c] if km[c] > 0 else math.nan for c in ROAD_CLASSES},
        mae=sum(s.mae_sum for s in scores) / mae_n if mae_n else math.nan,
        untreated_m=sum(o.untreated_m for o in onsets),
        oracle_untreated_m=sum(o.oracle_untreated_m for o in onsets),
        startup_false_alarms=sum(1 for f in fas if f.t_s < 5.0),
        false_alarm_list=[(f.run, round(f.t_s, 2), f.road, round(f.mu_true, 3)) for f in fas],
        by_roughness=by_roughness,
        worst_onsets=[
            (
                o.run,
                o.cls,
                round(o.mu_min, 3),
                round(o.speed_mph, 1),
                round(o.transition_m, 1),
                None if o.latency_s is None else round(1000 * o.latency_s),
            )
            for o in worst
        ],
    )


def _ms(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.0f}"


def render(summaries: Sequence[Summary]) -> str:
    """Markdown: one column per summary (e.g. the old and the new detector)."""
    head = "| | " + " | ".join(s.label for s in summaries) + " |"
    sep = "| --- |" + " ---: |" * len(summaries)
    first = summaries[0]
    lines = [
        f"Seed {first.seed}: {first.runs} runs, {first.onsets} onsets (patches of true "
        f"mu < 0.4), {sum(first.km.values()):.0f} km of dry, wet and slush road.",
        "",
        "### Latency [ms]: n / median / p90 / p99 / max",
        "",
        head,
        sep,
    ]
    for row in first.latency_ms:
        cells = []
        for s in summaries:
            n, med, p90, p99, mx = s.latency_ms.get(row, [0.0, None, None, None, None])
            cells.append(f"{int(n or 0)} / {_ms(med)} / {_ms(p90)} / {_ms(p99)} / {_ms(mx)}")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines += ["", "### Misses, false alarms, error, untreated metres", "", head, sep]
    lines.append("| missed onsets | " + " | ".join(str(s.missed) for s in summaries) + " |")
    for c in ROAD_CLASSES:
        lines.append(
            f"| false alarms on {c} ({first.km[c]:.0f} km) | "
            + " | ".join(
                f"{s.false_alarms[c]} ({s.fa_per_100km[c]:.1f} per 100 km)" for s in summaries
            )
            + " |"
        )
    lines.append(
        "| ... of them in the first 5 s | "
        + " | ".join(str(s.startup_false_alarms) for s in summaries)
        + " |"
    )
    for c in ("A", "B", "C", "D"):
        cells = []
        for s in summaries:
            v = s.by_roughness.get(c)
            cells.append("–" if v is None else f"{v[1]:.0f} of {v[0]:.0f} missed, {v[2]:.0f} FA")
        km_c = first.by_roughness.get(c, [0.0, 0.0, 0.0, 0.0])[3]
        lines.append(f"| ISO class {c} roads ({km_c:.0f} km) | " + " | ".join(cells) + " |")
    lines.append("| steady mu MAE | " + " | ".join(f"{s.mae:.3f}" for s in summaries) + " |")
    lines.append(
        "| untreated m (oracle) | "
        + " | ".join(
            f"{s.untreated_m:.0f} ({s.oracle_untreated_m:.0f}; "
            f"{s.untreated_m / max(s.oracle_untreated_m, 1e-9):.2f}x)"
            for s in summaries
        )
        + " |"
    )
    return "\n".join(lines) + "\n"


def render_document(summaries: Sequence[Summary], command: str) -> str:
    """randomized.md: what the set is, the issue's targets for the last column, the table."""
    s = summaries[-1]
    n, med, p90, p99, mx = s.latency_ms["all"]
    fa = sum(s.false_alarms[c] for c in ("dry", "wet", "slush>=0.45"))
    ratio = s.untreated_m / max(s.oracle_untreated_m, 1e-9)

    def met(ok: bool) -> str:
        return "met" if ok else "**not met**"

    def ok_ms(x: float | None, limit: float) -> bool:
        return x is not None and x <= limit

    lines = [
        "# Randomized validation: trucks and roads the tuning never saw",
        "",
        f"Generated by `{command}`. Each run is drawn from its seed by "
        "`frictionlab/sim/randomize.py`: a truck (load-cell sign, offset +-80 N and gain "
        "+-8 %, meta.json's static load +-6 %, static load 700-1200 N, body and wheel-hop "
        "resonances, accelerometer placement and lateral sign, tyre relaxation, applicator "
        "5-7.5 m and 0.30-0.45 s, GPS error), a 2-3.5 km road (ISO 8608 class A-D, bumps and "
        "potholes, curves), speeds 20-55 mph with the truck's own acceleration and braking, "
        "weaving, surfaces (ice 0.08-0.25, snow 0.25-0.40, slush 0.40-0.50, wet 0.6-0.8; "
        "transitions 0.3-25 m, patches 5-300 m, a fifth entered through wet road or slush) "
        "and accelerometer NaN bursts (half the runs; many end just before an onset). Every "
        "truck is calibrated from its own simulated labelled drive, then the `lms` chain "
        "replays the run causally. Seed 15 is the held-out set; the detector's defaults were "
        "chosen on seeds 1 and 2. Definitions: `frictionlab/validation/randomized.py`.",
        "",
        "Columns, oldest first: the summaries given with `--baseline`, then this build. What "
        "changed between them, and why the targets that are not met are not: "
        "[docs/estimator.md](../estimator.md) (*Measured*, *Known limits*).",
        "",
        f"## Targets ({s.label})",
        "",
        "| target | measured | |",
        "| --- | --- | --- |",
        f"| every onset detected | {s.missed} of {s.onsets} missed | {met(s.missed == 0)} |",
        f"| median <= 80 ms | {_ms(med)} ms (n = {int(n or 0)}) | {met(ok_ms(med, 80))} |",
        f"| p90 <= 150 ms | {_ms(p90)} ms | {met(ok_ms(p90, 150))} |",
        f"| p99 <= 300 ms | {_ms(p99)} ms (max {_ms(mx)}) | {met(ok_ms(p99, 300))} |",
        f"| zero false alarms on dry, wet, slush >= 0.45 | {fa} "
        f"({s.false_alarms['dry']} dry, {s.false_alarms['wet']} wet, "
        f"{s.false_alarms['slush>=0.45']} slush) | {met(fa == 0)} |",
        f"| mu MAE <= 0.03 | {s.mae:.3f} | {met(s.mae <= 0.03)} |",
        f"| untreated <= 1.3x the zero-latency oracle's | {s.untreated_m:.0f} m vs "
        f"{s.oracle_untreated_m:.0f} m ({ratio:.2f}x) | {met(ratio <= 1.3)} |",
        "",
        "## Old and new side by side",
        "",
        render(summaries),
        f"## Slowest detected onsets ({s.label})",
        "",
        "| run | class | mu | mph | transition [m] | latency [ms] |",
        "| ---: | --- | ---: | ---: | ---: | ---: |",
        *[
            f"| {r} | {c} | {m:.3f} | {v:.0f} | {tr:.1f} | {_ms(lat)} |"
            for r, c, m, v, tr, lat in s.worst_onsets
        ],
        "",
    ]
    return "\n".join(lines)


def run_set(
    runs: int,
    seed: int,
    config: EstimatorConfig | None = None,
    progress: Callable[[int], object] | None = None,
) -> list[RunScore]:
    """Prepare and evaluate runs 0..runs-1 of ``seed``."""
    out = []
    for i in range(runs):
        if progress is not None:
            progress(i)
        out.append(evaluate(prepare(seed, i, config), config))
    return out


def write_randomized(
    out: Path | None,
    runs: int,
    seed: int,
    label: str = "this build",
    baseline: Path | Sequence[Path] | None = None,
    progress: Callable[[int], object] | None = None,
    command: str = "edge-agent validate --randomized N --seed S",
    config: EstimatorConfig | None = None,
) -> tuple[Summary, str]:
    """Run the set, render it (beside the ``baseline`` summary JSONs, oldest first), write
    ``out``'s files.

    Writes ``randomized.md`` (the table) and ``randomized-seed<S>.json`` (the summary,
    to compare a later build with).
    """
    s = summarise(run_set(runs, seed, config, progress=progress), seed, label)
    paths = [baseline] if isinstance(baseline, Path) else list(baseline or [])
    summaries = [Summary(**json.loads(p.read_text(encoding="utf-8"))) for p in paths]
    summaries.append(s)
    text = render_document(summaries, command)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "randomized.md").write_text(text, encoding="utf-8")
        (out / f"randomized-seed{seed}.json").write_text(
            json.dumps(asdict(s), indent=1), encoding="utf-8"
        )
    return s, text


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m frictionlab.validation.randomized --runs N --seed S [--out DIR]``."""
    import argparse

    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=45)
    ap.add_argument("--seed", type=int, default=HELDOUT_SEED)
    ap.add_argument("--label", default="this build")
    ap.add_argument("--out", type=Path, default=None, help="write randomized.md and .json here")
    ap.add_argument(
        "--baseline", type=Path, action="append", default=[], help="a summary JSON to compare"
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an EstimatorConfig field for this run (e.g. detector_z=1.7); repeatable",
    )
    args = ap.parse_args(argv)
    cfg = config_with(args.set)
    command = "python -m frictionlab.validation.randomized " + " ".join(argv or sys.argv[1:])
    text = write_randomized(
        args.out, args.runs, args.seed, args.label, args.baseline, command=command, config=cfg
    )[1]
    print(text)


def config_with(assignments: Sequence[str]) -> EstimatorConfig:
    """``EstimatorConfig`` with ``key=value`` fields replaced (values parsed as JSON)."""
    from dataclasses import fields, replace

    known = {f.name for f in fields(EstimatorConfig)}
    changes = {}
    for item in assignments:
        key, sep, value = item.partition("=")
        if not sep or key not in known:
            raise SystemExit(
                f"--set {item!r}: expected KEY=VALUE with KEY an EstimatorConfig field"
            )
        changes[key] = json.loads(value)
    return replace(EstimatorConfig(), **changes)


if __name__ == "__main__":
    main()
