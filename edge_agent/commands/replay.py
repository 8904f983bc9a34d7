"""``edge-agent replay RUN --out OUT [--calibration CAL.json]`` (run-log-v1.md).

Its ``events.csv`` holds the estimator's decisions, as the spec defines the events: the
``applicator_on``/``applicator_off`` commands the wheel's friction estimate sends to the
applicator controller (reason ``friction``), at the sample time they are made. Not the
truck's applicator switching, which the controller derives from them by distance and
joins with route segments, look-ahead spots and the operator (``edge-agent run``).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable
from pathlib import Path

import typer

from edge_agent.commands import fail, require_lab
from edge_agent.estimator.config import METHODS

BYTES_PER_ROW = 42  # a sensors.csv row as the recorder writes it, for the progress estimate


def replay(
    run: Path = typer.Argument(..., help="run directory (meta.json, sensors.csv, gps.nmea)"),
    out: Path = typer.Option(..., "--out", help="directory for mu.csv and events.csv"),
    calibration: Path | None = typer.Option(
        None, "--calibration", help="CAL.json from `edge-agent calibrate`; else meta.json scaling"
    ),
    method: str = typer.Option("lms", "--method", help=f"estimator: {', '.join(METHODS)}"),
) -> None:
    """Replay a recorded run through the friction estimator, causally, as on the truck.

    events.csv: the estimator's decisions sent to the applicator controller (run-log-v1),
    not the controller's distance-scheduled switching.
    """
    require_lab()
    from edge_agent.batch import keep_freed_memory
    from edge_agent.calibration import CalibrationError, load_calibration
    from edge_agent.runlog import SENSORS_FILE, RunLogError
    from frictionlab.replay import replay_run

    if method not in METHODS:
        raise fail(f"--method must be one of {', '.join(METHODS)}; got {method!r}")
    try:
        cal = load_calibration(calibration) if calibration is not None else None
    except CalibrationError as exc:
        raise fail(str(exc)) from None
    sensors = run / SENSORS_FILE
    total = sensors.stat().st_size // BYTES_PER_ROW if sensors.is_file() else None
    keep_freed_memory()  # each block's arrays reuse the last one's pages (edge_agent/batch.py)
    try:
        with contextlib.ExitStack() as stack:
            summary = replay_run(
                run, out, method=method, calibration=cal, progress=_progress_bar(stack, total)
            )
    except RunLogError as exc:
        raise fail(str(exc)) from None
    except OSError as exc:
        raise fail(f"{exc.filename or out}: {exc.strerror}") from None
    ons = sum(1 for s in summary.decisions if s.on)
    # plain lines (no markup, no colour): typer.echo, not rich's console (~0.1 s to load)
    if summary.torn_line is not None:
        typer.echo(f"note: {sensors}:{summary.torn_line}: torn last line dropped")
    typer.echo(
        f"{summary.samples} samples ({summary.duration_s:.1f} s) -> {out / 'mu.csv'} "
        f"({summary.mu_rows} rows), {out / 'events.csv'} ({ons} applicator_on decisions of "
        "the estimator); "
        f"{summary.gaps} gaps, accel fallback {summary.accel_fallback_samples} samples; "
        f"{summary.real_time_factor:.0f}x real time"
    )


def _progress_bar(stack: contextlib.ExitStack, total: int | None) -> Callable[[int], object] | None:
    """A tqdm bar's ``update`` on a terminal, else None: ``tqdm(disable=None)`` shows
    nothing when stderr is not a terminal, so tqdm is not even imported then."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = stack.enter_context(tqdm(total=total, unit="sample", unit_scale=True, leave=False))
    return bar.update


def register(app: typer.Typer) -> None:
    """Add ``replay`` to the CLI."""
    app.command("replay")(replay)
