"""Runs a scenario: road, drive, vertical dynamics, lateral force, sensors, GPS, faults.

The physics runs at four times the sample rate (1 kHz for 250 Hz); every channel then
passes the same anti-alias filter and is sampled at 250 Hz, and the sensors' own noise is
added to the samples. See ``docs/simulator.md`` for the model and its arguments.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from domain.units import STANDARD_GRAVITY_MS2
from domain.vocabulary import ApplicatorKind
from edge_agent.runlog import ApplicatorMeta, RunMeta, SensorBlock
from frictionlab.sim import dynamics
from frictionlab.sim.faults import apply_faults
from frictionlab.sim.model import Scenario
from frictionlab.sim.motion import Motion, drive, lateral_acceleration
from frictionlab.sim.output import LABELS_FILE, TRUTH_FILE, write_result
from frictionlab.sim.receiver import receiver_sentences
from frictionlab.sim.road import (
    Geometry,
    add_bumps,
    build_geometry,
    envelope,
    friction,
    roughness_profile,
)
from frictionlab.sim.truck import TruckParams

OVERSAMPLE = 4
PREROLL_S = 2.0
PROFILE_MARGIN_M = 120.0
"""The roughness is generated over [-margin, length + margin]: the same for every speed."""
TRUCK_CONTACT_LENGTH_M = 0.25
PROFILE_DX_M = 0.025


@dataclass(frozen=True)
class Truth:
    """What really happened, at every scheduled 250 Hz sample (recorded or dropped)."""

    t: NDArray
    distance_m: NDArray
    mu_true: NDArray
    """Friction under the wheel, transitions included."""
    surface: list[str]
    speed_mps: NDArray
    lat: NDArray
    lon: NDArray
    fz_n: NDArray
    """True vertical load on the friction wheel (lift-off: 0)."""
    force_lat_n: NDArray
    """True lateral force the load cell carries, before its sign, gain, offset and noise."""
    a_lat_ms2: NDArray
    a_long_ms2: NDArray
    recorded: NDArray
    """False for samples dropped from sensors.csv."""


@dataclass
class SimResult:
    """A simulated run: what the truck recorded, and what really happened."""

    scenario: Scenario
    meta: RunMeta
    sensors: SensorBlock
    sentences: list[str]
    """The gps.nmea lines."""
    truth: Truth
    summary: dict[str, Any] = field(default_factory=dict)
    """Times the wheel enters and leaves each surface, what was injected (truth.json)."""
    labels: list[tuple[float, float, float]] = field(default_factory=list)
    """Steady surveyed stretches ``(t_start, t_end, mu)``: set for calibration runs."""
    written_to: Path | None = None
    """Where the run log was written (by ``simulate(..., out)``), if it was."""

    @property
    def run_dir(self) -> Path:
        """The run directory written; an error if the result was not written."""
        if self.written_to is None:
            raise RuntimeError(f"{self.scenario.name}: not written (pass out= to simulate)")
        return self.written_to

    @property
    def truth_path(self) -> Path:
        return self.run_dir / TRUTH_FILE

    @property
    def labels_path(self) -> Path | None:
        """``LABELS.csv`` of a written calibration run; None for a run without labels."""
        return self.run_dir / LABELS_FILE if self.labels else None


def simulate(scen: Scenario, out: Path | str | None = None) -> SimResult:
    """Simulate one scenario; with ``out``, also write the run log and truth there."""
    result = _simulate(scen)
    if out is not None:
        write_result(result, Path(out))
    return result


@dataclass(frozen=True)
class _Physics:
    """The true state on the internal grid (``OVERSAMPLE`` times the sample rate)."""

    mu: NDArray
    surface_index: NDArray
    fz_n: NDArray
    load_cell_n: NDArray
    """Force the load cell carries, before its sign, gain, offset and noise."""
    a_lat_ms2: NDArray
    acc_vert_ms2: NDArray
    acc_lat_ms2: NDArray
    acc_long_ms2: NDArray


def _simulate(scen: Scenario) -> SimResult:
    truck = scen.truck
    fs_out = truck.sample_rate_hz
    geom = build_geometry(scen.road)
    motion = drive(scen.speed, geom, fs_out * OVERSAMPLE, PREROLL_S)
    streams = ("wheel_road", "truck_road", "noise", "gps", "faults")
    rng = {k: np.random.default_rng([scen.seed, i]) for i, k in enumerate(streams, start=1)}
    phys = _physics(scen, geom, motion, rng)

    i0 = int(round(PREROLL_S * fs_out * OVERSAMPLE))
    idx = i0 + OVERSAMPLE * np.arange(int(math.floor(motion.duration_s * fs_out)))
    idx = idx[idx < motion.t.size]
    signals = _measure(truck, phys, idx, rng["noise"])
    recorded = apply_faults(signals, scen.faults, fs_out, rng["faults"])

    t0 = scen.start_time.timestamp()
    t_out = np.round(t0 + np.arange(idx.size) / fs_out, 6)
    s_out = motion.s[idx]
    pos = geom.at(s_out)
    surfaces = [scen.road.default_surface, *(st.name for st in scen.road.surfaces)]
    truth = Truth(
        t=t_out,
        distance_m=s_out,
        mu_true=phys.mu[idx],
        surface=[surfaces[w + 1] for w in phys.surface_index[idx].tolist()],
        speed_mps=motion.v[idx],
        lat=pos["lat"],
        lon=pos["lon"],
        fz_n=phys.fz_n[idx],
        force_lat_n=phys.load_cell_n[idx],
        a_lat_ms2=phys.a_lat_ms2[idx],
        a_long_ms2=motion.a_long[idx],
        recorded=recorded,
    )
    sensors = SensorBlock(
        t=t_out[recorded],
        force_lat_n=signals["force_lat_n"][recorded],
        acc_vert_ms2=signals["acc_vert_ms2"][recorded],
        acc_lat_ms2=signals["acc_lat_ms2"][recorded],
        acc_long_ms2=signals["acc_long_ms2"][recorded],
    )
    sentences = _gps(scen, geom, motion, t0, rng["gps"])
    summary = _summary(scen, motion, phys.fz_n, t0)
    return SimResult(scen, _meta(scen), sensors, sentences, truth, summary)


def _physics(
    scen: Scenario, geom: Geometry, motion: Motion, rng: dict[str, np.random.Generator]
) -> _Physics:
    """Road, vertical dynamics, lateral force at the contact patch, what each sensor feels."""
    truck = scen.truck
    fs = truck.sample_rate_hz * OVERSAMPLE
    vert = dynamics.simulate_vertical(truck, _road_inputs(scen, geom, motion, rng), fs)
    mu, which = friction(scen.road, motion.s)
    fz = vert.fz_n
    grip = mu * fz * dynamics.load_sensitivity(fz, truck.vertical_load_n, truck.load_sensitivity)
    contact = dynamics.relax(grip, motion.v, fs, truck.relaxation_length_m, contact=fz > 0)
    a_lat = lateral_acceleration(motion, geom, scen.weaves)
    load_cell = dynamics.delay(contact - truck.lateral_mass_kg * a_lat, truck.loadcell_delay_s, fs)
    grade = np.interp(np.clip(motion.s, 0, geom.length_m), geom.s, geom.grade)
    r = truck.accel_body_coupling  # the accelerometer on the frame, between wheel and hinge
    cross = truck.accel_cross_axis * vert.wheel_acc_ms2
    return _Physics(
        mu=mu,
        surface_index=which,
        fz_n=fz,
        load_cell_n=load_cell,
        a_lat_ms2=a_lat,
        acc_vert_ms2=(1 - r) * vert.wheel_acc_ms2 + r * vert.body_acc_ms2,
        acc_lat_ms2=a_lat + cross,
        acc_long_ms2=motion.a_long + STANDARD_GRAVITY_MS2 * np.sin(np.arctan(grade)) + cross,
    )


def _measure(
    truck: TruckParams, phys: _Physics, idx: NDArray, rng: np.random.Generator
) -> dict[str, NDArray]:
    """Anti-alias filter, sample at ``idx``, then each sensor's mounting, gain and noise."""
    fs = truck.sample_rate_hz * OVERSAMPLE
    n = idx.size

    def sample(x: NDArray) -> NDArray:
        return dynamics.antialias(x, truck.antialias_hz, fs)[idx]

    def accel_noise() -> NDArray:
        return truck.accel_bias_ms2 + truck.accel_noise_ms2 * rng.standard_normal(n)

    gain = truck.loadcell_sign * (1 + truck.loadcell_gain_error)
    force = gain * sample(phys.load_cell_n) + truck.loadcell_offset_n
    return {
        "force_lat_n": force + truck.loadcell_noise_n * rng.standard_normal(n),
        "acc_vert_ms2": sample(phys.acc_vert_ms2) + accel_noise(),
        "acc_lat_ms2": truck.accel_lat_sign * sample(phys.acc_lat_ms2) + accel_noise(),
        "acc_long_ms2": sample(phys.acc_long_ms2) + accel_noise(),
    }


