"""What the truck's program loads: no server, database, web-page, plotting or lab code.

A truck installs ``frictionmap[agent]`` only (pyproject.toml), so an import of any of
these from the runtime would fail there; and each costs start-up time and memory (numba
alone ~150 MB). Checked in a fresh interpreter, where ``sys.modules`` is what the
imports really pulled in, and statically over the source for the lab.
"""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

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
USED_WHEN_PRESENT = {
    "setuptools": "its .pth hook (_distutils_hack) runs in every interpreter",
    "charset-normalizer": "httpx decodes with it when it is installed",
    "click": "httpx loads its own command line when click is installed",
}
"""Loaded here (the dev install has them) but optional to what loads them."""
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


def test_the_agents_estimator_runs_without_scipy_signal() -> None:
    """scipy.signal is 77 MB resident: the truck builds and steps every chain without it."""
    code = (
        "from edge_agent.estimator import make_estimator, METHODS\n"
        "from edge_agent.runlog import ApplicatorMeta, RunMeta\n"
        "meta = RunMeta('t', 250.0, 6.0, 900.0, 6.0, ApplicatorMeta('zero_velocity', 0.25))\n"
        "for m in METHODS:\n"
        "    e = make_estimator(m, meta)\n"
        "    for i in range(300):\n"
        "        e.step(i / 250.0, -700.0, 0.1, 0.0, 0.0)"
    )
    assert _loaded(code, ("scipy.signal", "scipy.linalg", "scipy.stats")) == []


def test_the_command_list_loads_no_numerics() -> None:
    """``edge-agent --help`` registers every command: none may import numpy or the lab."""
    code = "import edge_agent.cli as cli\ncli._register()"
    assert _loaded(code, ("numpy", "scipy", "pydantic", "httpx", *NOT_ON_THE_TRUCK)) == []


def test_the_batch_path_still_compiles_its_loops() -> None:
    """The other side of the lazy import: replaying a block does load the kernels
    (numba's, or their ahead-of-time build: tests/edge_agent/test_estimator_kernels_aot.py)."""
    code = (
        "import numpy as np\n"
        "from edge_agent.estimator.lms import LmsCanceller\n"
        "c = LmsCanceller()\n"
        "c.run(np.zeros(64), np.zeros(64))"
    )
    kernels = "edge_agent.estimator.kernels"
    assert _loaded(code, (kernels,)) == [kernels]


def dependency_closure(requirements: list[str]) -> set[str]:
    """The distributions these requirements install, with theirs (as installed here)."""
    seen: set[str] = set()
    todo = [Requirement(r) for r in requirements]
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        if name in seen:
            continue
        seen.add(name)
        try:
            subs = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue
        for text in subs:
            sub = Requirement(text)
            wanted = req.extras or {""}
            if sub.marker is None or any(sub.marker.evaluate({"extra": e}) for e in wanted):
                todo.append(sub)
    return seen


def test_a_replay_loads_neither_scipy_signal_nor_scipy_linalg() -> None:
    """The batch chain filters in compiled loops: scipy.signal (~1.1 s) and scipy.linalg
    (numba's BLAS probe, ~0.3 s) stay out of a replay's start-up (issue 15)."""
    code = (
        "import numpy as np\n"
        "import edge_agent.commands.replay, frictionlab.replay\n"
        "from edge_agent.estimator import make_estimator\n"
        "class M: sample_rate_hz = 250.0; vertical_load_n = 900.0\n"
        "n = 2000; t = np.arange(n) / 250.0; rng = np.random.default_rng(1)\n"
        "est = make_estimator('lms', M(), None)\n"
        "est.run(t, -800 + rng.normal(size=n), rng.normal(size=n), rng.normal(size=n))"
    )
    assert _loaded(code, ("scipy.signal", "scipy.linalg")) == []


def test_what_the_agent_imports_comes_with_the_agent_extra() -> None:
    """Every distribution the truck's runtime loads is installed by ``frictionmap[agent]``."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    allowed = dependency_closure(
        project["dependencies"] + project["optional-dependencies"]["agent"]
    )
    probe = (
        "import json, sys, importlib.metadata as m\n"
        "import edge_agent.commands.run, edge_agent.runtime.build, edge_agent.runtime.fleet\n"
        "import edge_agent.runtime.agent, edge_agent.operator_screen\n"
        "dists = m.packages_distributions()\n"
        "top = {n.split('.')[0] for n in sys.modules} - set(sys.stdlib_module_names)\n"
        "print(json.dumps(sorted({d for n in top for d in dists.get(n, [])})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], cwd=REPO, check=True, capture_output=True, text=True
    )
    loaded = {canonicalize_name(d) for d in json.loads(out.stdout)}
    loaded -= {"frictionmap", *USED_WHEN_PRESENT}
    assert loaded, "the probe found no third-party distributions at all"
    assert sorted(loaded - allowed) == []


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
