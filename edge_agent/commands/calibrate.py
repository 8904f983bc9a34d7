"""``edge-agent calibrate RUN --labels LABELS.csv --out CAL.json`` (run-log-v1.md)."""

from __future__ import annotations

from pathlib import Path

import typer

from edge_agent.commands import fail, require_lab


def calibrate(
    run: Path = typer.Argument(..., help="a run over surfaces of known friction"),
    labels: Path = typer.Option(..., "--labels", help="LABELS.csv: t_start,t_end,mu"),
    out: Path = typer.Option(..., "--out", help="where to write CAL.json"),
) -> None:
    """Fit the truck's calibration (load-cell sign, offset, gain, lateral share, ...)."""
    require_lab()
    from rich.console import Console

    from edge_agent.calibration import CalibrationError, save_calibration
    from edge_agent.runlog import RunLogError
    from frictionlab.fitting import calibrate_run

    try:
        cal = calibrate_run(run, labels)
        save_calibration(out, cal)
    except (CalibrationError, RunLogError) as exc:
        raise fail(str(exc)) from None
    except OSError as exc:
        raise fail(f"{exc.filename or out}: {exc.strerror}") from None
    sign = "negative" if cal.a > 0 else "positive"
    console = Console(emoji=False, soft_wrap=True)
    console.print(
        f"wrote {out}: load cell {sign} with friction, {-1.0 / cal.a:.1f} N per unit mu, "
        f"offset {-cal.b:.1f} N, lateral {cal.lateral_gain:+.4f} mu per m/s^2, "
        f"BQMF K {cal.bqmf_k:g}",
        highlight=False,
    )
    for name, m in cal.methods.items():
        console.print(f"  {name:8s} residual sigma {m.sigma:.3f}", highlight=False)


def register(app: typer.Typer) -> None:
    """Add ``calibrate`` to the CLI."""
    app.command("calibrate")(calibrate)
