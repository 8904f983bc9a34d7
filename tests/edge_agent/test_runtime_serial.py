"""The agent on its serial paths, end to end through pseudo-terminals, in real time.

A feeder thread plays the sensor board ($FWS lines at 250 Hz), the GPS receiver (RMC+GGA
once a second, UTC now) and the relay board (answers OK ON / OK OFF) on three pty pairs;
the agent runs its threads with the real pyserial sources and relay driver.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from edge_agent.applicator import SerialRelayApplicator
from edge_agent.outbox import Outbox
from edge_agent.runlog import open_run
from edge_agent.runtime.agent import Agent
from edge_agent.runtime.config import AgentConfig
from edge_agent.runtime.route import ZoneTracker
from edge_agent.runtime.sources import SerialGpsSource, SerialSensorSource, encode_sensor_line
from tests.edge_agent.test_runtime_data import RATE_HZ, meta, nmea_pair, position

SPEED_MPS = 25 * 0.44704
DURATION_S = 6.0
ICE_M = (30.0, 45.0)


@pytest.fixture()
def ptys() -> Iterator[list[tuple[int, str]]]:
    pairs = []
    for _ in range(3):
        master, slave = os.openpty()
        tty.setraw(slave)
        pairs.append((master, slave, os.ttyname(slave)))
    yield [(m, name) for m, _, name in pairs]
    for m, s, _ in pairs:
        os.close(m)
        os.close(s)


def feeder(board: int, gps: int, relay: int, stop: threading.Event, log: list[str]) -> None:
    """The truck's hardware: board samples in small bursts, a fix a second, relay acks."""
    rng = np.random.default_rng(4)
    t_start = time.time()
    k = 0
    next_fix = 0
    buf = b""
    while not stop.is_set():
        elapsed = time.time() - t_start
        if elapsed > DURATION_S:
            break
        while next_fix <= elapsed:
            lat, lon = position(SPEED_MPS * next_fix)
            lines = nmea_pair(t_start + next_fix, lat, lon, SPEED_MPS, 0.0)
            os.write(gps, ("\r\n".join(lines) + "\r\n").encode())
            next_fix += 1
        out = []
        while k / RATE_HZ <= elapsed:
            s = SPEED_MPS * k / RATE_HZ
            mu = 0.2 if ICE_M[0] <= s < ICE_M[1] else 0.85
            av = rng.normal(0.0, 1.0)
            force = -mu * 900.0 + 30.0 * av + rng.normal(0.0, 20.0)
            out.append(encode_sensor_line(k, force, av, rng.normal(0.0, 0.05), 0.0))
            k += 1
        if out:
            os.write(board, "".join(out).encode())
        if select.select([relay], [], [], 0)[0]:
            buf += os.read(relay, 4096)
            *lines_in, buf = buf.split(b"\n")
            for line in lines_in:
                text = line.decode().strip()
                log.append(text)
                os.write(relay, b"OK ON\n" if text.startswith("ON") else b"OK OFF\n")
        time.sleep(0.01)


@pytest.mark.slow
def test_agent_end_to_end_on_serial_ports(tmp_path: Path, ptys: list[tuple[int, str]]) -> None:
    (board_m, board), (gps_m, gps), (relay_m, relay) = ptys
    cfg = AgentConfig.model_validate(
        {"truck": {"id": "plow-17"}, "sensors": {"source": "serial", "port": board}}
    )
    m = meta()
    applicator = SerialRelayApplicator(relay)
    agent = Agent(
        cfg,
        m,
        SerialSensorSource(board, RATE_HZ),
        SerialGpsSource(gps),
        applicator,
        Outbox(tmp_path / "outbox.sqlite"),
        None,
        ZoneTracker(None),
        tmp_path / "runs" / "serial-run",
    )
    stop = threading.Event()
    relay_log: list[str] = []
    hw = threading.Thread(target=feeder, args=(board_m, gps_m, relay_m, stop, relay_log))
    agent.start()
    hw.start()
    states = []
    while hw.is_alive():
        states.append(agent.state())
        time.sleep(0.05)
    time.sleep(0.8)  # longer than the watchdog's 0.5 s
    warnings_at_end = agent.watchdog()
    agent.stop()
    stop.set()

    assert "sensor_stall" in warnings_at_end  # the board went quiet: said so, applicator off
    on = [s for s in states if s.applicator_on]
    assert on and all(s.reason == "friction" for s in on)
    assert applicator.acked_on is False  # last acknowledged state after stop: OFF
    commands = [line for line in relay_log if not line.startswith("OFF none")]
    assert "ON friction" in commands and "OFF friction" in commands
    # on for the patch's length, plus the decision's release delay at its end and margins
    on_m = sum(0.05 for s in states if s.applicator_on) * SPEED_MPS
    assert ICE_M[1] - ICE_M[0] <= on_m <= ICE_M[1] - ICE_M[0] + 10.0, on_m
    run = open_run(tmp_path / "runs" / "serial-run")
    n = sum(1 for _ in run.samples())
    assert n > 0.9 * DURATION_S * RATE_HZ
    assert len(list(run.fixes())) >= DURATION_S - 1
