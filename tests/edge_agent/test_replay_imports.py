"""What ``edge-agent replay`` loads: nothing it does not use (issue 15: its start-up time).

Run in a fresh interpreter, through the command line itself, where ``sys.modules`` is
what the whole command really pulled in.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from edge_agent.commands.replay import _progress_bar
from edge_agent.estimator.kernels import KERNELS_ENV
from tests.edge_agent.test_replay_cli import _write

REPO = Path(__file__).resolve().parents[2]

NOT_IN_A_REPLAY = {
    "pyproj": "geodesics are made on first use; RMC fixes carry speed and course",
    "rich": "the closing line is plain text",
    "tqdm": "no progress bar when stderr is not a terminal",
    "cffi": "numba's probe of cffi is skipped (kernels.py)",
    "pycparser": "cffi's C parser, with it",
    "scipy": "numba's BLAS probe is skipped, the filters are compiled loops",
    "compileall": "build-kernels' bytecode step imports it in the build, not at registration",
}


def replay_in_fresh_process(run: Path, out: Path, report: str, kernels: str = "jit") -> list[str]:
    """Run ``edge-agent replay RUN --out OUT`` in a fresh interpreter with the loops from
    ``kernels`` (``KERNELS_ENV``); the words the expressions ``report`` printed after it."""
    probe = (
        "import sys\n"
        f"sys.argv = ['edge-agent', 'replay', {str(run)!r}, '--out', {str(out)!r}]\n"
        "from edge_agent.cli import main\n"
        "try:\n"
        "    main()\n"
        "except SystemExit as exc:\n"
        "    assert not exc.code, exc.code\n"
        f"print('LOADED', {report})\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        env={**os.environ, KERNELS_ENV: kernels},
    )
    assert "samples" in res.stdout, res.stdout + res.stderr
    (last,) = [line for line in res.stdout.splitlines() if line.startswith("LOADED")]
    return last.split()[1:]


def _replay_loads(run: Path, out: Path, names: list[str]) -> list[str]:
    """Which of ``names`` the replay loaded, on numba's path (its probes are the question)."""
    return replay_in_fresh_process(run, out, f"*[n for n in {names!r} if n in sys.modules]")


def test_a_replay_loads_none_of_what_it_does_not_use(tmp_path: Path) -> None:
    _write(tmp_path / "run", 21, 8.0, (3.0, 5.0))
    names = [*NOT_IN_A_REPLAY, "numba", "pynmea2"]
    loaded = _replay_loads(tmp_path / "run", tmp_path / "out", names)
    assert (tmp_path / "out" / "mu.csv").stat().st_size > 0
    assert [n for n in loaded if n in NOT_IN_A_REPLAY] == []
    assert loaded == ["numba", "pynmea2"]  # the probe sees what the replay does use


def test_a_gga_only_replay_still_measures_with_pyproj(tmp_path: Path) -> None:
    """The other side of the lazy import: GGA fixes get their speed from pyproj's Geod."""
    _write(tmp_path / "run", 21, 8.0, (3.0, 5.0))
    nmea = tmp_path / "run" / "gps.nmea"
    nmea.write_text("".join(s for s in nmea.read_text().splitlines(True) if "GGA" in s))
    assert "pyproj" in _replay_loads(tmp_path / "run", tmp_path / "out", ["pyproj"])


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_progress_bar_is_shown(monkeypatch: pytest.MonkeyPatch) -> None:
    """The other side of the lazy tqdm: a terminal still gets its bar."""
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with contextlib.ExitStack() as stack:
        update = _progress_bar(stack, 1000)
        assert update is not None
        update(500)
    assert "/1.00k" in term.getvalue() and "sample/s" in term.getvalue()
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with contextlib.ExitStack() as stack:
        assert _progress_bar(stack, 1000) is None
