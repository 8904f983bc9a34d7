"""The ``edge-agent`` commands, one module each; every module defines ``register(app)``."""

from __future__ import annotations

import typer


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on stderr and return the Exit for the caller to raise.

    A user's mistake (a bad file, a missing directory) gets this, never a traceback:
    ``raise fail(f"{path}: not found")``. Code 2 for bad input, 1 for a failed action.
    """
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code=code)
