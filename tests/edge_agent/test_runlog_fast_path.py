"""The sensors.csv reader's fast path (plain decimals) against its careful line-by-line path.

The fast path must give the very same bits as ``float()`` on each cell, and hand anything
it does not take whole to the careful path, so that a malformed line is still named.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest

from edge_agent.runlog import SENSOR_COLUMNS, RunLogError, SensorBlock, SensorReader
from edge_agent.runlog.decimals import parse_plain_decimals
from edge_agent.runlog.sensors import ROW_FORMAT
from frictionlab.sim import simulate
from tests.edge_agent.conftest import T0, make_scenario

HEADER = ",".join(SENSOR_COLUMNS) + "\n"


def _careful(reader: SensorReader, chunk: bytes) -> SensorBlock:
    """The line-by-line parser alone, on whole lines."""
    return reader._parse_slow(io.BytesIO(chunk).readlines(), 2, -math.inf)


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def _reader(tmp_path: Path, body: bytes) -> SensorReader:
    p = tmp_path / "sensors.csv"
    p.write_bytes(HEADER.encode() + body)
    return SensorReader(p)


def test_a_simulated_run_reads_the_same_bits_both_ways(tmp_path: Path) -> None:
    """A real recording: the simulator's writer, with NaN cells and dropped samples."""
    scen = make_scenario(length_m=400.0, faults={"nan_rate": 0.01, "drop_rate": 0.01})
    simulate(scen, tmp_path / "run")
    path = tmp_path / "run" / "sensors.csv"
    body = path.read_bytes().split(b"\n", 1)[1]
    assert b"nan" in body
    reader = SensorReader(path)
    fast = parse_plain_decimals(body, len(SENSOR_COLUMNS))
    assert fast is not None, "the recorder's own text must take the fast path"
    careful = _careful(reader, body)
    assert _bits(fast) == _bits(careful.columns())
    assert _bits(reader.read_all().columns()) == _bits(careful.columns())


def test_random_decimals_give_the_bits_of_float(tmp_path: Path) -> None:
    """Every sign, size and number of decimals the recorder can print, -0.0 and nan too."""
    rng = np.random.default_rng(5)
    n = 20_000
    cols = [T0 + np.cumsum(rng.uniform(0.001, 0.01, n))]
    for scale in (1e3, 1.0, 1e-3, 1e6):
        v = rng.standard_normal(n) * scale
        v[rng.random(n) < 0.02] = -0.0
        v[rng.random(n) < 0.02] = np.nan
        cols.append(v)
    fmt = "%.3f,%.2f,%.4f,%.7f,%.0f\n"
    body = "".join(fmt % row for row in zip(*cols, strict=True)).encode()
    assert b"-0.0000" in body and b",nan," in body
    fast = parse_plain_decimals(body, 5)
    assert fast is not None
    cells = [c for line in body.decode().splitlines() for c in line.split(",")]
    expected = np.array([float(c) for c in cells]).reshape(-1, 5)
    assert _bits(fast) == _bits(expected)
    assert np.signbit(fast).sum() == np.signbit(expected).sum()
    assert _bits(_careful(_reader(tmp_path, body), body).columns()) == _bits(expected)


@pytest.mark.parametrize(
    "text",
    [
        "1.5,2,3,4,5\n",  # integers are plain decimals too
        "1.5,-.25,3,0,-0\n",
        "123456789.0123456,0.000000000000001,1,1,1\n",  # 16 digits, below 2**53
    ],
)
def test_other_plain_forms_match_float(text: str) -> None:
    got = parse_plain_decimals(text.encode(), 5)
    assert got is not None
    assert _bits(got) == _bits(np.array([[float(c) for c in text.strip().split(",")]]))


