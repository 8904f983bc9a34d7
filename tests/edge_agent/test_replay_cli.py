"""``edge-agent replay`` and ``edge-agent calibrate`` on recorded runs (spec run-log-v1.md)."""

from __future__ import annotations

import csv
import datetime as dt
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from edge_agent.cli import _register, app
from edge_agent.gps.nmea import nmea_checksum
from edge_agent.runlog import SensorBlock
from tests.edge_agent.conftest import make_meta, write_run
from tests.edge_agent.test_estimator_chain import synthetic_run

_register()
runner = CliRunner()


def _nmea(t: float, lat: float, lon: float) -> list[str]:
    """An RMC + GGA epoch at UTC time t (epoch s), 25 km/h northwards."""
    d = dt.datetime.fromtimestamp(t, tz=dt.UTC)
    hms = d.strftime("%H%M%S") + ".00"
    la = f"{int(lat):02d}{(lat % 1) * 60:07.4f}"
    lo = f"{int(abs(lon)):03d}{(abs(lon) % 1) * 60:07.4f}"
    rmc = f"GPRMC,{hms},A,{la},N,{lo},W,13.5,0.0,{d.strftime('%d%m%y')},,,A"
    gga = f"GPGGA,{hms},{la},N,{lo},W,1,08,0.9,280.0,M,-30.0,M,,"
    return [f"${body}*{nmea_checksum(body):02X}" for body in (rmc, gga)]


def _write(path: Path, seed: int, seconds: float, ice: tuple[float, float], sign: float = -1.0):
    r = synthetic_run(seed, seconds=seconds, sign=sign, ice=ice)
    t = np.round(r["t"], 3)
    block = SensorBlock(t, r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])
    t0 = float(t[0])
    sentences = [
        s for k in range(1, int(seconds)) for s in _nmea(t0 + k, 44.97 + k * 3.4e-5, -93.2)
    ]
    write_run(path, block, sentences, make_meta())
    return t0