def _road_inputs(
    scen: Scenario, geom: Geometry, motion: Motion, rng: dict[str, np.random.Generator]
) -> NDArray:
    """``(n, 4)`` inputs of the vertical model: heights and vertical speeds of both roads."""
    road, truck = scen.road, scen.truck
    lo, hi = -PROFILE_MARGIN_M, geom.length_m + PROFILE_MARGIN_M
    if motion.s.min() < lo:
        raise ValueError("pre-roll runs off the generated road (speed above 60 m/s?)")
    sg, z1, z2 = roughness_profile(
        lo,
        hi,
        road.roughness_gd0,
        rng["wheel_road"],
        dx=PROFILE_DX_M,
        coherence_wavelength_m=truck.track_coherence_wavelength_m,
        rng_other=rng["truck_road"],
    )
    z_wheel = envelope(add_bumps(sg, z1, road.bumps), PROFILE_DX_M, truck.contact_length_m)
    z_truck = envelope(add_bumps(sg, z2, road.bumps), PROFILE_DX_M, TRUCK_CONTACT_LENGTH_M)
    cols = []
    for z in (z_truck, z_wheel):
        slope = np.gradient(z, PROFILE_DX_M)
        h = np.interp(motion.s, sg, z)
        cols += [h - h[0], motion.v * np.interp(motion.s, sg, slope)]
    return np.column_stack(cols)


