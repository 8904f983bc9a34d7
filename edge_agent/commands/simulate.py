"""``edge-agent simulate SCENARIO --out RUN``: a run log and its truth from a scenario."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import typer

from edge_agent.commands import fail, require_lab


def simulate(
    scenario: str | None = typer.Argument(
        None, help="scenario file (.toml, .yaml) or library name (see --list)"
    ),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="run directory to write (with --all: one per scenario)"
    ),
    all_scenarios: bool = typer.Option(False, "--all", help="simulate the whole library"),
    list_scenarios: bool = typer.Option(False, "--list", help="list the library and exit"),
    calibration: bool = typer.Option(
        True, "--calibration/--no-calibration", help="also write the labelled calibration run"
    ),
    seed: int | None = typer.Option(None, "--seed", help="replace the scenario's seed"),
) -> None:
    """Simulate the friction wheel over a scenario into a run log and its truth.

    RUN/ gets meta.json, sensors.csv and gps.nmea (friction-log/1), truth.csv and
    truth.json; RUN/calibration/ a labelled calibration run (LABELS.csv).
    """
    require_lab()
    from edge_agent.runlog import RunLogError
    from frictionlab.sim import ScenarioError, library_names, load_scenario, run_scenario
    from frictionlab.sim.output import CALIBRATION_DIR

    if list_scenarios:
        for name in library_names():
            typer.echo(f"{name:28s} {load_scenario(name).description}")
        return
    if out is None:
        raise fail("--out RUN is required")
    if all_scenarios == (scenario is not None):
        raise fail("give a SCENARIO or --all (not both)")
    names = library_names() if all_scenarios else [str(scenario)]
    started = time.perf_counter()
    for name in names:
        try:
            scen = load_scenario(name)
        except ScenarioError as exc:
            raise fail(str(exc)) from None
        if seed is not None:
            scen = replace(scen, seed=seed)
        run_dir = out / scen.name if all_scenarios else out
        try:
            result = run_scenario(scen, run_dir, calibration=calibration)
        except (OSError, RunLogError) as exc:
            raise fail(f"cannot write {run_dir}: {exc}", code=1) from None
        except ValueError as exc:  # a scenario the physics cannot drive
            raise fail(f"{scen.source}: {exc}", code=1) from None
        cal = f", calibration in {run_dir / CALIBRATION_DIR}" if calibration else ""
        dur = len(result.truth.t) / result.meta.sample_rate_hz
        typer.echo(
            f"{scen.name}: {dur:.1f} s, {len(result.sensors)} samples, "
            f"{len(result.sentences)} NMEA sentences -> {run_dir}{cal}"
        )
    if all_scenarios:
        typer.echo(f"{len(names)} scenarios in {time.perf_counter() - started:.1f} s")


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
