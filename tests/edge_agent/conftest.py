"""Generic helpers and fixtures for edge-agent tests: run logs, NMEA, small simulated runs.

Import the helpers where a fixture does not fit::

    from tests.edge_agent.conftest import make_meta, write_run, synthetic_block
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from domain.vocabulary import ApplicatorKind
from edge_agent.runlog import ApplicatorMeta, RunMeta, RunWriter, SensorBlock
from frictionlab.sim import Scenario, scenario_from_dict

NMEA_DATA = Path(__file__).resolve().parents[1] / "data" / "nmea"
"""Real receiver captures (gpsd test logs, BSD-2-Clause, licence headers kept)."""

T0 = 1_765_620_000.0
"""A round UTC epoch (2025-12-13 10:00:00) to start synthetic runs at."""


def make_meta(**overrides: object) -> RunMeta:
    """A valid ``RunMeta`` like the spec's example; keyword arguments replace fields."""
    fields: dict[str, object] = {
        "truck_id": "plow-17",
        "sample_rate_hz": 250.0,
        "wheel_to_applicator_m": 6.0,
        "vertical_load_n": 900.0,
        "slip_angle_deg": 6.0,
        "applicator": ApplicatorMeta(ApplicatorKind.ZERO_VELOCITY, 0.25),
    }
    fields.update(overrides)
    return RunMeta(**fields)  # type: ignore[arg-type]


def synthetic_block(
    n: int = 1000, *, t0: float = T0, rate_hz: float = 250.0, seed: int = 0
) -> SensorBlock:
    """``n`` plausible samples (force near -800 N, small accelerations), deterministic."""
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n) / rate_hz
    return SensorBlock(
        t=np.round(t, 3),
        force_lat_n=np.round(-800.0 + 30.0 * rng.standard_normal(n), 2),
        acc_vert_ms2=np.round(rng.standard_normal(n), 4),
        acc_lat_ms2=np.round(0.1 * rng.standard_normal(n), 4),
        acc_long_ms2=np.round(0.05 * rng.standard_normal(n), 4),
    )


def write_run(
    path: Path,
    block: SensorBlock | None = None,
    sentences: Sequence[str] = (),
    meta: RunMeta | None = None,
) -> Path:
    """Write a run directory at ``path`` and return it."""
    with RunWriter(path, meta or make_meta()) as run:
        run.sensors.write_block(block if block is not None else synthetic_block())
        run.gps.write_all(sentences)
    return path


def scenario_dict(
    *,
    length_m: float = 300.0,
    mph: float = 30.0,
    roughness: str | float = "B",
    surfaces: Sequence[dict[str, object]] = (),
    truck: dict[str, object] | None = None,
    **top: object,
) -> dict[str, object]:
    """A small straight-road scenario as a dict (MnROAD, Minnesota); keywords add tables.

    ``roughness`` is an ISO 8608 class or a Gd(n0) in m³ (0.0: a perfectly smooth road).
    ``surfaces`` are ``[[surface]]`` tables; other keywords (``faults``, ``weave``,
    ``bump``, ``speed``, ``seed`` ...) go in as they would in a TOML file.
    """
    road: dict[str, object] = {"start": [45.2663, -93.7019], "heading_deg": 95.0}
    road["length_m"] = length_m
    if isinstance(roughness, str):
        road["roughness"] = roughness
    else:
        road["roughness_gd0"] = roughness
    data: dict[str, object] = {
        "name": "test",
        "seed": 7,
        "road": road,
        "speed": {"mph": mph},
        "surface": list(surfaces),
        "truck": truck or {},
    }
    data.update(top)
    return data


def make_scenario(**kwargs: object) -> Scenario:
    """:func:`scenario_dict` validated into a :class:`~frictionlab.sim.Scenario`."""
    return scenario_from_dict(scenario_dict(**kwargs))  # type: ignore[arg-type]


@pytest.fixture()
def nmea_data() -> Path:
    return NMEA_DATA


@pytest.fixture()
def run_factory(tmp_path: Path) -> Callable[..., Path]:
    """``run_factory(name="run", block=..., sentences=..., meta=...)`` writes a run dir."""

    def factory(
        name: str = "run",
        block: SensorBlock | None = None,
        sentences: Sequence[str] = (),
        meta: RunMeta | None = None,
    ) -> Path:
        return write_run(tmp_path / name, block, sentences, meta)

    return factory
