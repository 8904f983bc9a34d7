"""NMEA input on real receiver captures: every good fix taken, every bad sentence counted."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pynmea2
import pytest

from edge_agent.gps.nmea import KNOT_MPS, NmeaParser, NmeaStats, nmea_checksum, parse_nmea
from edge_agent.runlog import iter_fixes
from tests.edge_agent.conftest import NMEA_DATA


def _parse(name: str) -> tuple[list, NmeaStats]:
    return parse_nmea((NMEA_DATA / name).read_text(encoding="utf-8").splitlines())


def _check_accounting(stats: NmeaStats) -> None:
    """Each sentence tried lands in exactly one counter."""
    landed = (
        stats.used
        + stats.ignored
        + stats.bad_checksum
        + stats.malformed
        + stats.void
        + stats.no_fix
        + stats.bad_date
    )
    assert landed == stats.pieces
    assert stats.pieces >= stats.lines


def test_garmin_15x_proprietary_sentences_between_standard_ones() -> None:
    fixes, stats = _parse("gpsd-garmin15x.log")
    stamps = [f.time.strftime("%H%M%S") for f in fixes]
    assert stamps == ["113258", "113259", "113300", "113301", "113302", "113303", "113304"]
    first = fixes[0]
    assert first.time == dt.datetime(2022, 10, 18, 11, 32, 58, tzinfo=dt.UTC)
    assert first.lat == pytest.approx(32 + 38.9148 / 60)
    assert first.lon == pytest.approx(-(108 + 22.4466 / 60))
    assert first.speed_mps == pytest.approx(5.3 * KNOT_MPS)
    assert first.course_deg == pytest.approx(247.1)
    assert first.altitude_m == pytest.approx(1577.4)
    assert first.quality == 2 and first.num_sats == 8 and first.hdop == pytest.approx(1.1)
    assert stats.fixes == 7 and stats.used == 14
    assert stats.rejected() == 0
    assert stats.ignored == 43  # GSA, GSV, PGRME, PGRMV, PGRMT
    assert stats.comments == 9
    _check_accounting(stats)


def test_garmin_48_half_rate_and_a_truncated_checksum() -> None:
    fixes, stats = _parse("gpsd-garmin48.log")
    assert [f.time.strftime("%H%M%S") for f in fixes] == [
        "225308",
        "225310",
        "225312",
        "225314",
        "225316",
        "225318",
        "225334",
    ]
    assert fixes[0].time.date() == dt.date(2001, 6, 6)
    assert fixes[0].lat == pytest.approx(-(45 + 27.458 / 60))
    assert fixes[0].lon == pytest.approx(167 + 9.165 / 60)
    assert stats.bad_checksum == 1  # "$GPGSV,...,149,00*7"
    assert stats.rejected() == 1
    _check_accounting(stats)


def test_ublox_mixed_talkers_in_a_car() -> None:
    fixes, stats = _parse("gpsd-nl2008u.log")
    assert len(fixes) == 9 and stats.used == 18
    assert all(f.time.date() == dt.date(2015, 10, 10) for f in fixes)
    driving = [f for f in fixes if f.speed_mps and f.speed_mps > 0]
    assert [round(f.speed_mps / KNOT_MPS, 2) for f in driving] == [6.56, 8.44, 9.48, 9.26, 10.09]
    assert driving[0].course_deg == pytest.approx(175.87)
    assert stats.rejected() == 0
    _check_accounting(stats)


def test_cold_boot_after_week_rollover_void_garbage_spliced_and_bad_checksums() -> None:
    fixes, stats = _parse("gpsd-gp-320fw-2019-04-07-coldboot.log")
    # the only good fixes: a GGA before any RMC (dated by the first RMC) and one RMC+GGA pair
    assert [f.time for f in fixes] == [
        dt.datetime(2019, 4, 7, 0, 3, 43, 30000, tzinfo=dt.UTC),
        dt.datetime(2019, 4, 7, 0, 3, 45, 30000, tzinfo=dt.UTC),
    ]
    assert fixes[0].speed_mps is None and fixes[0].altitude_m == pytest.approx(460.0)
    assert fixes[1].speed_mps == pytest.approx(0.1 * KNOT_MPS)
    assert stats.used == 3
    assert stats.void == 15  # the void RMCs with 2006 and 1999 garbage dates among them
    assert stats.no_fix == 8  # GGA fix quality 0
    assert stats.spliced == 5
    assert stats.bad_checksum == 44
    assert stats.malformed == 2
    _check_accounting(stats)


@pytest.mark.parametrize("name", sorted(p.name for p in NMEA_DATA.glob("*.log")))
def test_every_capture_through_the_run_log_reader(name: str) -> None:
    parser = NmeaParser()
    fixes = list(iter_fixes(NMEA_DATA / name, parser))
    assert fixes == _parse(name)[0]
    assert parser.stats == _parse(name)[1]
    assert all(b.t > a.t for a, b in zip(fixes, fixes[1:], strict=False))


# -- synthetic cases ----------------------------------------------------------------------------
def _s(body: str) -> str:
    return f"${body}*{nmea_checksum(body):02X}"


RMC = _s("GPRMC,120000.00,A,4510.0000,N,09330.0000,W,20.0,90.0,150209,,,A")
GGA = _s("GPGGA,120000.00,4510.0000,N,09330.0000,W,1,09,0.9,280.0,M,-30.0,M,,")


def test_checksum_matches_pynmea2_rendering() -> None:
    msg = pynmea2.parse(RMC, check=True)
    assert str(msg) == RMC


def test_rmc_and_gga_pair_into_one_fix_as_soon_as_both_are_seen() -> None:
    p = NmeaParser()
    assert p.feed(RMC) == []
    (fix,) = p.feed(GGA)
    assert fix.time == dt.datetime(2009, 2, 15, 12, 0, tzinfo=dt.UTC)
    assert fix.lat == pytest.approx(45 + 10 / 60) and fix.lon == pytest.approx(-(93.5))
    assert fix.speed_mps == pytest.approx(20 * KNOT_MPS) and fix.altitude_m == 280.0
    assert p.flush() == []


def test_rmc_alone_completes_when_the_next_epoch_starts() -> None:
    p = NmeaParser()
    assert p.feed(RMC) == []
    nxt = _s("GPRMC,120001.00,A,4510.0000,N,09329.9000,W,20.0,90.0,150209,,,A")
    (fix,) = p.feed(nxt)
    assert fix.quality is None and fix.altitude_m is None
    (last,) = p.flush()
    assert last.t == fix.t + 1


@pytest.mark.parametrize(
    ("line", "counter"),
    [
        (RMC[:-2] + "00", "bad_checksum"),
        (RMC[:-3], "bad_checksum"),  # no checksum at all
        (RMC[:40], "bad_checksum"),  # truncated
        (_s("GPRMC,120000.00,V,,,,,,,150209,,,N"), "void"),
        (_s("GPGGA,120000.00,,,,,0,00,99.9,,M,,M,,"), "no_fix"),
        (_s("GPRMC,120000.00,A,4510.0000,N,09330.0000,W,20.0,90.0,220899,,,A"), "bad_date"),
        (_s("GPRMC,120000.00,A,4510.0000,N,09330.0000,W,20.0,90.0,321399,,,A"), "bad_date"),
        (_s("GPRMC,120000.00,A,4510.0000,N,09330.0000,W,20.0,90.0,,,,A"), "bad_date"),
        (_s("GPRMC,12xx00.00,A,4510.0000,N,09330.0000,W,20.0,90.0,150209,,,A"), "malformed"),
        (_s("GPRMC,120000.00,A,45x0.0000,N,09330.0000,W,20.0,90.0,150209,,,A"), "malformed"),
        (_s("GPRMC,120000.00,A,,N,,W,20.0,90.0,150209,,,A"), "malformed"),
        ("GPRMC,120000.00,A", "malformed"),
        (_s("GPVTG,90.0,T,,M,20.0,N,37.0,K,A"), "ignored"),
        (_s("PGRME,7.6,M,41.7,M,42.4,M"), "ignored"),
        (_s("GPXYZ,1,2,3"), "ignored"),
    ],
)
def test_bad_sentences_are_counted_never_fatal(line: str, counter: str) -> None:
    fixes, stats = parse_nmea([line])
    assert fixes == []
    assert getattr(stats, counter) == 1, stats
    _check_accounting(stats)


def test_spliced_line_keeps_its_intact_sentence() -> None:
    fixes, stats = parse_nmea([_s("GPGSA,A,3,,,,")[:-3] + RMC, GGA])
    assert len(fixes) == 1
    assert stats.spliced == 1 and stats.bad_checksum == 1 and stats.used == 2


def test_time_going_backwards_is_counted() -> None:
    later = [
        _s("GPRMC,120005.00,A,4510.0000,N,09330.0000,W,20.0,90.0,150209,,,A"),
        RMC,
    ]
    fixes, stats = parse_nmea(later)
    assert len(fixes) == 1 and stats.out_of_order == 1


def test_gga_near_midnight_takes_the_day_before_the_rmc() -> None:
    gga = _s("GPGGA,235959.50,4510.0000,N,09330.0000,W,1,09,0.9,280.0,M,-30.0,M,,")
    rmc = _s("GPRMC,000000.50,A,4510.0000,N,09330.0000,W,20.0,90.0,160209,,,A")
    fixes, _ = parse_nmea([gga, rmc])
    assert [f.time for f in fixes] == [
        dt.datetime(2009, 2, 15, 23, 59, 59, 500000, tzinfo=dt.UTC),
        dt.datetime(2009, 2, 16, 0, 0, 0, 500000, tzinfo=dt.UTC),
    ]


def test_gga_without_any_rmc_is_undated_unless_hinted() -> None:
    fixes, stats = parse_nmea([GGA])
    assert fixes == [] and stats.undated == 1
    fixes, stats = parse_nmea([GGA], date_hint=dt.date(2009, 2, 15))
    assert len(fixes) == 1 and fixes[0].time.date() == dt.date(2009, 2, 15)


def test_comments_and_blank_lines(tmp_path: Path) -> None:
    p = tmp_path / "gps.nmea"
    p.write_text("# a note\n\n" + RMC + "\r\n" + GGA + "\r\n")
    parser = NmeaParser()
    assert len(list(iter_fixes(p, parser))) == 1
    assert parser.stats.comments == 1 and parser.stats.lines == 2
