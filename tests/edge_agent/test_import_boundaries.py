"""What the truck's program loads: no server, database, web-page, plotting or lab code.

A truck installs ``frictionmap[agent]`` only (pyproject.toml), so an import of any of
these from the runtime would fail there; and each costs start-up time and memory (numba
alone ~150 MB). Checked in a fresh interpreter, where ``sys.modules`` is what the
imports really pulled in, and statically over the source for the lab.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

NOT_ON_THE_TRUCK = (
    "fastapi",
    "sqlalchemy",
    "geoalchemy2",
    "psycopg",
    "alembic",
    "folium",
    "matplotlib",
    "numba",
    "server",
    "frictionlab",
)
LAB_COMMANDS = {"calibrate", "coverage", "plot", "replay", "simulate", "validate"}


def _loaded(code: str, names: tuple[str, ...]) -> list[str]:
    probe = f"{code}\nimport sys\nprint(' '.join(n for n in {names!r} if n in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", probe], cwd=REPO, check=True, capture_output=True, text=True
    )
    return out.stdout.split()


@pytest.mark.parametrize(
    "code",
    [
        "import edge_agent.runtime.agent, edge_agent.runtime.build, edge_agent.runtime.fleet",
        "import edge_agent.operator_screen, edge_agent.outbox, edge_agent.uplink",
        # what `edge-agent run` builds: the sim source too (the demo's trucks)
        "from edge_agent.commands import run",
    ],
)
def test_the_agent_runtime_loads_nothing_the_truck_does_not_install(code: str) -> None:
    assert _loaded(code, NOT_ON_THE_TRUCK) == []


def test_the_command_list_loads_no_numerics() -> None:
    """``edge-agent --help`` registers every command: none may import numpy or the lab."""
    code = "import edge_agent.cli as cli\ncli._register()"
    assert _loaded(code, ("numpy", "scipy", "pydantic", "httpx", *NOT_ON_THE_TRUCK)) == []


def test_the_batch_path_still_compiles_its_loops() -> None:
    """The other side of the lazy import: replaying a block does load the kernels."""
    code = (
        "import numpy as np\n"
        "from edge_agent.estimator.lms import LmsCanceller\n"
        "c = LmsCanceller()\n"
        "c.run(np.zeros(64), np.zeros(64))"
    )
    assert _loaded(code, ("numba",)) == ["numba"]


def _imports(tree: ast.Module) -> list[tuple[str, bool]]:
    """(module, at module level) for every import in a parsed file."""
    top = {id(node) for node in tree.body}
    found: list[tuple[str, bool]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.append((node.module, id(node) in top))
    return found


def test_the_truck_code_never_imports_the_lab_or_the_server() -> None:
    """Only the lab commands import the lab, and only inside the command function."""
    bad = []
    for path in sorted((REPO / "edge_agent").rglob("*.py")):
        rel = path.relative_to(REPO)
        lab_command = rel.parent == Path("edge_agent/commands") and path.stem in LAB_COMMANDS
        for module, top_level in _imports(ast.parse(path.read_text(encoding="utf-8"))):
            root = module.split(".")[0]
            if root == "server" or (root == "frictionlab" and (top_level or not lab_command)):
                bad.append(f"{rel}: imports {module}")
    assert bad == []
