"""Randomized scenarios: trucks, roads, drives, surfaces and faults a fleet varies.

:func:`random_run` draws one :class:`RandomRun` from a seed: a truck (load-cell sign,
offset and gain, meta.json's static load, the static load itself, mounting resonances,
accelerometer placement and sign, tyre relaxation, applicator geometry and delay, GPS
error), a road of 2-3.5 km (ISO 8608 class A-D, bumps and potholes, gentle curves), a
speed profile between 20 and 55 mph with the truck's own acceleration and braking limits,
weaving, a sequence of surface stretches (ice 0.08-0.25, snow 0.25-0.40, slush
0.40-0.50, wet 0.6-0.8; transitions 0.3-25 m, patches 5-300 m, some entered through
wet or slush) separated by dry road, and accelerometer faults (NaN bursts and dropouts,
some ending just before a patch; sparse NaN cells; dropped samples).

Everything comes from ``np.random.default_rng([seed, index])``: the same (seed, index)
always gives the same run, and a set is reproducible from its seed alone. The runs are
built on the simulator's own scenario model (:mod:`frictionlab.sim.model`); the
accelerometer bursts are applied to the simulated samples by :func:`apply_accel_bursts`.
Ranges are in :data:`RANGES` so the docs and the tests read them from one place.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np

from edge_agent.gps.geo import destination
from edge_agent.runlog import SensorBlock
from frictionlab.sim.model import (
    ISO_8608_GD0,
    MPH,
    Bump,
    Faults,
    Road,
    Scenario,
    Speed,
    Surface,
    Weave,
)
from frictionlab.sim.truck import TruckParams

RANGES: dict[str, tuple[float, float]] = {
    "ice": (0.08, 0.25),
    "snow": (0.25, 0.40),
    "slush": (0.40, 0.50),
    "wet": (0.60, 0.80),
    "dry": (0.80, 0.92),
    "speed_mph": (20.0, 55.0),
    "transition_m": (0.3, 25.0),
    "patch_m": (5.0, 300.0),
    "road_m": (2000.0, 3500.0),
}
"""Friction levels per surface class, speeds, transitions, patch and road lengths."""

SURFACE_NAMES = {
    "ice": "hard_ice",
    "snow": "packed_snow",
    "slush": "slush",
    "wet": "wet_asphalt",
}
"""The simulator's surface name for each class (``ice`` in the name marks an ice patch)."""

ROUGHNESS_CLASSES = ("A", "B", "C", "D")
ROUGHNESS_WEIGHTS = (0.2, 0.35, 0.3, 0.15)
"""ISO 8608 classes and how often each is drawn (D, a poor road, least often)."""


@dataclass(frozen=True)
class AccelBurst:
    """Accelerometer samples lost to NaN in ``[start_s, end_s)`` from the run's start."""

    start_s: float
    end_s: float
    axes: tuple[str, ...] = ("acc_vert_ms2",)


@dataclass(frozen=True)
class RandomRun:
    """One randomized run: the scenario, the accelerometer bursts, what was drawn."""

    index: int
    scenario: Scenario
    bursts: tuple[AccelBurst, ...]
    roughness_class: str


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def random_truck(rng: np.random.Generator, truck_id: str) -> TruckParams:
    """A truck no tuning has seen: sensor mounting, loads and resonances drawn at random."""
    body_mass = _u(rng, 1800.0, 3500.0)
    truck_tire = _u(rng, 0.8e6, 1.4e6)
    # the body cannot bounce faster than on its tyres alone (TruckParams.validate)
    f_max = 0.9 * math.sqrt(truck_tire / body_mass) / (2 * math.pi)
    return TruckParams(
        truck_id=truck_id,
        vertical_load_n=_u(rng, 700.0, 1200.0),
        meta_load_error=_u(rng, -0.06, 0.06),
        loadcell_sign=int(rng.choice([-1, 1])),
        loadcell_offset_n=_u(rng, -80.0, 80.0),
        loadcell_gain_error=_u(rng, -0.08, 0.08),
        loadcell_noise_n=_u(rng, 1.5, 6.0),
        loadcell_delay_s=_u(rng, 0.004, 0.014),
        body_mass_kg=body_mass,
        truck_tire_stiffness_n_per_m=truck_tire,
        body_freq_hz=min(_u(rng, 1.1, 2.1), f_max),
        body_damping=_u(rng, 0.12, 0.4),
        wheel_mass_kg=_u(rng, 22.0, 45.0),
        tire_stiffness_n_per_m=_u(rng, 0.75e5, 1.4e5),
        tire_damping_ns_per_m=_u(rng, 80.0, 300.0),
        arm_stiffness_n_per_m=_u(rng, 1.4e4, 3.6e4),
        arm_damping_ns_per_m=_u(rng, 300.0, 1000.0),
        lateral_mass_kg=_u(rng, 30.0, 55.0),
        relaxation_length_m=_u(rng, 0.12, 0.32),
        load_sensitivity=_u(rng, 0.05, 0.15),
        accel_noise_ms2=_u(rng, 0.02, 0.12),
        accel_bias_ms2=_u(rng, -0.1, 0.1),
        accel_body_coupling=_u(rng, 0.0, 1.0),
        accel_lat_sign=int(rng.choice([-1, 1])),
        accel_cross_axis=_u(rng, 0.0, 0.1),
        wheel_to_applicator_m=_u(rng, 5.0, 7.5),
        applicator_delay_s=_u(rng, 0.3, 0.45),
        gps_error_m=_u(rng, 1.0, 5.0),
        gps_error_tau_s=_u(rng, 30.0, 200.0),
    )


