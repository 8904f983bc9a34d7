"""Applicator drivers: the simulated one's landing physics, the relay board through a pty."""

from __future__ import annotations

import math
import os
import select
import tty
from collections.abc import Iterator

import numpy as np
import pytest

from domain.vocabulary import ApplicatorKind, ApplicatorReason
from edge_agent.applicator import SerialRelayApplicator, SimulatedApplicator
from edge_agent.control import ApplicatorController, ControlInput, ControllerConfig, LandingModel

RATE_HZ = 250.0


def test_simulated_landing_follows_actual_motion_after_the_command() -> None:
    model = LandingModel(6.0, ApplicatorKind.ZERO_VELOCITY, 0.25)
    app = SimulatedApplicator(model)
    s, t = 0.0, 0.0
    app.tick(t, s, 10.0)
    app.command(True, ApplicatorReason.FRICTION, t)
    for _ in range(int(1.0 * RATE_HZ)):  # brakes to 5 m/s 0.1 s after the command
        t += 1 / RATE_HZ
        v = 10.0 if t <= 0.1 + 1e-9 else 5.0
        s += v / RATE_HZ
        app.tick(t, s, v)
    [stretch] = app.landed()
    np.testing.assert_allclose(stretch.start_m, 10 * 0.1 + 5 * 0.15 - 6.0, atol=0.03)
    assert stretch.reason is ApplicatorReason.FRICTION
    np.testing.assert_allclose(stretch.end_m, s - 6.0, atol=1e-9)


def test_conventional_material_lands_ahead_by_its_throw() -> None:
    ends = {}
    for kind in ApplicatorKind:
        app = SimulatedApplicator(LandingModel(6.0, kind, 0.3, drop_height_m=1.0))
        for i in range(200):
            t = i / RATE_HZ
            app.tick(t, 12.0 * t, 12.0)
            if i == 10:
                app.command(True, ApplicatorReason.GIS, t)
        ends[kind] = app.landed()[0].start_m
    np.testing.assert_allclose(
        ends[ApplicatorKind.CONVENTIONAL] - ends[ApplicatorKind.ZERO_VELOCITY],
        12.0 * math.sqrt(2.0 / 9.80665),
        atol=1e-6,
    )


@pytest.mark.parametrize("kind", list(ApplicatorKind))
def test_controller_prediction_matches_the_simulated_landing(kind: ApplicatorKind) -> None:
    model = LandingModel(6.0, kind, 0.2)
    ctl = ApplicatorController(ControllerConfig(model, min_on_s=0.0))
    app = SimulatedApplicator(model)
    v = 8.0
    predicted = []
    for i in range(int(40 / v * RATE_HZ)):
        t = i / RATE_HZ
        s = v * t
        res = ctl.step(ControlInput(t, s, v, 15.0 <= s < 20.0))
        for sw in res.switches:
            app.command(sw.on, sw.reason, t)
            predicted.append(sw.landing_m)
        app.tick(t, s, v)
    [stretch] = app.landed()
    np.testing.assert_allclose([stretch.start_m, stretch.end_m], predicted, atol=v / RATE_HZ)
    assert app.covered_m(15.0, 20.0) == pytest.approx(5.0)


@pytest.fixture()
def pty_pair() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    name = os.ttyname(slave)
    yield master, name
    os.close(master)
    os.close(slave)


def read_lines(fd: int, n: int, timeout_s: float = 2.0) -> list[str]:
    buf = b""
    while buf.count(b"\n") < n:
        ready, _, _ = select.select([fd], [], [], timeout_s)
        if not ready:
            break
        buf += os.read(fd, 1024)
    return buf.decode().splitlines()


def test_relay_board_protocol_keepalive_and_health_over_a_pty(
    pty_pair: tuple[int, str],
) -> None:
    master, name = pty_pair
    app = SerialRelayApplicator(name, keepalive_s=0.5)
    app.command(True, ApplicatorReason.FRICTION, t=100.0)
    assert read_lines(master, 1) == ["ON friction"]
    app.tick(100.2, 0.0, 10.0)
    assert not select.select([master], [], [], 0.05)[0]  # nothing before the keep-alive
    os.write(master, b"OK ON\n")
    app.tick(100.6, 0.0, 10.0)  # keep-alive due
    assert read_lines(master, 1) == ["ON friction"]
    app.tick(100.61, 0.0, 10.0)
    assert app.healthy and app.acked_on is True
    app.tick(101.2, 0.0, 10.0)
    app.tick(101.8, 0.0, 10.0)  # board silent for 1.2 s > 2 keep-alives
    assert not app.healthy
    app.close()
    lines = read_lines(master, 3)
    assert lines[-1] == "OFF none"


def test_relay_board_missing_port_is_a_clear_error() -> None:
    with pytest.raises(OSError, match="/dev/does-not-exist"):
        SerialRelayApplicator("/dev/does-not-exist")
