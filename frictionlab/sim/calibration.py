"""The calibration drive of a scenario: the same truck over surveyed stretches of known μ.

It starts at the scenario's first road point, heads the way the road first heads, drives
the stretches in order at a constant moderate speed, weaves gently over the last one (so
the load cell's share of lateral acceleration can be fitted), and labels the steady part
of each stretch (``LABELS.csv``: ``t_start,t_end,mu``): from the end of the transition plus five
relaxation lengths plus ``margin_m``, to ``margin_m`` before the next change.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from edge_agent.gps.geo import bearing_deg, destination
from frictionlab.sim.engine import SimResult, simulate
from frictionlab.sim.model import (
    Calibration,
    Faults,
    Road,
    Scenario,
    Speed,
    Surface,
    Weave,
)
from frictionlab.sim.output import write_result


def calibration_scenario(scen: Scenario) -> Scenario:
    """The scenario's calibration drive as a scenario of its own (no faults, no weaving)."""
    cal = scen.calibration
    (lat0, lon0, elev), (lat1, lon1, _) = scen.road.points[0], scen.road.points[1]
    heading = float(bearing_deg(lat0, lon0, lat1, lon1))
    length = sum(length for _, length, _ in cal.stretches)
    end = destination(lat0, lon0, heading, length)
    surfaces, s = [], 0.0
    for name, length_m, mu in cal.stretches:
        surfaces.append(Surface(name, s, s + length_m, mu, cal.transition_m))
        s += length_m
    road = Road(
        points=((lat0, lon0, elev), (float(end[0]), float(end[1]), elev)),
        roughness_gd0=scen.road.roughness_gd0,
        default_surface=cal.stretches[0][0],
        default_mu=cal.stretches[0][2],
        surfaces=tuple(surfaces),
    )
    return replace(
        scen,
        name=f"{scen.name}-calibration",
        description=f"calibration drive of {scen.name} over surveyed stretches",
        seed=scen.seed + 1_000_003,
        road=road,
        speed=Speed("constant", ((0.0, cal.speed_mps),)),
        weaves=_weave(cal, surfaces[-1]) if len(surfaces) > 1 else (),
        faults=Faults(),
        calibration=Calibration(enabled=False),
    )


def _weave(cal: Calibration, last: Surface) -> tuple[Weave, ...]:
    """Weaving inside the last stretch's labelled part: μ is steady, a_lat is not."""
    if cal.weave_amplitude_ms2 <= 0:
        return ()
    start, end = last.start_m + cal.transition_m + cal.margin_m, last.end_m - cal.margin_m
    if end - start < 2 * cal.weave_period_s * cal.speed_mps:
        return ()
    return (Weave(start, end, "distance", cal.weave_amplitude_ms2, cal.weave_period_s),)


def labels(result: SimResult, cal: Calibration) -> list[tuple[float, float, float]]:
    """``(t_start, t_end, mu)`` of the steady part of each surveyed stretch (UTC epoch s)."""
    truth = result.truth
    settle = cal.transition_m + 5 * result.scenario.truck.relaxation_length_m + cal.margin_m
    rows = []
    for i, st in enumerate(result.scenario.road.surfaces):
        a = st.start_m + (settle if i > 0 else cal.margin_m)
        b = st.end_m - cal.margin_m
        if b <= a:
            continue
        ta, tb = np.interp([a, b], truth.distance_m, truth.t)
        rows.append((round(float(ta), 3), round(float(tb), 3), st.mu))
    return rows


def simulate_calibration(scen: Scenario, out: Path | str | None = None) -> SimResult:
    """Simulate the calibration drive of ``scen``, with its labels (written with ``out``)."""
    result = simulate(calibration_scenario(scen))
    result.labels = labels(result, scen.calibration)
    if out is not None:
        write_result(result, Path(out))
    return result