def _gps(
    scen: Scenario, geom: Geometry, motion: Motion, t0: float, rng: np.random.Generator
) -> list[str]:
    first, last = math.ceil(t0), t0 + motion.duration_s
    fix_t = np.arange(first, last + 1e-9, 1.0)
    rel = fix_t - t0
    s = np.interp(rel, motion.t, motion.s)
    pos = geom.at(s)
    void = np.zeros(fix_t.size, dtype=bool)
    for a, b in scen.faults.gps_outages:
        void |= (rel >= a) & (rel < b)
    return receiver_sentences(
        fix_t,
        pos["lat"],
        pos["lon"],
        pos["elevation_m"],
        np.interp(rel, motion.t, motion.v),
        pos["heading_deg"],
        void,
        scen.truck,
        rng,
    )


def _meta(scen: Scenario) -> RunMeta:
    truck = scen.truck
    return RunMeta(
        truck_id=truck.truck_id,
        sample_rate_hz=truck.sample_rate_hz,
        wheel_to_applicator_m=truck.wheel_to_applicator_m,
        vertical_load_n=round(truck.meta_vertical_load_n, 1),
        slip_angle_deg=truck.slip_angle_deg,
        applicator=ApplicatorMeta(ApplicatorKind(truck.applicator_kind), truck.applicator_delay_s),
        extra={"simulated": {"scenario": scen.name, "seed": scen.seed}},
    )


def _summary(scen: Scenario, motion: Motion, fz: NDArray, t0: float) -> dict[str, Any]:
    """When the wheel enters and leaves each stretch (UTC epoch s), and what was injected."""

    def time_at(dist: float) -> float | None:
        reached = np.flatnonzero(motion.s >= dist)
        return None if reached.size == 0 else round(t0 + float(motion.t[reached[0]]), 4)

    rec = motion.t >= 0
    return {
        "scenario": scen.name,
        "description": scen.description,
        "seed": scen.seed,
        "t_start": t0,
        "t_end": round(t0 + motion.duration_s, 4),
        "surfaces": [
            {
                "name": st.name,
                "mu": st.mu,
                "start_m": st.start_m,
                "end_m": st.end_m,
                "transition_m": st.transition_m,
                "t_enter": time_at(st.start_m),
                "t_exit": time_at(st.end_m),
            }
            for st in scen.road.surfaces
        ],
        "bumps": [
            {"at_m": b.at_m, "height_m": b.height_m, "t": time_at(b.at_m)} for b in scen.road.bumps
        ],
        "lift_off_fraction": round(float(np.mean(fz[rec] <= 0.0)), 5),
        "true_vertical_load_n": scen.truck.vertical_load_n,
        "truck": asdict(scen.truck),
        "faults": asdict(scen.faults),
    }
