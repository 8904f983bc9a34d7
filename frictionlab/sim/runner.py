"""Simulating scenarios to disk: one with its calibration run, or the whole library."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from frictionlab.sim.calibration import simulate_calibration
from frictionlab.sim.engine import SimResult, simulate
from frictionlab.sim.model import Scenario
from frictionlab.sim.output import CALIBRATION_DIR
from frictionlab.sim.scenario import library_names, load_scenario


def run_scenario(scen: Scenario, out: Path, *, calibration: bool = True) -> SimResult:
    """Write ``scen``'s run into ``out`` and its calibration run into ``out/calibration``."""
    result = simulate(scen, out)
    if calibration and scen.calibration.enabled:
        simulate_calibration(scen, out / CALIBRATION_DIR)
    return result


def generate_library(
    out_dir: Path, names: Iterable[str] | None = None, *, calibration: bool = True
) -> list[Path]:
    """Simulate library scenarios (all by default) into ``out_dir/NAME``; returns the dirs."""
    dirs = []
    for name in names if names is not None else library_names():
        run_scenario(load_scenario(name), out_dir / name, calibration=calibration)
        dirs.append(out_dir / name)
    return dirs
