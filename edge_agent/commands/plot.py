"""``edge-agent plot RUN``: a run's signals, spectrum and accelerometer-force lag, as a PNG.

The drawing is the lab's (:mod:`frictionlab.plot`), imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path

import typer

from edge_agent.commands import fail, require_lab


def plot(
    run: Path = typer.Argument(..., help="run directory (meta.json, sensors.csv, gps.nmea)"),
    out: Path | None = typer.Option(None, "--out", "-o", help="PNG to write (RUN/plot.png)"),
    start: float = typer.Option(0.0, "--start", help="seconds after the run's start"),
    end: float | None = typer.Option(None, "--end", help="seconds after the run's start"),
) -> None:
    """Plot a run's signals, spectrum and accelerometer-to-force lag into a PNG."""
    require_lab()
    from edge_agent.runlog import RunLogError
    from frictionlab.plot import plot_run

    target = out if out is not None else run / "plot.png"
    try:
        path = plot_run(run, target, start, end)
    except (RunLogError, ValueError) as exc:
        raise fail(str(exc)) from None
    except OSError as exc:
        raise fail(f"{exc.filename or target}: {exc.strerror}", code=1) from None
    typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.command("plot")(plot)
