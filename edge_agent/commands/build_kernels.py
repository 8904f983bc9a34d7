"""``edge-agent build-kernels``: compile the estimator's loops ahead of time, once.

A replay or validation then loads them as an extension module (~15 ms) instead of
importing numba and its cache (~0.5 s). The build is keyed to the loops' source and
numpy's version (:func:`edge_agent.estimator.kernels.build_ahead_of_time`), so after an
upgrade it is ignored until built again.

It also byte-compiles the project's own packages (:func:`compile_bytecode`), which an
editable install (``pip install -e``) leaves as source: where ``PYTHONDONTWRITEBYTECODE``
is set, as on the lab's machines, every replay would otherwise compile ~50 modules
from source again (~0.15 s of its start-up).
"""

from __future__ import annotations

import importlib.util
import shutil
from collections.abc import Iterable
from pathlib import Path

import typer

from edge_agent.commands import fail, require_lab

PACKAGES = ("domain", "edge_agent", "frictionlab")
"""What a replay imports of this project (``server`` stays as it is: not on a truck)."""


def package_dirs(names: Iterable[str] = PACKAGES) -> list[Path]:
    """The directories of the installed packages ``names`` (those that are installed)."""
    dirs: list[Path] = []
    for name in names:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            dirs.extend(Path(p) for p in spec.submodule_search_locations)
    return dirs


def compile_bytecode(dirs: Iterable[Path]) -> bool:
    """Write the ``__pycache__`` bytecode of every module under ``dirs``, whatever
    ``PYTHONDONTWRITEBYTECODE`` says (it stops only the import system's writing; Python
    still reads bytecode that is there). Stale files are harmless: a module whose source
    is newer than its bytecode is compiled again as if there were none. False if a
    module did not compile."""
    import compileall  # here: the command line of every other command need not load it

    return all(compileall.compile_dir(d, quiet=1) for d in dirs)


def build_kernels() -> None:
    """Build the estimator's compiled loops ahead of time (about a minute; needs a C compiler)."""
    require_lab()
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        raise fail("no C compiler found (install gcc, e.g. apt-get install gcc)", code=1)
    from edge_agent.estimator.kernels import build_ahead_of_time

    dirs = package_dirs()
    try:
        path = build_ahead_of_time()
        compiled = compile_bytecode(dirs)
    except OSError as exc:
        raise fail(f"{exc.filename or 'build'}: {exc.strerror}", code=1) from None
    typer.echo(f"built {path}")
    if not compiled:
        raise fail("some modules did not byte-compile (see above)", code=1)
    typer.echo(f"byte-compiled {', '.join(str(d) for d in dirs)}")


def register(app: typer.Typer) -> None:
    app.command("build-kernels")(build_kernels)
