"""The randomized validation set: reproducible from its seed, inside the issue's ranges."""

from __future__ import annotations

import numpy as np

from frictionlab.sim.model import MPH
from frictionlab.sim.randomize import RANGES, apply_accel_bursts, random_run, with_bursts
from frictionlab.validation.randomized import evaluate, prepare, render, summarise


def test_a_run_is_a_function_of_seed_and_index() -> None:
    assert random_run(7, 3) == random_run(7, 3)
    assert random_run(7, 3).scenario.truck != random_run(7, 4).scenario.truck
    assert random_run(7, 3).scenario.truck != random_run(8, 3).scenario.truck


def test_drawn_values_stay_in_the_issue_ranges() -> None:
    for i in range(30):
        scen = random_run(11, i).scenario
        assert not scen.truck.validate()
        for st in scen.road.surfaces:
            lo, hi = {
                "hard_ice": RANGES["ice"],
                "packed_snow": RANGES["snow"],
                "slush": RANGES["slush"],
                "wet_asphalt": RANGES["wet"],
            }[st.name]
            assert lo <= st.mu <= hi
            assert 0.0 < st.transition_m <= RANGES["transition_m"][1]
        speeds = [v / MPH for _, v in scen.speed.knots]
        assert min(speeds) >= 20.0 and max(speeds) <= 55.0


def test_bursts_blank_the_accelerometer_only_inside_them() -> None:
    from edge_agent.runlog import SensorBlock

    t = 100.0 + np.arange(1000) / 250.0
    blk = SensorBlock(t, np.ones(1000), np.ones(1000), np.ones(1000), np.ones(1000))
    run = with_bursts(random_run(2, 0), [2.0], 4.0)
    from frictionlab.sim.randomize import AccelBurst

    apply_accel_bursts(blk, (AccelBurst(1.0, 1.5, ("acc_vert_ms2",)),))
    rel = t - t[0]
    inside = (rel >= 1.0) & (rel < 1.5)
    assert (
        np.isnan(blk.acc_vert_ms2[inside]).all() and not np.isnan(blk.acc_vert_ms2[~inside]).any()
    )
    assert not np.isnan(blk.force_lat_n).any() and not np.isnan(blk.acc_lat_ms2).any()
    assert isinstance(run.bursts, tuple)


def test_one_run_is_scored_end_to_end() -> None:
    prep = prepare(1, 0)
    sc = evaluate(prep)
    assert sc.onsets, "the run has low-friction patches"
    assert all(
        o.oracle_untreated_m <= o.untreated_m + 1e-6 or o.latency_s == 0.0 for o in sc.onsets
    )
    s = summarise([sc], 1, "test")
    assert s.onsets == len(sc.onsets) and s.runs == 1
    assert sum(s.km.values()) > 1.0
    text = render([s, s])
    assert "missed onsets" in text and text.count("| | test | test |") == 2
