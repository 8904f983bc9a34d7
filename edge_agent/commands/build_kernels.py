"""``edge-agent build-kernels``: compile the estimator's loops ahead of time, once.

A replay or validation then loads them as an extension module (~15 ms) instead of
importing numba and its cache (~0.5 s). The build is keyed to the loops' source and
numpy's version (:func:`edge_agent.estimator.kernels.build_ahead_of_time`), so after an
upgrade it is ignored until built again.
"""

from __future__ import annotations

import shutil

import typer

from edge_agent.commands import fail, require_lab


def build_kernels() -> None:
    """Build the estimator's compiled loops ahead of time (about a minute; needs a C compiler)."""
    require_lab()
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        raise fail("no C compiler found (install gcc, e.g. apt-get install gcc)", code=1)
    from edge_agent.estimator.kernels import build_ahead_of_time

    try:
        path = build_ahead_of_time()
    except OSError as exc:
        raise fail(f"{exc.filename or 'build'}: {exc.strerror}", code=1) from None
    typer.echo(f"built {path}")


def register(app: typer.Typer) -> None:
    app.command("build-kernels")(build_kernels)