def test_replay_writes_mu_and_events_as_the_spec_says(tmp_path: Path) -> None:
    t0 = _write(tmp_path / "run", 21, 14.0, (6.0, 9.0))
    res = runner.invoke(app, ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    with (tmp_path / "out" / "mu.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0].keys()) == ["t", "mu", "lat", "lon"]
    t = np.array([float(r["t"]) for r in rows])
    assert len(rows) / (t[-1] - t[0]) >= 25.0
    assert rows[0]["lat"] == "" and rows[0]["lon"] == ""  # before the first fix
    late = [r for r in rows if float(r["t"]) > t0 + 2.0]
    assert float(late[0]["lat"]) == pytest.approx(44.97, abs=1e-3)
    mu = np.array([float(r["mu"]) for r in rows])
    # no calibration: scaling from meta.json; dry asphalt about 0.85 and ice 0.2
    assert np.median(mu[(t > t0 + 2) & (t < t0 + 5.5)]) == pytest.approx(0.85, abs=0.07)
    assert np.median(mu[(t > t0 + 7) & (t < t0 + 8.5)]) == pytest.approx(0.2, abs=0.07)
    with (tmp_path / "out" / "events.csv").open() as f:
        events = list(csv.DictReader(f))
    assert [e["event"] for e in events] == ["applicator_on", "applicator_off"]
    assert all(e["reason"] == "friction" for e in events)
    assert float(events[0]["t"]) - t0 == pytest.approx(6.1, abs=0.1)
    assert float(events[0]["lat"]) == pytest.approx(44.97 + 6 * 3.4e-5, abs=5e-5)


def test_calibrate_then_replay_with_it(tmp_path: Path) -> None:
    t0 = _write(tmp_path / "cal", 22, 30.0, (10.0, 20.0), sign=1.0)
    labels = tmp_path / "LABELS.csv"
    rows = [(t0, t0 + 10, 0.85), (t0 + 10, t0 + 20, 0.2), (t0 + 20, t0 + 30, 0.85)]
    labels.write_text("t_start,t_end,mu\n" + "".join(f"{a},{b},{m}\n" for a, b, m in rows))
    cal = tmp_path / "CAL.json"
    res = runner.invoke(
        app, ["calibrate", str(tmp_path / "cal"), "--labels", str(labels), "--out", str(cal)]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(cal.read_text())
    assert doc["format"] == "frictionmap-calibration/1"
    assert doc["a"] < 0  # this load cell reads positive with friction: mu = -a (f + b)
    assert -1.0 / doc["a"] == pytest.approx(900.0, rel=0.03)
    assert -doc["b"] == pytest.approx(35.0, abs=5.0)  # the synthetic load cell's offset
    _write(tmp_path / "run", 23, 14.0, (6.0, 9.0), sign=1.0)
    for method in ("lms", "xcorr", "bqmf", "lowpass"):
        out = tmp_path / f"out-{method}"
        args = ["replay", str(tmp_path / "run"), "--out", str(out), "--calibration", str(cal)]
        res = runner.invoke(app, [*args, "--method", method])
        assert res.exit_code == 0, res.output
        events = (out / "events.csv").read_text().splitlines()
        assert events[1].split(",")[1] == "applicator_on", (method, events)


def test_bad_sensor_row_names_file_and_line(tmp_path: Path) -> None:
    _write(tmp_path / "run", 24, 4.0, (2.0, 3.0))
    sensors = tmp_path / "run" / "sensors.csv"
    lines = sensors.read_text().splitlines()
    lines[99] = lines[99].replace(",", ",x", 1)
    sensors.write_text("\n".join(lines) + "\n")
    res = runner.invoke(app, ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "sensors.csv:100" in res.output
    assert "Traceback" not in res.output


@pytest.mark.parametrize(
    "content,needle",
    [
        ("t_start,t_end,mu\n1,2,0.8\n3,x,0.2\n", "LABELS.csv:3: column 't_end'"),
        ("start,end,mu\n", "LABELS.csv:1: header"),
        ("t_start,t_end,mu\n5,4,0.8\n", "LABELS.csv:2: t_end"),
    ],
)
def test_bad_labels_are_named(tmp_path: Path, content: str, needle: str) -> None:
    _write(tmp_path / "run", 25, 4.0, (2.0, 3.0))
    labels = tmp_path / "LABELS.csv"
    labels.write_text(content)
    res = runner.invoke(
        app,
        ["calibrate", str(tmp_path / "run"), "--labels", str(labels), "--out", str(tmp_path / "c")],
    )
    assert res.exit_code == 2
    assert needle in res.output.replace("\n", "")
    assert not (tmp_path / "c").exists()


def test_bad_calibration_file_and_missing_run(tmp_path: Path) -> None:
    _write(tmp_path / "run", 26, 3.0, (1.0, 2.0))
    cal = tmp_path / "CAL.json"
    cal.write_text('{"format": "frictionmap-calibration/1", "a": 0.001}')
    res = runner.invoke(
        app,
        ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "o"), "--calibration", str(cal)],
    )
    assert res.exit_code == 2 and "missing key 'b'" in res.output
    res = runner.invoke(app, ["replay", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(
        app, ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "o"), "--method", "magic"]
    )
    assert res.exit_code == 2 and "--method" in res.output


@pytest.mark.parametrize("command", ["replay", "calibrate", "simulate", "validate", "plot"])
def test_a_lab_command_on_a_truck_install_names_the_missing_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    """A truck installs [agent] only: the lab commands say what to install, no traceback."""
    import edge_agent.commands

    monkeypatch.setattr(edge_agent.commands, "LAB_MODULES", ("numba", "not_installed_lab_mod"))
    args = {
        "replay": [str(tmp_path), "--out", str(tmp_path / "o")],
        "calibrate": [str(tmp_path), "--labels", "L.csv", "--out", "c.json"],
        "simulate": ["mixed_route", "--out", str(tmp_path / "o")],
        "validate": ["--out", str(tmp_path / "o")],
        "plot": [str(tmp_path)],
    }[command]
    res = runner.invoke(app, [command, *args])
    assert res.exit_code == 1, res.output
    assert "pip install 'frictionmap[lab]' (missing not_installed_lab_mod)" in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
