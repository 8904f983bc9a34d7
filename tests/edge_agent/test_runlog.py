"""Run-log reader and writer: round trip, streaming, torn tail, and every error named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from domain.vocabulary import ApplicatorKind
from edge_agent.runlog import (
    SENSOR_COLUMNS,
    RunLogError,
    RunMeta,
    SensorBlock,
    SensorReader,
    open_run,
    read_meta,
    read_sensors,
    write_meta,
    write_sensors,
)
from edge_agent.runlog.meta import REQUIRED_KEYS
from tests.edge_agent.conftest import T0, make_meta, synthetic_block, write_run

HEADER = ",".join(SENSOR_COLUMNS)


def _write(path: Path, text: str) -> Path:
    path.write_bytes(text.encode())
    return path


def _rows(n: int, t0: float = T0) -> str:
    return "".join(f"{t0 + k * 0.004:.3f},-800.{k % 10},0.1,0.0,0.0\n" for k in range(n))


# -- round trip ------------------------------------------------------------------------------
def test_round_trip_of_a_whole_run(tmp_path: Path) -> None:
    block = synthetic_block(2000)
    sentences = ["$GPRMC,100000.00,A,4510.0000,N,09330.0000,W,10.0,90.0,131225,,,A*7E"]
    meta = make_meta(extra={"firmware": "1.2"})
    run = open_run(write_run(tmp_path / "run", block, sentences, meta))

    assert run.meta == meta
    got = SensorBlock.concat(list(run.sensor_blocks()))
    np.testing.assert_allclose(got.columns(), block.columns(), rtol=0, atol=1e-9)
    assert (tmp_path / "run" / "gps.nmea").read_text().splitlines() == sentences


def test_meta_round_trip_keeps_unknown_keys(tmp_path: Path) -> None:
    data = {
        "format": "friction-log/1",
        "truck_id": "plow-17",
        "sample_rate_hz": 250,
        "wheel_to_applicator_m": 6.0,
        "vertical_load_n": 900.0,
        "slip_angle_deg": 6.0,
        "applicator": {"kind": "zero_velocity", "delay_s": 0.25, "model": "Z-9"},
        "driver_note": {"nested": [1, 2]},
    }
    p = tmp_path / "meta.json"
    p.write_text(json.dumps(data))
    meta = read_meta(p)
    assert meta.applicator.kind is ApplicatorKind.ZERO_VELOCITY
    assert meta.extra == {"driver_note": {"nested": [1, 2]}}
    assert meta.applicator.extra == {"model": "Z-9"}
    write_meta(tmp_path / "again.json", meta)
    assert json.loads((tmp_path / "again.json").read_text()) == data


def test_nan_and_empty_cells_are_missing_readings(tmp_path: Path) -> None:
    p = _write(
        tmp_path / "sensors.csv",
        f"{HEADER}\n{T0:.3f},-800,,0.1,nan\n{T0 + 0.004:.3f},NaN,0.2,,0.0\n",
    )
    b = read_sensors(p)
    assert np.isnan(b.acc_vert_ms2[0]) and np.isnan(b.acc_long_ms2[0])
    assert np.isnan(b.force_lat_n[1]) and np.isnan(b.acc_lat_ms2[1])
    assert b.force_lat_n[0] == -800.0


def test_columns_in_any_order_and_extra_columns_ignored(tmp_path: Path) -> None:
    p = _write(
        tmp_path / "sensors.csv",
        "acc_long_ms2,t,temp_c,acc_lat_ms2,acc_vert_ms2,force_lat_n\n"
        f"0.5,{T0:.3f},-12,0.4,0.3,-801.0\n",
    )
    (s,) = SensorReader(p).samples()
    assert s == (T0, -801.0, 0.3, 0.4, 0.5)


def test_gaps_in_time_are_kept_not_filled(tmp_path: Path) -> None:
    block = synthetic_block(100)
    keep = np.ones(100, dtype=bool)
    keep[40:45] = False
    gappy = SensorBlock.from_columns(block.columns()[keep])
    p = tmp_path / "sensors.csv"
    write_sensors(p, gappy)
    got = read_sensors(p)
    assert len(got) == 95
    assert np.max(np.diff(got.t)) == pytest.approx(6 * 0.004, abs=1e-6)


# -- streaming -------------------------------------------------------------------------------
def test_reading_streams_in_blocks_that_equal_the_whole(tmp_path: Path) -> None:
    block = synthetic_block(20_000)
    p = tmp_path / "sensors.csv"
    write_sensors(p, block)
    reader = SensorReader(p, block_bytes=50_000)
    blocks = list(reader.blocks())
    assert len(blocks) > 10
    assert blocks[1].first_line == 2 + len(blocks[0])
    np.testing.assert_array_equal(SensorBlock.concat(blocks).columns(), read_sensors(p).columns())
    assert reader.rows == 20_000


def test_blocks_come_before_a_later_error_is_found(tmp_path: Path) -> None:
    """Streaming: a bad line near the end does not stop the early blocks being delivered."""
    p = _write(tmp_path / "sensors.csv", HEADER + "\n" + _rows(5000) + "oops,1,2,3,4\n")
    gen = SensorReader(p, block_bytes=10_000).blocks()
    first = next(gen)
    assert len(first) > 0
    with pytest.raises(RunLogError, match=r"sensors.csv:5002: column 't': 'oops'"):
        for _ in gen:
            pass


def test_samples_one_by_one(tmp_path: Path) -> None:
    run = open_run(write_run(tmp_path / "run", synthetic_block(10)))
    samples = list(run.samples())
    assert len(samples) == 10
    assert samples[3].t == pytest.approx(T0 + 0.012)


@pytest.mark.parametrize("tail", ["1765620000.400,-80", "1765620000.4", "1765620000.400,-800,x"])
def test_torn_last_line_is_dropped(tmp_path: Path, tail: str) -> None:
    p = _write(tmp_path / "sensors.csv", HEADER + "\n" + _rows(100) + tail)
    reader = SensorReader(p)
    b = reader.read_all()
    assert len(b) == 100
    assert reader.torn_line == 102


def test_complete_last_line_without_newline_is_kept(tmp_path: Path) -> None:
    p = _write(tmp_path / "sensors.csv", HEADER + "\n" + _rows(3).rstrip("\n"))
    reader = SensorReader(p)
    assert len(reader.read_all()) == 3
    assert reader.torn_line is None


def test_crlf_line_ends(tmp_path: Path) -> None:
    p = _write(tmp_path / "sensors.csv", (HEADER + "\n" + _rows(5)).replace("\n", "\r\n"))
    assert len(read_sensors(p)) == 5


@pytest.mark.slow
def test_a_long_run_streams_in_blocks(tmp_path: Path) -> None:
    """Streaming: the rows come in bounded blocks (read speed is in bench/runlog)."""
    n = 300_000
    t = T0 + np.arange(n) * 0.004
    rng = np.random.default_rng(1)
    data = np.column_stack([t, -800 + rng.standard_normal((n, 4))])
    p = tmp_path / "sensors.csv"
    np.savetxt(p, data, fmt="%.3f,%.2f,%.4f,%.4f,%.4f", header=HEADER, comments="")
    sizes = [len(b) for b in SensorReader(p).blocks()]
    assert sum(sizes) == n
    assert len(sizes) > 1 and max(sizes) < n


# -- errors: every one names the file, the line where there is one, and what is wrong ------
@pytest.mark.parametrize("key", REQUIRED_KEYS)
def test_missing_meta_key_is_named(tmp_path: Path, key: str) -> None:
    data = make_meta().to_dict()
    del data[key]
    p = tmp_path / "meta.json"
    p.write_text(json.dumps(data))
    with pytest.raises(RunLogError, match=rf"meta.json: missing required key '{key}'"):
        read_meta(p)


@pytest.mark.parametrize("key", ["kind", "delay_s"])
def test_missing_applicator_key_is_named(tmp_path: Path, key: str) -> None:
    data = make_meta().to_dict()
    del data["applicator"][key]
    p = tmp_path / "meta.json"
    p.write_text(json.dumps(data))
    with pytest.raises(RunLogError, match=rf"missing required key 'applicator.{key}'"):
        read_meta(p)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("format", "friction-log/2", "'format' is 'friction-log/2', expected 'friction-log/1'"),
        ("vertical_load_n", "900", "'vertical_load_n' must be a finite number, got '900'"),
        ("vertical_load_n", 0, "'vertical_load_n' must be > 0"),
        ("sample_rate_hz", True, "'sample_rate_hz' must be a finite number"),
        ("wheel_to_applicator_m", -1, "'wheel_to_applicator_m' must be >= 0"),
        ("truck_id", "", "'truck_id' must be a non-empty string"),
        ("applicator", {"kind": "rocket", "delay_s": 1}, "'applicator.kind' is 'rocket'"),
        ("applicator", "fast", "'applicator' must be an object"),
    ],
)
def test_bad_meta_values_are_named(tmp_path: Path, key: str, value: object, message: str) -> None:
    data = make_meta().to_dict()
    data[key] = value
    p = tmp_path / "meta.json"
    p.write_text(json.dumps(data))
    with pytest.raises(RunLogError) as err:
        read_meta(p)
    assert message in str(err.value)
    assert str(err.value).startswith(str(p))


def test_meta_json_syntax_error_names_the_line(tmp_path: Path) -> None:
    p = tmp_path / "meta.json"
    p.write_text('{\n  "format": "friction-log/1",\n  "truck_id": plow\n}\n')
    with pytest.raises(RunLogError, match=r"meta.json:3: invalid JSON"):
        read_meta(p)


def test_meta_not_an_object(tmp_path: Path) -> None:
    p = tmp_path / "meta.json"
    p.write_text("[1, 2]")
    with pytest.raises(RunLogError, match="expected a JSON object"):
        read_meta(p)


@pytest.mark.parametrize("column", SENSOR_COLUMNS)
def test_missing_column_is_named(tmp_path: Path, column: str) -> None:
    header = ",".join(c for c in SENSOR_COLUMNS if c != column)
    p = _write(tmp_path / "sensors.csv", header + "\n1,2,3,4\n")
    with pytest.raises(RunLogError, match=rf"sensors.csv:1: missing required column '{column}'"):
        SensorReader(p)


def test_duplicate_column(tmp_path: Path) -> None:
    p = _write(tmp_path / "sensors.csv", HEADER + ",t\n")
    with pytest.raises(RunLogError, match="column 't' appears more than once"):
        SensorReader(p)


def test_empty_sensors_file(tmp_path: Path) -> None:
    p = _write(tmp_path / "sensors.csv", "")
    with pytest.raises(RunLogError, match="empty file"):
        SensorReader(p)


@pytest.mark.parametrize(
    ("bad_row", "message"),
    [
        ("1765620000.400,-800,0.1,0.0", "expected 5 fields, found 4"),
        ("1765620000.400,-800,0.1,0.0,0.0,9", "expected 5 fields, found 6"),
        ("1765620000.400,-800,abc,0.0,0.0", "column 'acc_vert_ms2': 'abc' is not a number"),
        ("1765620000.400,inf,0.1,0.0,0.0", "column 'force_lat_n': 'inf' is not a finite number"),
        (",-800,0.1,0.0,0.0", "column 't' is empty"),
        ("1765620000.100,-800,0.1,0.0,0.0", "is not after the previous sample's"),
        ("1765620000.396,-800,0.1,0.0,0.0", "is not after the previous sample's"),
    ],
)
def test_bad_row_names_file_line_and_reason(tmp_path: Path, bad_row: str, message: str) -> None:
    p = _write(
        tmp_path / "sensors.csv", HEADER + "\n" + _rows(100) + bad_row + "\n" + _rows(1, T0 + 1)
    )
    with pytest.raises(RunLogError) as err:
        read_sensors(p)
    assert err.value.line == 102
    assert err.value.path == p
    assert message in str(err.value)
    assert str(err.value).startswith(f"{p}:102: ")


def test_time_order_is_checked_across_blocks(tmp_path: Path) -> None:
    text = HEADER + "\n" + _rows(3000) + _rows(10)  # the second run restarts at T0
    p = _write(tmp_path / "sensors.csv", text)
    with pytest.raises(RunLogError, match=r"sensors.csv:3002: time"):
        list(SensorReader(p, block_bytes=5000).blocks())


def test_missing_run_directory(tmp_path: Path) -> None:
    with pytest.raises(RunLogError, match="run directory does not exist"):
        open_run(tmp_path / "nope")


def test_run_path_is_a_file(tmp_path: Path) -> None:
    p = _write(tmp_path / "file", "x")
    with pytest.raises(RunLogError, match="not a directory"):
        open_run(p)


@pytest.mark.parametrize("name", ["meta.json", "sensors.csv", "gps.nmea"])
def test_missing_file_in_run_is_named(tmp_path: Path, name: str) -> None:
    run = write_run(tmp_path / "run")
    (run / name).unlink()
    with pytest.raises(RunLogError, match=rf"{name}: file not found"):
        open_run(run)


def test_meta_dataclass_is_the_documented_example() -> None:
    m = make_meta()
    assert isinstance(m, RunMeta)
    assert m.to_dict() == {
        "format": "friction-log/1",
        "truck_id": "plow-17",
        "sample_rate_hz": 250.0,
        "wheel_to_applicator_m": 6.0,
        "vertical_load_n": 900.0,
        "slip_angle_deg": 6.0,
        "applicator": {"kind": "zero_velocity", "delay_s": 0.25},
    }
