"""The loops' ahead-of-time build (numba's pycc) gives numba's numbers, without numba.

Built once into a temporary directory (about a minute: pycc and the C compiler) and
chosen with ``FRICTIONMAP_KERNELS=DIR``; the numba side with ``FRICTIONMAP_KERNELS=jit``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from edge_agent.estimator.kernels import build_ahead_of_time
from tests.edge_agent.test_replay_cli import _write
from tests.edge_agent.test_replay_imports import replay_in_fresh_process

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def aot_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("kernels_aot")
    assert build_ahead_of_time(directory).is_file()
    return directory


def _replay(run: Path, out: Path, kernels: str) -> list[str]:
    """Replay with the loops from ``kernels``: whether numba was loaded, and the loops' type."""
    return replay_in_fresh_process(
        run,
        out,
        "'numba' in sys.modules, "
        "type(sys.modules['edge_agent.estimator.kernels'].lms4_loop).__name__",
        kernels,
    )


def test_the_build_replays_byte_for_byte_as_numba_does(tmp_path: Path, aot_dir: Path) -> None:
    _write(tmp_path / "run", 21, 20.0, (6.0, 11.0))
    jit = _replay(tmp_path / "run", tmp_path / "jit", "jit")
    aot = _replay(tmp_path / "run", tmp_path / "aot", str(aot_dir))
    assert jit == ["True", "CPUDispatcher"]
    assert aot == ["False", "builtin_function_or_method"]  # no numba in the process
    for name in ("mu.csv", "events.csv"):
        assert (tmp_path / "aot" / name).read_bytes() == (tmp_path / "jit" / name).read_bytes()
    assert (tmp_path / "jit" / "events.csv").read_text().count("applicator_on") >= 1


def test_a_build_of_other_source_is_not_used(tmp_path: Path, aot_dir: Path) -> None:
    """Its name carries the source's hash: a build left from before an edit is ignored."""
    stale = tmp_path / "stale"
    stale.mkdir()
    for built in aot_dir.iterdir():
        (stale / built.name.replace("_kernels_aot_", "_kernels_aot_0")).write_bytes(
            built.read_bytes()
        )
    _write(tmp_path / "run", 21, 4.0, (1.0, 2.0))
    assert _replay(tmp_path / "run", tmp_path / "out", str(stale)) == ["True", "CPUDispatcher"]


def test_build_kernels_without_a_compiler_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from typer.testing import CliRunner

    from edge_agent.cli import _register, app

    _register()
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty directory: no cc, no gcc
    res = CliRunner().invoke(app, ["build-kernels"])
    assert res.exit_code == 1
    assert "no C compiler found" in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
