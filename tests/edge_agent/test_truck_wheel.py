"""The truck's distribution (packages/edge-agent): a wheel with edge_agent and domain only.

Built from this tree with pip (no network: its backend, hatchling, is in the dev install),
then installed with pip into a fresh virtualenv that holds nothing else but the wheel's
dependencies. Those are exposed from this environment (each distribution of the closure of
the wheel's Requires-Dist, linked whole into the fresh site-packages) rather than downloaded:
the same packages a truck's ``pip install`` resolves, minus minutes of unpacking numpy and
scipy on every run of the suite. ``pip check`` then proves the fresh environment satisfies
the wheel's requirements, and the imports prove it holds no server, database or lab code.
"""

from __future__ import annotations

import email
import importlib.metadata as metadata
import json
import subprocess
import sys
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from tests.edge_agent.test_import_boundaries import NOT_ON_THE_TRUCK, dependency_closure
from tests.edge_agent.test_runtime_data import Drive
from tests.edge_agent.test_runtime_server import write_config

REPO = Path(__file__).resolve().parents[2]
TRUCK = REPO / "packages" / "edge-agent"
ROOT_PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]


def _pip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pip", "--disable-pip-version-check", *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("truck-dist")
    _pip("wheel", "--no-deps", "--no-index", "--no-build-isolation", "-w", str(out), str(TRUCK))
    [built] = out.glob("*.whl")
    return built


@dataclass
class TruckVenv:
    root: Path
    work: Path

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        """A program of the venv in an empty folder (nothing of this checkout on its path)."""
        return subprocess.run(
            [str(self.root / "bin" / args[0]), *args[1:]],
            cwd=self.work,
            capture_output=True,
            text=True,
            timeout=120,
        )


def _link_installed(names: set[str], site: Path) -> None:
    """Each of these distributions, as installed here, into ``site`` (its files linked)."""
    for name in sorted(names):
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:  # a requirement whose marker excludes us
            continue
        tops = {Path(str(f)).parts[0] for f in dist.files or []} - {".."}
        for top in tops:
            target = site / top
            if not target.exists():
                target.symlink_to(Path(str(dist.locate_file(top))))


@pytest.fixture(scope="module")
def truck(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> TruckVenv:
    base = tmp_path_factory.mktemp("truck")
    root = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True)
    python = str(root / "bin" / "python")
    _pip("--python", python, "install", "--no-deps", "--no-index", str(wheel))
    [site] = (root / "lib").glob("python3*/site-packages")
    _link_installed(dependency_closure(_requires(wheel)), site)
    _pip("--python", python, "check")  # every Requires-Dist of every installed dist is met
    (base / "work").mkdir()
    return TruckVenv(root, base / "work")


def _metadata(wheel: Path) -> email.message.Message:
    with zipfile.ZipFile(wheel) as z:
        [name] = [n for n in z.namelist() if n.endswith(".dist-info/METADATA")]
        return email.message_from_bytes(z.read(name))


def _requires(wheel: Path) -> list[str]:
    return list(_metadata(wheel).get_all("Requires-Dist") or [])


def _tree(package: str) -> set[str]:
    root = REPO / package
    return {
        p.relative_to(REPO).as_posix()
        for p in root.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }


def test_the_wheel_holds_edge_agent_and_domain_and_nothing_else(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    dist_info = {n for n in names if n.split("/")[0].endswith(".dist-info")}
    assert {n.split("/")[0] for n in names - dist_info} == {"edge_agent", "domain"}
    assert not any(n.startswith(("server/", "frictionlab/")) for n in names)
    # all of the two packages, the operator screen's files with them, and no bytecode
    assert names - dist_info == _tree("edge_agent") | _tree("domain")
    assert "edge_agent/operator_screen/static/index.html" in names
    assert not any(n.endswith((".pyc", ".so")) for n in names)


def test_its_metadata_is_the_truck_part_of_the_main_project(wheel: Path) -> None:
    meta = _metadata(wheel)
    assert meta["Name"] == "frictionmap-edge-agent"
    assert meta["Version"] == ROOT_PROJECT["version"]
    assert meta["Requires-Python"] == ROOT_PROJECT["requires-python"]
    want = ROOT_PROJECT["dependencies"] + ROOT_PROJECT["optional-dependencies"]["agent"]
    assert sorted(str(Requirement(r)) for r in _requires(wheel)) == sorted(
        str(Requirement(r)) for r in set(want)
    )
    names = {canonicalize_name(Requirement(r).name) for r in _requires(wheel)}
    assert names.isdisjoint({canonicalize_name(n) for n in NOT_ON_THE_TRUCK})
    with zipfile.ZipFile(wheel) as z:
        [ep] = [n for n in z.namelist() if n.endswith(".dist-info/entry_points.txt")]
        assert "edge-agent = edge_agent.cli:main" in z.read(ep).decode()


def test_edge_agent_help_on_a_truck_install(truck: TruckVenv) -> None:
    done = truck.run("edge-agent", "--help")
    assert done.returncode == 0, done.stderr
    assert "run" in done.stdout and "replay" in done.stdout


def test_the_truck_install_has_no_server_database_or_lab_code(truck: TruckVenv) -> None:
    probe = (
        "import importlib.util, json\n"
        f"print(json.dumps([n for n in {NOT_ON_THE_TRUCK!r} if importlib.util.find_spec(n)]))"
    )
    done = truck.run("python", "-c", probe)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []
    # ... while the runtime's own imports all resolve there
    done = truck.run(
        "python", "-c", "import edge_agent.runtime.build, edge_agent.commands.run, pynmea2"
    )
    assert done.returncode == 0, done.stderr


def test_a_lab_command_on_the_truck_says_the_lab_is_missing(truck: TruckVenv) -> None:
    done = truck.run("edge-agent", "validate", "--out", "report")
    assert done.returncode == 1
    assert "pip install 'frictionmap[lab]'" in done.stderr
    assert "missing frictionlab" in done.stderr
    assert "Traceback" not in done.stderr + done.stdout


def test_the_truck_drives_a_recorded_run_from_the_wheel(truck: TruckVenv) -> None:
    """``edge-agent run``: estimation, control, recording and the outbox, replaying a run."""
    run_dir = Drive(duration_s=2.0, ice_m=[(5.0, 10.0)]).write_run(truck.work / "recorded")
    cfg = write_config(truck.work, run_dir, None, None)
    done = truck.run("edge-agent", "run", "--config", str(cfg))
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["samples"] == 500 and summary["backlog_records"] > 0
    [run] = (truck.work / "truck-data" / "runs").iterdir()
    assert (run / "sensors.csv").read_text().count("\n") == 501
