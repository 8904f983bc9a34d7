"""Sources: the sensor board and GPS through pseudo-terminals, FIFOs, run-log replay pacing."""

from __future__ import annotations

import math
import os
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from edge_agent.gps import NmeaParser
from edge_agent.gps.nmea import nmea_checksum
from edge_agent.runtime.sources import (
    FileGpsSource,
    ReplaySource,
    SerialGpsSource,
    SerialSensorSource,
    encode_sensor_line,
    parse_sensor_line,
)
from tests.edge_agent.test_runtime_data import RATE_HZ, T0, Drive, nmea_pair


@pytest.fixture()
def pty_pair() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


def test_sensor_line_round_trip_and_errors() -> None:
    line = encode_sensor_line(65535, -812.4, 0.31, math.nan, 0.0)
    parsed = parse_sensor_line(line)
    assert not isinstance(parsed, str)
    seq, values = parsed
    assert seq == 65535
    np.testing.assert_allclose(values[:2], [-812.4, 0.31])
    assert math.isnan(values[2])
    assert parse_sensor_line(line.replace("*", "*0")[:-3] + "00") == "bad checksum"
    assert parse_sensor_line("hello") == "not a $FWS line"
    assert "6 fields" in str(parse_sensor_line(f"$FWS,1,2*{nmea_checksum('FWS,1,2'):02X}"))


def test_sensor_board_over_a_pty(pty_pair: tuple[int, str]) -> None:
    master, name = pty_pair
    clock_t = [T0]
    source = SerialSensorSource(name, rate_hz=RATE_HZ, clock=lambda: clock_t[0])
    lines = [encode_sensor_line(k, -700.0 - k, 0.1, 0.0, 0.0) for k in range(65530, 65536)]
    lines += [encode_sensor_line(k, -700.0, 0.1, 0.0, 0.0) for k in range(0, 4)]  # wraps
    lines.insert(3, "$FWS,1,2,3,4,5*00\r\n")  # bad checksum
    del lines[7]  # seq 0 lost on the wire
    os.write(master, "".join(lines).encode())
    got = []
    for _ in range(50):
        got += source.read()
        if len(got) >= 9:
            break
    assert len(got) == 9
    t = np.array([s.t for s in got])
    steps = np.round(np.diff(t) * RATE_HZ).astype(int).tolist()
    assert steps == [1, 1, 1, 1, 1, 2, 1, 1]  # the counter's time base, the gap kept
    assert got[0].force_lat_n == -700.0 - 65530
    assert (source.stats.bad_checksum, source.stats.dropped) == (1, 1)
    source.close()


def test_a_late_burst_from_the_board_keeps_the_sample_times_one_period_apart(
    pty_pair: tuple[int, str],
) -> None:
    """A loaded machine reads 0.4 s of samples at once: the counter's times run ahead of
    the wall clock and the source re-anchors; the times must still advance by the sample
    period (the run log keeps milliseconds and needs them increasing)."""
    master, name = pty_pair
    source = SerialSensorSource(name, rate_hz=RATE_HZ, clock=lambda: T0)  # the clock stands
    os.write(
        master, "".join(encode_sensor_line(k, -700.0, 0.1, 0.0, 0.0) for k in range(100)).encode()
    )
    got: list = []
    for _ in range(200):
        got += source.read()
        if len(got) >= 100:
            break
    assert len(got) == 100
    t = np.array([s.t for s in got])
    assert np.diff(t).min() == pytest.approx(1.0 / RATE_HZ, abs=1e-6)  # float64 at 1.8e9 s
    assert (np.diff(np.round(t * 1000.0)) > 0).all()  # as sensors.csv writes them
    source.close()


