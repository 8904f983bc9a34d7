"""The ``edge-agent`` commands, one module each; every module defines ``register(app)``."""

from __future__ import annotations

import importlib.util

import typer


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on stderr and return the Exit for the caller to raise.

    A user's mistake (a bad file, a missing directory) gets this, never a traceback:
    ``raise fail(f"{path}: not found")``. Code 2 for bad input, 1 for a failed action.
    """
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code=code)


LAB_MODULES = ("numba", "matplotlib", "yaml", "tqdm")
"""What ``frictionmap[lab]`` adds to a truck's install (pyproject.toml)."""


def require_lab() -> None:
    """First thing in a lab command: without ``frictionmap[lab]`` installed, say so.

    A truck installs ``frictionmap[agent]`` only; ``edge-agent replay`` there should name
    the missing extra, not end in a ModuleNotFoundError traceback halfway through.
    """
    missing = [m for m in LAB_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise fail(
            f"this command needs the lab: pip install 'frictionmap[lab]' "
            f"(missing {', '.join(missing)})",
            code=1,
        )