def _points(rng: np.random.Generator, length_m: float) -> tuple[tuple[float, float, float], ...]:
    """A polyline of gentle curves near central Minnesota, 250-500 m between vertices."""
    lat, lon = 45.0 + _u(rng, 0.0, 1.0), -94.0 + _u(rng, 0.0, 1.5)
    heading = _u(rng, 0.0, 360.0)
    elev = _u(rng, 250.0, 350.0)
    pts = [(lat, lon, elev)]
    done = 0.0
    while done < length_m:
        step = min(_u(rng, 250.0, 500.0), length_m - done) or length_m - done
        heading = (heading + _u(rng, -25.0, 25.0)) % 360.0
        la, lo = destination(lat, lon, heading, step)
        lat, lon = float(la), float(lo)
        elev += step * _u(rng, -0.03, 0.03)
        pts.append((lat, lon, elev))
        done += step
    return tuple(pts)


def _stretch(
    rng: np.random.Generator, kind: str, start_m: float, length_m: float, transition_m: float
) -> Surface:
    lo, hi = RANGES[kind]
    return Surface(SURFACE_NAMES[kind], start_m, start_m + length_m, _u(rng, lo, hi), transition_m)


def _transition(rng: np.random.Generator, length_m: float) -> float:
    """0.3-25 m, drawn log-uniformly (sharp edges as often as long ramps), <= the stretch."""
    lo, hi = RANGES["transition_m"]
    return min(float(np.exp(rng.uniform(math.log(lo), math.log(hi)))), 0.8 * length_m)


def _patch_length(rng: np.random.Generator) -> float:
    lo, hi = RANGES["patch_m"]
    return float(np.exp(rng.uniform(math.log(lo), math.log(hi))))


def random_surfaces(rng: np.random.Generator, length_m: float) -> tuple[Surface, ...]:
    """Stretches separated by 80-400 m of dry road; the first 150-300 m stay dry.

    Each stretch is a low-friction patch (ice or snow, a third of them entered through
    wet road or slush), or a wet or slush stretch alone (the false-alarm cases).
    """
    out: list[Surface] = []
    s = _u(rng, 150.0, 300.0)
    while True:
        what = rng.choice(["ice", "snow", "lead_in", "wet", "slush"], p=[0.3, 0.2, 0.2, 0.15, 0.15])
        if what in ("wet", "slush"):
            n = _u(rng, 30.0, 300.0)
            if s + n + 30 > length_m:
                break
            out.append(_stretch(rng, str(what), s, n, _transition(rng, n)))
        else:
            kind = str(rng.choice(["ice", "snow"])) if what == "lead_in" else str(what)
            lead = _u(rng, 10.0, 60.0) if what == "lead_in" else 0.0
            n = _patch_length(rng)
            if s + lead + n + 30 > length_m:
                break
            if lead:
                lead_kind = str(rng.choice(["wet", "slush"]))
                out.append(_stretch(rng, lead_kind, s, lead, _transition(rng, lead)))
            out.append(_stretch(rng, kind, s + lead, n, _transition(rng, n)))
            n += lead
        last = out[-1]
        s = last.end_m + last.transition_m + _u(rng, 80.0, 400.0)
    return tuple(out)


def random_bumps(rng: np.random.Generator, length_m: float, cls: str) -> tuple[Bump, ...]:
    """Joints, bumps and potholes: more and higher on a rougher road."""
    per_km = {"A": 1.0, "B": 2.0, "C": 4.0, "D": 6.0}[cls]
    n = int(rng.poisson(per_km * length_m / 1000.0))
    return tuple(
        Bump(
            at_m=_u(rng, 20.0, length_m - 20.0),
            height_m=float(rng.choice([-1.0, 1.0])) * _u(rng, 0.008, 0.04),
            length_m=_u(rng, 0.2, 0.8),
        )
        for _ in range(n)
    )