def test_gps_over_a_pty_is_parsed_by_the_nmea_parser(pty_pair: tuple[int, str]) -> None:
    master, name = pty_pair
    gps = SerialGpsSource(name)
    sentences = nmea_pair(T0, 45.0, -93.2, 10.0, 0.0) + nmea_pair(T0 + 1, 45.0001, -93.2, 10.0, 0.0)
    os.write(master, ("\r\n".join(sentences) + "\r\n").encode())
    lines: list[str] = []
    deadline = time.monotonic() + 10.0  # a loaded machine may deliver the bytes late
    while len(lines) < 4 and time.monotonic() < deadline:
        lines += gps.read()
    assert lines == sentences
    parser = NmeaParser()
    fixes = [f for line in lines for f in parser.feed(line)] + parser.flush()
    assert [f.t for f in fixes] == [T0, T0 + 1]
    assert fixes[0].speed_mps is not None
    np.testing.assert_allclose(fixes[0].speed_mps, 10.0, rtol=1e-3)
    gps.close()


def test_gps_from_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "gps.fifo"
    os.mkfifo(fifo)
    gps = FileGpsSource(fifo)
    writer = os.open(fifo, os.O_WRONLY)
    assert gps.read() == []
    sentences = nmea_pair(T0, 45.0, -93.2, 10.0, 0.0)
    os.write(writer, (sentences[0] + "\n" + sentences[1][:20]).encode())
    assert gps.read() == sentences[:1]  # a half-written line waits
    os.write(writer, (sentences[1][20:] + "\n").encode())
    assert gps.read() == sentences[1:]
    os.close(writer)
    gps.close()
    with pytest.raises(OSError, match="GPS file"):
        FileGpsSource(tmp_path / "missing")


def test_a_replay_far_behind_its_clock_gives_samples_and_fixes_in_time_order(
    tmp_path: Path,
) -> None:
    """Accelerated replay on a loaded machine: however far the clock runs ahead, reading
    the GPS side then the samples, as the agent's loop does, never hands out a fix before
    the samples that precede it (a sample past the last fix read would go unlocated)."""
    run = Drive(duration_s=6.0).write_run(tmp_path / "run")
    now = [100.0]
    replay = ReplaySource(run, speed=50.0, clock=lambda: now[0])
    parser, fix_t, early, late = NmeaParser(), -math.inf, 0, 0
    samples = 0
    while not replay.finished:
        now[0] += 1.0  # 50 s of data per loop: all of it is due at once
        for line in replay.gps.read():
            fix_t = max([fix_t] + [f.t for f in parser.feed(line)])
        batch = replay.read()
        samples += len(batch)
        early += sum(1 for x in batch if x.t < fix_t)
        late += sum(1 for x in batch if x.t >= fix_t + 1.0 + 1e-6)
    assert samples == 6 * 250
    assert early == 0  # no fix handed out before the samples that precede it
    assert late == 0  # and every sample had the fix of its own second


def test_the_agent_reads_a_replays_gps_in_its_sensor_loop(tmp_path: Path) -> None:
    replay = ReplaySource(Drive(duration_s=1.0).write_run(tmp_path / "run"))
    assert replay.gps.paced_by_sensor_loop


def test_replay_is_paced_by_the_clock(tmp_path: Path) -> None:
    run = Drive(duration_s=3.0).write_run(tmp_path / "run")
    now = [100.0]
    replay = ReplaySource(run, speed=1.0, clock=lambda: now[0])
    first = replay.read()
    assert len(first) == 1 and first[0].t == pytest.approx(T0)
    assert [ln[:6] for ln in replay.gps.read()] == ["$GPRMC", "$GPGGA"]
    now[0] += 1.0
    assert len(replay.read()) == 250
    assert len(replay.gps.read()) == 2
    now[0] += 0.5
    assert len(replay.read()) == 125 and replay.gps.read() == []
    now[0] += 10.0  # far behind the clock: the samples wait for the GPS side to be read
    assert len(replay.read()) == 125
    assert len(replay.gps.read()) == 2
    assert len(replay.read()) == 750 - 501
    replay.gps.read()
    assert replay.finished
    fast = ReplaySource(run, speed=10.0, clock=lambda: now[0])
    fast.read()
    now[0] += 0.1
    assert len(fast.read()) == 250
