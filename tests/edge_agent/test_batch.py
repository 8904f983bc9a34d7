"""A replay's process settings (edge_agent/batch.py) and the bytecode step of
``edge-agent build-kernels``: what they change, measured in fresh interpreters."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import edge_agent.batch
from edge_agent.cli import _register, app
from edge_agent.commands.build_kernels import PACKAGES, compile_bytecode, package_dirs
from tests.edge_agent.test_replay_cli import _write

REPO = Path(__file__).resolve().parents[2]

CHURN = (
    "import resource, sys\n"
    "import numpy as np\n"
    "from edge_agent.batch import keep_freed_memory\n"
    "if sys.argv[1] == 'keep':\n"
    "    assert keep_freed_memory()\n"
    "before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
    "for _ in range(20):  # a replay's blocks: a dozen 2 MB arrays alive at once, then freed\n"
    "    arrays = [np.ones(250_000) for _ in range(12)]\n"
    "    del arrays\n"
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)\n"
)


def _page_faults(mode: str) -> int:
    out = subprocess.run(
        [sys.executable, "-c", CHURN, mode], cwd=REPO, check=True, capture_output=True, text=True
    )
    return int(out.stdout)


def test_kept_memory_is_not_faulted_in_again_block_after_block() -> None:
    """20 blocks of 24 MB: glibc's default returns them to the kernel each time (~6000
    page faults a block); kept, only the first block faults its pages in."""
    default, kept = _page_faults("default"), _page_faults("keep")
    pages_per_block = 12 * 250_000 * 8 // 4096
    assert default > 10 * pages_per_block
    assert kept < 2 * pages_per_block
    assert kept < default / 5


def test_the_replay_command_keeps_freed_memory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The command sets it before the run (here recorded, not set: this is pytest's process)."""
    calls: list[str] = []
    monkeypatch.setattr(edge_agent.batch, "keep_freed_memory", lambda: calls.append("set"))
    _write(tmp_path / "run", 21, 8.0, (3.0, 5.0))
    _register()
    res = CliRunner().invoke(app, ["replay", str(tmp_path / "run"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert calls == ["set"]
    assert (tmp_path / "o" / "mu.csv").stat().st_size > 0


PROBE = "import sys; sys.path.insert(0, sys.argv[1]); import pkg.mod; print(pkg.mod.VALUE)"


def _import_verbose(root: Path) -> subprocess.CompletedProcess[str]:
    """Import ``pkg.mod`` from ``root`` in a fresh interpreter that writes no bytecode."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run(
        [sys.executable, "-v", "-c", PROBE, str(root)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )


def test_bytecode_is_written_and_read_where_the_interpreter_writes_none(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    mod = pkg / "mod.py"
    mod.write_text("VALUE = 1\n")
    before = _import_verbose(tmp_path)
    assert f"code object from {mod}" in before.stderr  # compiled from source, each time
    assert not (pkg / "__pycache__").exists()

    assert compile_bytecode([pkg])
    after = _import_verbose(tmp_path)
    assert f"matches {mod}" in after.stderr and f"code object from {mod}" not in after.stderr
    assert after.stdout.strip() == "1"

    # a source edited after the build is compiled again, not run from the stale bytecode
    mod.write_text("VALUE = 22\n")
    os.utime(mod, (mod.stat().st_atime, mod.stat().st_mtime + 5))
    edited = _import_verbose(tmp_path)
    assert edited.stdout.strip() == "22"
    assert f"code object from {mod}" in edited.stderr


def test_a_module_that_does_not_compile_is_reported(tmp_path: Path) -> None:
    (tmp_path / "bad.py").write_text("def (:\n")
    assert not compile_bytecode([tmp_path])


def test_the_build_covers_the_packages_a_replay_imports() -> None:
    assert [d.name for d in package_dirs()] == list(PACKAGES)
    assert all((d / "__init__.py").is_file() for d in package_dirs())
