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


LAB_MODULES = ("frictionlab", "numba", "matplotlib", "yaml", "tqdm")
"""What a truck's install lacks for the lab's commands: the lab package itself (not in the
truck's wheel, packages/edge-agent) and what ``frictionmap[lab]`` adds (pyproject.toml)."""


def require_lab() -> None:
    """First thing in a lab command: without the lab installed, say so.

    A truck installs ``frictionmap-edge-agent`` (or ``frictionmap[agent]``) only;
    ``edge-agent replay`` there should name what is missing and how to get it, not end in a
    ModuleNotFoundError traceback halfway through.
    """
    missing = [m for m in LAB_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise fail(
            "this command is the lab's, which a truck's install leaves out; install the whole "
            f"project with it: pip install 'frictionmap[lab]' (missing {', '.join(missing)})",
            code=1,
        )
