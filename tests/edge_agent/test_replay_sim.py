"""``calibrate`` then ``replay`` on simulated runs, on trucks the estimator was not tuned on.

Each case is a short simulated road with one ice patch, driven by a truck whose sensors
are mounted differently (load-cell sign, offset, gain error, wrong static load in
meta.json, reversed lateral accelerometer, an accelerometer that sees less of the body
band, other resonances). Calibration comes from the simulator's labelled run of the same
truck, through the command line, as a user would do it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from edge_agent.cli import _register, app
from frictionlab.sim import scenario_from_toml, simulate, simulate_calibration
from frictionlab.sim.output import LABELS_FILE, TRUTH_FILE

_register()
runner = CliRunner()

ROAD = """
name = "short_ice"
seed = {seed}
[road]
start = [45.0, -93.0]
length_m = 260.0
roughness = "B"
[[surface]]
name = "hard_ice"
start_m = 140.0
length_m = 30.0
transition_m = 1.5
[speed]
mph = {mph}
[truck]
{truck}
"""

TRUCKS = {
    "sign+offset+gain+load": (
        "loadcell_sign = 1\nloadcell_offset_n = -45.0\nloadcell_gain_error = 0.05\n"
        "meta_load_error = 0.04"
    ),
    "reversed-lateral+resonances": (
        "accel_lat_sign = -1\nbody_freq_hz = 1.3\nwheel_mass_kg = 38.0\n"
        "arm_stiffness_n_per_m = 28000.0"
    ),
    "partial-coupling": "accel_body_coupling = 0.2\nloadcell_offset_n = 20.0",
}


@pytest.mark.parametrize("truck", list(TRUCKS))
def test_calibrated_replay_finds_the_ice_on_an_unseen_truck(tmp_path: Path, truck: str) -> None:
    scen = scenario_from_toml(ROAD.format(seed=5, mph=30, truck=TRUCKS[truck]))
    simulate(scen, tmp_path / "run")
    simulate_calibration(scen, tmp_path / "cal")
    cal = tmp_path / "CAL.json"
    res = runner.invoke(
        app,
        ["calibrate", str(tmp_path / "cal"), "--labels", str(tmp_path / "cal" / LABELS_FILE)]
        + ["--out", str(cal)],
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app,
        ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "out")]
        + ["--calibration", str(cal)],
    )
    assert res.exit_code == 0, res.output

    with (tmp_path / "run" / TRUTH_FILE).open() as f:
        truth = [(float(r["t"]), float(r["mu_true"])) for r in csv.DictReader(f)]
    tt = np.array([x for x, _ in truth])
    mu_true = np.array([m for _, m in truth])
    onset = tt[np.argmax(mu_true < 0.4)]
    with (tmp_path / "out" / "events.csv").open() as f:
        events = list(csv.DictReader(f))
    ons = [float(e["t"]) for e in events if e["event"] == "applicator_on"]
    assert len(ons) == 1, events  # the ice, and nothing else
    assert 0.0 <= ons[0] - onset < 0.25
    assert events[0]["lat"] != ""  # positioned from the simulated GPS
    with (tmp_path / "out" / "mu.csv").open() as f:
        rows = [(float(r["t"]), float(r["mu"])) for r in csv.DictReader(f)]
    t = np.array([x for x, _ in rows])
    mu = np.array([m for _, m in rows])
    dry = (t > tt[0] + 3.0) & (t < onset - 1.0)
    assert np.mean(np.abs(mu[dry] - 0.85)) < 0.05  # after calibration, on steady asphalt


def test_uncalibrated_replay_uses_meta_scaling_whatever_the_sign(tmp_path: Path) -> None:
    scen = scenario_from_toml(ROAD.format(seed=6, mph=25, truck="loadcell_sign = 1"))
    simulate(scen, tmp_path / "run")
    res = runner.invoke(app, ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    mu = np.loadtxt(tmp_path / "o" / "mu.csv", delimiter=",", skiprows=1, usecols=1)
    assert np.median(mu) == pytest.approx(0.85, abs=0.08)
    events = (tmp_path / "o" / "events.csv").read_text().splitlines()[1:]
    assert [e.split(",")[1] for e in events] == ["applicator_on", "applicator_off"]
