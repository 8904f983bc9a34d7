"""The agent on the simulator (sensors.source = "sim"): sensor faults, GPS outage, coverage.

The library's ``sensor_faults_dead_accel`` scenario: 1 km at 30 mph with ice at 400-480 m
and 750-810 m, dropped samples and NaN cells throughout, a GPS outage from 20 to 32 s and
the vertical accelerometer dead from 45 s. The loops are pumped 0.1 s of driving at a time
as fast as the CPU goes (the threaded loops in real time: test_runtime_serial.py and
test_runtime_server.py), so the test is quick and does not depend on the machine's load.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from domain.upload import UploadBatch
from domain.vocabulary import QualityFlag
from edge_agent.applicator import SimulatedApplicator
from edge_agent.runtime.build import build_agent
from edge_agent.runtime.config import ConfigError, load_config
from edge_agent.runtime.sources import ReplaySource
from frictionlab.sim.scenario import library_path

SPEED = 1.0


def truth_patches(sim_dir: Path) -> list[tuple[float, float]]:
    """Stretches where the true μ at the wheel is below 0.4, in metres from the start."""
    with (sim_dir / "truth.csv").open() as f:
        rows = list(csv.DictReader(f))
    d = np.array([float(r["distance_m"]) for r in rows])
    low = np.array([float(r["mu_true"]) < 0.4 for r in rows])
    d = d - d[0]
    edges = np.flatnonzero(np.diff(low.astype(int)))
    starts = [d[i + 1] for i in edges if low[i + 1]]
    ends = [d[i + 1] for i in edges if not low[i + 1]]
    return list(zip(starts, ends, strict=True))


def test_sensor_faults_and_gps_outage_on_the_simulator(tmp_path: Path) -> None:
    cfg_path = tmp_path / "truck.toml"
    cfg_path.write_text(
        '[truck]\nid = "plow-17"\n'
        f'[sensors]\nsource = "sim"\nscenario = "{library_path("sensor_faults_dead_accel")}"\n'
        f"speed = {SPEED}\n"
        '[storage]\ndir = "data"\n[screen]\nenabled = false\n'
    )
    agent = build_agent(load_config(cfg_path))
    replay = agent.sensors
    assert isinstance(replay, ReplaySource)
    data_s = [0.0]
    replay._clock = lambda: data_s[0]  # noqa: SLF001 - pump the simulator deterministically
    seen: set[str] = set()
    while not replay.finished:
        data_s[0] += 0.1  # the loops, 0.1 s of driving at a time, as fast as the CPU goes
        agent.on_nmea(replay.gps.read())
        agent.on_samples(replay.read())
        seen.update(w.split(":")[0] for w in agent.watchdog().values())
    agent.stop()
    assert {"GPS lost", "accelerometer failed"} <= seen
    assert "no sensor samples" not in seen

    sim_dir = next((tmp_path / "data").glob("edge-agent-*/sim"))
    patches = truth_patches(sim_dir)
    assert len(patches) == 2
    app = agent.applicator
    assert isinstance(app, SimulatedApplicator)
    (a1, b1), (a2, b2) = patches
    assert app.covered_m(a1, b1) / (b1 - a1) > 0.97  # both sensors working
    assert app.covered_m(a2, b2) / (b2 - a2) > 0.9  # on the BQMF fallback
    assert len(app.landed()) == 2  # no treatment of dry road between

    obs = []
    while (b := agent.outbox.next_batch()) is not None:
        obs += UploadBatch.model_validate_json(b.body).observations
        agent.outbox.ack(b.batch_id)
    t0 = obs[0].t.timestamp()
    rel = np.array([o.t.timestamp() - t0 for o in obs])
    fallback = np.array([QualityFlag.ACCEL_FALLBACK in o.quality for o in obs])
    after, before = fallback[rel > 47.0].mean(), fallback[rel < 44.0].mean()
    # the estimator's accelerometer health also trips for a while after drop bursts and
    # NaN cells, so some earlier observations are flagged too; after 45 s nearly all are
    assert after > 0.9 and before < after - 0.4, (after, before)
    # the outage: void fixes from 20 s, dead-reckoned for 3 s, then nothing to locate
    assert not ((rel > 24.0) & (rel < 32.0)).any()
    assert agent.unlocated_observations > 30


def test_a_bad_scenario_is_a_config_error_naming_it(tmp_path: Path) -> None:
    """The simulator runs in a child process; its complaint reaches the operator intact."""
    scenario = tmp_path / "broken.toml"
    scenario.write_text("[road\n")
    cfg_path = tmp_path / "truck.toml"
    cfg_path.write_text(
        '[truck]\nid = "plow-17"\n'
        f'[sensors]\nsource = "sim"\nscenario = "{scenario}"\n'
        '[storage]\ndir = "data"\n[screen]\nenabled = false\n'
    )
    with pytest.raises(ConfigError, match=r"sensors\.scenario .*broken\.toml: .*broken\.toml"):
        build_agent(load_config(cfg_path))