def random_speed(rng: np.random.Generator, length_m: float) -> Speed:
    """Speed knots every 200-700 m between 20 and 55 mph; the truck's own accel/brake."""
    lo, hi = RANGES["speed_mph"]
    knots = [(0.0, _u(rng, lo, hi) * MPH)]
    s = 0.0
    while s < length_m:
        s += _u(rng, 200.0, 700.0)
        knots.append((min(s, length_m + 50.0), _u(rng, lo, hi) * MPH))
    return Speed(
        "by_distance",
        tuple(knots),
        max_lat_accel_ms2=_u(rng, 2.0, 3.5),
        max_accel_ms2=_u(rng, 0.6, 2.0),
        max_brake_ms2=_u(rng, 1.0, 3.5),
    )


def random_weaves(rng: np.random.Generator, length_m: float) -> tuple[Weave, ...]:
    """Zero to three stretches of weaving (0.5-2.5 m/s², 2-6 s period), 100-500 m each."""
    out = []
    for _ in range(int(rng.integers(0, 4))):
        a = _u(rng, 50.0, length_m - 150.0)
        out.append(
            Weave(
                a,
                min(a + _u(rng, 100.0, 500.0), length_m),
                "distance",
                _u(rng, 0.5, 2.5),
                _u(rng, 2.0, 6.0),
            )
        )
    return tuple(out)


def random_bursts(
    rng: np.random.Generator, onsets_s: list[float], duration_s: float
) -> tuple[AccelBurst, ...]:
    """Accelerometer NaN bursts on half the runs: some end 0-3 s before a patch's onset
    (the first patch after a fault), others fall anywhere, a few cover the onset itself."""
    if rng.random() < 0.5 or duration_s < 20.0:
        return ()
    out = []
    for _ in range(int(rng.integers(1, 4))):
        length = float(np.exp(rng.uniform(math.log(0.05), math.log(3.0))))
        axes: tuple[str, ...] = (
            ("acc_vert_ms2",) if rng.random() < 0.6 else ("acc_vert_ms2", "acc_lat_ms2")
        )
        pick = rng.random()
        if onsets_s and pick < 0.5:
            end = float(rng.choice(onsets_s)) - _u(rng, 0.0, 3.0)
        elif onsets_s and pick < 0.65:
            end = float(rng.choice(onsets_s)) + _u(rng, 0.05, 0.5)
        else:
            end = _u(rng, 5.0, duration_s)
        start = max(end - length, 1.0)
        if end > start:
            out.append(AccelBurst(start, end, axes))
    return tuple(out)


def random_run(seed: int, index: int) -> RandomRun:
    """The ``index``-th run of the set drawn from ``seed`` (see the module docstring)."""
    rng = np.random.default_rng([seed, index])
    cls = str(rng.choice(ROUGHNESS_CLASSES, p=ROUGHNESS_WEIGHTS))
    length = _u(rng, *RANGES["road_m"])
    truck = random_truck(rng, f"rand-{seed}-{index:03d}")
    road = Road(
        points=_points(rng, length),
        roughness_gd0=ISO_8608_GD0[cls] * float(np.exp(rng.uniform(-0.5, 0.5))),
        default_surface="dry_asphalt",
        default_mu=_u(rng, *RANGES["dry"]),
        surfaces=random_surfaces(rng, length),
        bumps=random_bumps(rng, length, cls),
        curve_smoothing_m=_u(rng, 10.0, 30.0),
    )
    faults = Faults(
        drop_rate=float(rng.choice([0.0, 1e-4, 1e-3])),
        drop_burst_max=int(rng.integers(1, 6)),
        nan_rate=float(rng.choice([0.0, 1e-4, 5e-4])),
    )
    scenario = Scenario(
        name=f"random-{seed}-{index:03d}",
        road=road,
        speed=random_speed(rng, length),
        seed=int(rng.integers(0, 2**31 - 1)),
        description=f"randomized run {index} of seed {seed} (ISO 8608 class {cls})",
        start_time=dt.datetime(2010, 1, 15, 14, 0, tzinfo=dt.UTC) + dt.timedelta(hours=index),
        weaves=random_weaves(rng, length),
        faults=faults,
        truck=truck,
    )
    return RandomRun(index, scenario, (), cls)


def with_bursts(run: RandomRun, onsets_s: list[float], duration_s: float) -> RandomRun:
    """The run with its accelerometer bursts drawn (they need the simulated onset times)."""
    rng = np.random.default_rng([run.scenario.seed, 99])
    return RandomRun(
        run.index, run.scenario, random_bursts(rng, onsets_s, duration_s), run.roughness_class
    )


def apply_accel_bursts(block: SensorBlock, bursts: tuple[AccelBurst, ...]) -> None:
    """Set the bursts' accelerometer samples to NaN, in place (times from the block's start)."""
    if not len(block):
        return
    rel = block.t - block.t[0]
    for b in bursts:
        sel = (rel >= b.start_s) & (rel < b.end_s)
        for axis in b.axes:
            getattr(block, axis)[sel] = np.nan