@pytest.mark.parametrize(
    "text",
    [
        "1.0,,3,4,5\n",  # empty cell: the careful path makes it NaN
        "1.0,NaN,3,4,5\n",
        "1.0,1e3,3,4,5\n",
        "1.0, 2,3,4,5\n",
        "1.0,+2,3,4,5\n",
        "1.0,2,3,4,5\r\n",
        "1.0,2,3,4\n",
        "1.0,2,3,4,5,6\n",
        "1,2,3,4,5\n1,2,3,4\n1,2,3,4,5,6\n",  # 15 cells, but not 5 to a line
        "1.0,2..0,3,4,5\n",
        "1.0,3.,3,4,5\n",  # a point without decimals
        "1.00,2.5,3,4,5\n1.0,2.5,3,4,5\n",  # decimals other than the column's first
        "1.0,2.0.,3,4,5\n",
        "1.0,2-0,3,4,5\n",
        "1.0,--2,3,4,5\n",
        "1.0,-,3,4,5\n",
        "1.0,.,3,4,5\n",
        "1.0,nana,3,4,5\n",
        "1.0,-nan,3,4,5\n",
        "1.0,an,3,4,5\n",
        "1.0,2,3,4,5\n\n",
        "1.0,1234567890123456789,3,4,5\n",  # too long for int64
        "1.0,9007199254740993,3,4,5\n",  # 2**53 + 1: not an exact double
        "1.0,1_0,3,4,5\n",
    ],
)
def test_anything_else_is_left_to_the_careful_path(text: str) -> None:
    assert parse_plain_decimals(text.encode(), 5) is None


_MUTATIONS = b"0123456789-.,\nna e+\r"


def test_mutated_rows_read_as_the_careful_path_reads_them(tmp_path: Path) -> None:
    """Random damage to a recorder's block: the reader accepts what the careful path
    accepts, with the same bits, and rejects the rest with the same file, line and reason."""
    rng = np.random.default_rng(11)
    rows = [
        ROW_FORMAT % (T0 + 0.004 * k, -800.0 + k % 7, 0.01 * (k % 5), -0.0, 0.5) for k in range(60)
    ]
    clean = "".join(rows).encode()
    outcomes = set()
    for trial in range(400):
        body = bytearray(clean)
        for _ in range(int(rng.integers(1, 4))):
            at = int(rng.integers(0, len(body) - 1))
            op = rng.integers(0, 3)
            ch = _MUTATIONS[int(rng.integers(0, len(_MUTATIONS)))]
            if op == 0:
                body[at] = ch
            elif op == 1:
                body.insert(at, ch)
            else:
                del body[at]
        data = bytes(body) if body.endswith(b"\n") else bytes(body) + b"\n"
        reader = _reader(tmp_path, data)
        try:
            want: bytes | str = _bits(_careful(reader, data).columns())
        except RunLogError as exc:
            want = str(exc)
        try:
            got: bytes | str = _bits(reader.read_all().columns())
        except RunLogError as exc:
            got = str(exc)
        assert got == want, (trial, data)
        outcomes.add(isinstance(want, str))
    assert outcomes == {True, False}, "the damage should both pass and fail the careful path"


@pytest.mark.parametrize(
    ("bad_cell", "message"),
    [
        ("0..0", "column 'acc_lat_ms2': '0..0' is not a number"),
        ("-", "column 'acc_lat_ms2': '-' is not a number"),
        ("1-2", "column 'acc_lat_ms2': '1-2' is not a number"),
        ("nana", "column 'acc_lat_ms2': 'nana' is not a number"),
    ],
)
def test_a_malformed_line_in_a_long_clean_block_is_named(
    tmp_path: Path, bad_cell: str, message: str
) -> None:
    rows = [ROW_FORMAT % (T0 + 0.004 * k, -800.0, 0.1, 0.0, 0.0) for k in range(5000)]
    rows[3000] = f"{T0 + 0.004 * 3000:.3f},-800.00,0.1000,{bad_cell},0.0000\n"
    reader = _reader(tmp_path, "".join(rows).encode())
    with pytest.raises(RunLogError) as err:
        reader.read_all()
    assert err.value.line == 3002
    assert message in str(err.value)
