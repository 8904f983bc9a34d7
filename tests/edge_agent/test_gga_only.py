"""GGA-only logs: fixes dated from the run's own clock, rolling over at midnight UTC."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from edge_agent.gps.nmea import NmeaParser, nmea_checksum, parse_nmea
from edge_agent.runlog import iter_fixes, open_run
from frictionlab.replay import replay_run
from frictionlab.sim import simulate
from tests.edge_agent.conftest import NMEA_DATA, make_scenario

MIDNIGHT = dt.datetime(2019, 4, 8, tzinfo=dt.UTC).timestamp()
MIDNIGHT_2009 = dt.datetime(2009, 2, 16, tzinfo=dt.UTC).timestamp()


def _restamp(sentence: str, tod_s: float) -> str:
    """The GGA with its time of day replaced by ``tod_s`` seconds after 00:00 (mod 1 day)."""
    body = sentence.strip().lstrip("$").split("*")[0].split(",")
    tod = tod_s % 86_400
    h, rem = divmod(tod, 3600)
    m, s = divmod(rem, 60)
    body[1] = f"{int(h):02d}{int(m):02d}{s:06.3f}"
    text = ",".join(body)
    return f"${text}*{nmea_checksum(text):02X}"


def _real_gga_across_midnight(name: str, first_tod_s: float) -> list[str]:
    """The capture's valid GGA sentences only (void ones kept: they must be counted), at
    one-second steps from ``first_tod_s``: a GGA-only receiver log crossing 00:00 UTC."""
    lines = (NMEA_DATA / name).read_text(encoding="utf-8").splitlines()
    ggas = [ln for ln in lines if ln[3:6] == "GGA" and ln.startswith("$")]
    return [_restamp(g, first_tod_s + k) for k, g in enumerate(ggas)]


def test_real_gga_only_capture_crosses_midnight_with_the_run_clock() -> None:
    lines = _real_gga_across_midnight("gpsd-nl2008u.log", 86_400 - 4)
    fixes, stats = parse_nmea(lines, time_hint=MIDNIGHT - 10.0)
    assert stats.undated == 0 and stats.out_of_order == 0
    assert len(fixes) == len(lines) == 9
    np.testing.assert_allclose([f.t - MIDNIGHT for f in fixes], np.arange(-4, 5), atol=1e-6)
    assert fixes[0].time.date() == dt.date(2019, 4, 7)
    assert fixes[-1].time.date() == dt.date(2019, 4, 8)
    assert fixes[0].lat == pytest.approx(48 + 13.0535 / 60)
    assert fixes[0].altitude_m == pytest.approx(765.8)


def test_real_cold_boot_gga_only_counts_its_no_fix_sentences() -> None:
    lines = _real_gga_across_midnight("gpsd-gp-320fw-2019-04-07-coldboot.log", 86_400 - 7)
    fixes, stats = parse_nmea(lines, time_hint=MIDNIGHT)
    assert stats.fixes + stats.no_fix + stats.malformed + stats.bad_checksum == len(lines)
    assert stats.undated == 0 and stats.out_of_order == 0
    assert all(b.t > a.t for a, b in zip(fixes, fixes[1:], strict=False))


GGA = "$GPGGA,000000.00,4510.0000,N,09330.0000,W,1,09,0.9,280.0,M,-30.0,M,,*00"


def _gga(tod_s: float) -> str:
    return _restamp(GGA, tod_s)


def test_date_hint_rolls_over_at_midnight() -> None:
    """500 fixes at 1 Hz from 23:55:40: the old date_hint path dropped the 260 after 00:00."""
    lines = [_gga(86_400 - 240 + k) for k in range(500)]
    fixes, stats = parse_nmea(lines, date_hint=dt.date(2009, 2, 15))
    assert stats.out_of_order == 0 and stats.fixes == 500
    assert fixes[239].time == dt.datetime(2009, 2, 15, 23, 59, 59, tzinfo=dt.UTC)
    assert fixes[240].time == dt.datetime(2009, 2, 16, 0, 0, 0, tzinfo=dt.UTC)


def test_time_hint_picks_the_nearest_day_either_side() -> None:
    # the truck's clock says 00:00:05 on the 16th, the receiver 23:59:58: the 15th
    stamp = dt.datetime(2009, 2, 16, 0, 0, 5, tzinfo=dt.UTC).timestamp()
    fixes, _ = parse_nmea([_gga(86_398)], time_hint=stamp)
    assert fixes[0].time == dt.datetime(2009, 2, 15, 23, 59, 58, tzinfo=dt.UTC)
    parser = NmeaParser(time_hint=stamp - 10.0)
    assert [f.time.day for f in parser.parse_lines([_gga(3)])] == [16]


def test_gga_only_run_replays_with_positions_across_midnight(tmp_path: Path) -> None:
    scen = make_scenario(length_m=600, mph=30, start_time="2009-02-15T23:59:40Z")
    simulate(scen, tmp_path / "run")
    gps = tmp_path / "run" / "gps.nmea"
    both = gps.read_text(encoding="ascii").splitlines()
    gps.write_text("\n".join(ln for ln in both if ln[3:6] == "GGA") + "\n", encoding="ascii")
    run = open_run(tmp_path / "run")
    parser = NmeaParser(time_hint=run.clock_hint())
    fixes = list(iter_fixes(run.gps_path, parser))
    assert parser.stats.undated == 0 and parser.stats.out_of_order == 0
    assert fixes[0].t < MIDNIGHT_2009 < fixes[-1].t
    assert len(fixes) == len(list(run.fixes())) >= 40

    summary = replay_run(tmp_path / "run", tmp_path / "out")
    assert summary.fixes == len(fixes)
    rows = (tmp_path / "out" / "mu.csv").read_text().splitlines()[1:]
    cells = [r.split(",") for r in rows]
    after_first_fix = [c for c in cells if float(c[0]) >= fixes[0].t]
    assert len(after_first_fix) > 1000
    assert all(c[2] and c[3] for c in after_first_fix)
    past_midnight = [c for c in after_first_fix if float(c[0]) > MIDNIGHT_2009 + 1]
    assert len(past_midnight) > 500
    lat = np.array([float(c[2]) for c in past_midnight])
    assert np.all(np.abs(lat - fixes[-1].lat) < 0.01)


def test_gga_only_fixes_get_speed_and_course_from_the_fix_before() -> None:
    """20 m/s due east, GGA only: the dead reckoner moves the wheel on between fixes (it
    held it before, up to 20 m behind), and a stop gives no course."""
    from edge_agent.gps import DeadReckoner, FixTrack
    from edge_agent.gps.geo import distance_m
    from edge_agent.gps.nmea import Fix

    lon_per_m = 1.0 / (111_320.0 * np.cos(np.radians(45.0)))
    fixes = [Fix(t=100.0 + k, lat=45.0, lon=-93.0 + 20.0 * k * lon_per_m) for k in range(5)]
    dr = DeadReckoner()
    for f in fixes:
        dr.update(f)
    assert dr.last_fix is not None
    assert dr.last_fix.speed_mps == pytest.approx(20.0, rel=0.01)
    assert dr.last_fix.course_deg == pytest.approx(90.0, abs=0.1)
    p = dr.at(104.5)
    assert p is not None
    ahead = float(distance_m(45.0, fixes[-1].lon, p.lat, p.lon))
    assert ahead == pytest.approx(10.0, rel=0.02)
    track = FixTrack(fixes)
    q = track.at(105.5)  # past the last fix: extrapolated along the derived course
    assert q is not None and q.lon > fixes[-1].lon
    standing = [Fix(t=200.0 + k, lat=45.0 + 1e-6 * (k % 2), lon=-93.0) for k in range(3)]
    still = FixTrack(standing).fixes[-1]
    assert still.course_deg is None and still.speed_mps is not None and still.speed_mps < 0.2


def test_a_live_parser_dates_gga_only_fixes_from_the_device_clock() -> None:
    """The agent has no run log to read a clock from: it hands the parser the sensor
    samples' device time, and GGA-only fixes get dates across midnight."""
    parser = NmeaParser()
    assert parser.feed(_restamp(GGA, 86_397)) == []  # no date yet: held, not dropped
    parser.hint_time(MIDNIGHT - 2.0)
    parser.hint_time(MIDNIGHT + 3600.0)  # only the first hint counts
    fixes = [f for k in range(1, 6) for f in parser.feed(_restamp(GGA, 86_397 + k))]
    fixes += parser.flush()
    assert parser.stats.undated == 0 and parser.stats.out_of_order == 0
    np.testing.assert_allclose([f.t - MIDNIGHT for f in fixes], [-3, -2, -1, 0, 1, 2], atol=1e-6)
