"""``edge-agent coverage``: the delay model's tables and figure (Table 2.1, Fig 3.20)."""

from __future__ import annotations

from pathlib import Path

import typer

from domain.vocabulary import APPLICATOR_DELAY_S_DEFAULT, CONVENTIONAL_DROP_HEIGHT_M_DEFAULT
from edge_agent.commands import require_lab

SPEEDS_MPH = (10, 15, 20, 25, 30, 35, 40, 45, 50)
DEFAULT_OUT = "applicator-coverage"
"""Not ``coverage``: a folder of that name in the working directory shadows the
``coverage`` package for every Python started there (numba's import then fails). A name
with a hyphen is no importable module, so it can shadow none."""


def coverage(
    out: Path = typer.Option(
        Path(DEFAULT_OUT), "--out", help="directory for coverage.md and coverage.png"
    ),
    wheel_to_applicator_m: float = typer.Option(6.0, min=0.0, help="L, wheel to applicator"),
    detection_delay_s: float = typer.Option(0.15, min=0.0, help="estimator latency"),
    applicator_delay_s: float = typer.Option(
        APPLICATOR_DELAY_S_DEFAULT, min=0.0, help="applicator hardware delay"
    ),
    drop_height_m: float = typer.Option(
        CONVENTIONAL_DROP_HEIGHT_M_DEFAULT, min=0.0, help="conventional spinner height"
    ),
    gps_error_m: float = typer.Option(3.0, min=0.0, help="position error for look-ahead"),
    lookahead_margin_m: float = typer.Option(3.0, min=0.0, help="look-ahead switching margin"),
) -> None:
    """Available time vs speed and the untreated length of an ice patch, per applicator kind."""
    require_lab()
    from rich.console import Console
    from rich.table import Table

    from frictionlab.coverage import CoverageParams, coverage_rows, plot, render_markdown

    params = CoverageParams(
        wheel_to_applicator_m=wheel_to_applicator_m,
        detection_delay_s=detection_delay_s,
        applicator_delay_s=applicator_delay_s,
        drop_height_m=drop_height_m,
        gps_error_m=gps_error_m,
        lookahead_margin_m=lookahead_margin_m,
    )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise typer.BadParameter(f"cannot create {out}: {exc}", param_hint="--out") from exc
    png = out / "coverage.png"
    plot(params, png)
    (out / "coverage.md").write_text(render_markdown(params, SPEEDS_MPH, png.name))
    table = Table(title="untreated start of a wheel-found patch [m]")
    for col in ("mph", "available ms", "zero-velocity", "conventional", "look-ahead"):
        table.add_column(col, justify="right")
    for r in coverage_rows(params, SPEEDS_MPH):
        table.add_row(
            f"{r.speed_mph:g}",
            f"{r.available_ms:.0f}",
            f"{r.untreated_zero_velocity_m:.2f}",
            f"{r.untreated_conventional_m:.2f}",
            f"{r.untreated_lookahead_m:.2f}",
        )
    console = Console()
    console.print(table)
    console.print(f"wrote {out / 'coverage.md'} and {png}")


def register(app: typer.Typer) -> None:
    app.command("coverage")(coverage)
