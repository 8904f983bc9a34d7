"""What the simulator writes: a valid run log, aligned GPS, truth, labels, faults."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from edge_agent.gps import FixTrack, NmeaParser
from edge_agent.gps.geo import distance_m
from edge_agent.runlog import open_run
from frictionlab.sim import read_truth, simulate, simulate_calibration
from frictionlab.sim.output import TRUTH_COLUMNS
from tests.edge_agent.conftest import make_scenario


def test_run_log_reads_back_with_gps_aligned_to_the_samples(tmp_path: Path) -> None:
    scen = make_scenario(length_m=600, mph=30, start_time="2009-02-10T15:00:00.5Z")
    result = simulate(scen, tmp_path / "run")
    run = open_run(tmp_path / "run")
    assert run.meta == result.meta
    block = run.sensors().read_all()
    np.testing.assert_allclose(block.columns(), result.sensors.columns(), atol=6e-3)
    parser = NmeaParser()
    fixes = list(run.fixes(parser))
    assert parser.stats.rejected() == 0 and parser.stats.bad_checksum == 0
    # fixes on whole UTC seconds inside the run; sensor times share the RMC clock
    t0 = dt.datetime(2009, 2, 10, 15, 0, 0, 500000, tzinfo=dt.UTC).timestamp()
    assert block.t[0] == pytest.approx(t0)
    assert fixes[0].t == pytest.approx(t0 + 0.5) and all(f.t == int(f.t) for f in fixes)
    assert len(fixes) == int(block.t[-1] - fixes[0].t) + 1
    np.testing.assert_allclose(np.diff(block.t), 0.004, atol=1e-6)
    assert fixes[5].speed_mps == pytest.approx(30 * 0.44704, abs=0.2)
    assert fixes[5].course_deg == pytest.approx(95.0, abs=1.0)


def test_gps_error_is_metres_and_wanders_slowly() -> None:
    scen = make_scenario(length_m=5000, mph=45, truck={"gps_error_m": 3.0})
    r = simulate(scen)
    fixes = list(NmeaParser().parse_lines(r.sentences))
    ft = np.array([f.t for f in fixes])
    lat = np.interp(ft, r.truth.t, r.truth.lat)
    lon = np.interp(ft, r.truth.t, r.truth.lon)
    err = distance_m(lat, lon, [f.lat for f in fixes], [f.lon for f in fixes])
    assert 1.0 < float(np.sqrt(np.mean(err**2))) < 10.0
    steps = np.abs(np.diff(err))
    assert float(np.median(steps)) < 0.5  # fix to fix it moves by decimetres, not metres
    alt = np.array([f.altitude_m for f in fixes])
    assert abs(float(np.mean(alt)) - (283.0)) < 10  # road at 280 m + antenna 3 m


def test_truth_file_has_every_scheduled_sample(tmp_path: Path) -> None:
    faults = {"drop_rate": 0.01, "drop_burst_max": 5}
    r = simulate(make_scenario(faults=faults), tmp_path / "run")
    lines = (tmp_path / "run" / "truth.csv").read_text().splitlines()
    assert lines[0].split(",") == list(TRUTH_COLUMNS)
    assert len(lines) - 1 == r.truth.t.size
    assert r.truth.recorded.sum() == len(r.sensors) < r.truth.t.size
    assert r.truth_path == tmp_path / "run" / "truth.csv"
    back = read_truth(r.truth_path)
    np.testing.assert_allclose(back.t, r.truth.t, atol=1e-3)
    np.testing.assert_allclose(back.mu_true, r.truth.mu_true, atol=1e-4)
    np.testing.assert_allclose(back.lat, r.truth.lat, atol=1e-7)
    assert back.surface == r.truth.surface
    np.testing.assert_array_equal(back.recorded, r.truth.recorded)


def test_faults_gaps_nan_and_stuck_accelerometer() -> None:
    faults = {"drop_rate": 0.003, "drop_burst_max": 8, "nan_rate": 0.002, "accel_stuck_at_s": 10}
    r = simulate(make_scenario(length_m=500, faults=faults))
    s = r.sensors
    gaps = np.diff(s.t)
    assert (gaps > 0.0045).sum() > 5 and gaps.max() <= 0.004 * 9 + 1e-6
    nan_share = np.isnan(s.force_lat_n).mean()
    assert 0.0005 < nan_share < 0.005
    assert not np.isnan(s.t).any()
    after = s.t - s.t[0] >= 10.0
    stuck = s.acc_vert_ms2[after]
    stuck = stuck[~np.isnan(stuck)]
    assert np.ptp(stuck) < 0.5  # only the sensor's own noise
    assert np.ptp(s.acc_vert_ms2[~after][~np.isnan(s.acc_vert_ms2[~after])]) > 2.0


def test_dead_accelerometer_reads_zero() -> None:
    r = simulate(make_scenario(length_m=300, faults={"accel_dead_at_s": 5}))
    dead = r.sensors.acc_vert_ms2[r.sensors.t - r.sensors.t[0] >= 5.0]
    assert dead.size > 1000 and np.all(dead == 0.0)
    assert np.all(r.sensors.acc_lat_ms2 != 0.0)  # the other axes live on


def test_gps_outage_gives_void_sentences() -> None:
    r = simulate(make_scenario(length_m=500, faults={"gps_outages": [[5, 12]]}))
    parser = NmeaParser()
    fixes = list(parser.parse_lines(r.sentences))
    assert parser.stats.void == 7 and parser.stats.no_fix == 7
    rel = np.array([f.t for f in fixes]) - r.truth.t[0]
    assert not ((rel >= 5) & (rel < 12)).any()
    track = FixTrack(fixes)
    assert track.at(r.truth.t[0] + 9.0) is None


def test_calibration_run_labels_steady_stretches(tmp_path: Path) -> None:
    scen = make_scenario(length_m=300)
    cal = simulate_calibration(scen, tmp_path / "cal")
    assert cal.labels_path is not None and cal.labels_path.is_file()
    rows = cal.labels_path.read_text().splitlines()
    assert rows[0] == "t_start,t_end,mu"
    assert [float(r.split(",")[2]) for r in rows[1:]] == [0.85, 0.15, 0.85]
    tr = cal.truth
    for ta, tb, mu in cal.labels:
        inside = (tr.t >= ta) & (tr.t <= tb)
        np.testing.assert_allclose(tr.mu_true[inside], mu)  # every labelled sample is steady
        assert tb - ta > 3.0
    assert cal.meta.truck_id == scen.truck.truck_id
    open_run(tmp_path / "cal")
    # the last stretch is driven weaving, so the lateral share can be fitted
    last = (tr.t >= cal.labels[-1][0]) & (tr.t <= cal.labels[-1][1])
    assert np.abs(tr.a_lat_ms2[last]).max() == pytest.approx(1.5, abs=0.05)
    assert np.abs(tr.a_lat_ms2[tr.t < cal.labels[1][1]]).max() < 1e-6


def test_a_result_kept_in_memory_has_no_run_dir() -> None:
    r = simulate(make_scenario(length_m=100))
    with pytest.raises(RuntimeError, match="not written"):
        _ = r.run_dir
    assert r.labels == []
