"""End-to-end cost of ``edge-agent replay`` on a 30-minute run, start-up included.

    .venv/bin/python bench/estimator/bench_replay_command.py --out docs/validation/bench-replay.md
    .venv/bin/python bench/estimator/bench_replay_command.py --baseline /tmp/old  # A/B

Writes the synthetic run of :mod:`bench_estimator` (``--minutes``, 250 Hz, 1 Hz GPS), then
runs the command ``--repeats`` times in a fresh process each and reports wall and CPU
seconds (the child's user + system time, and each), the best and the median, and what a fresh
interpreter spends importing what the command needs (the command line, ``numba`` and
the compiled loops, the command itself). Target (issue 15): under 1.8 s wall for 30 min.

``--baseline DIR`` also runs the command from another source tree (``git archive REV
edge_agent frictionlab domain | tar -x -C DIR``), alternating with this one so both see
the same load: on a shared machine that is the only fair before/after.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_estimator import RATE_HZ, T0, meta, nmea, synthetic  # noqa: E402

from edge_agent.estimator.kernels import KERNELS_ENV  # noqa: E402
from edge_agent.runlog import RunWriter  # noqa: E402

IMPORTS = {
    "numpy": "import numpy",
    "typer, pydantic (the command line)": "import typer, pydantic",
    "numba": "import numba",
    "compiled loops (AOT build where current, else numba cache)": (
        "import edge_agent.estimator.kernels"
    ),
    "replay command, all of it": "import frictionlab.replay, edge_agent.estimator.chains, "
    "edge_agent.estimator.kernels, edge_agent.commands.replay",
}


FROM_TREE = (
    "import sys\n"
    "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]\n"
    "sys.path.insert(0, sys.argv[1])\n"
    "sys.argv = ['edge-agent', *sys.argv[2:]]\n"
    "from edge_agent.cli import main\n"
    "main()\n"
)
"""``python -c FROM_TREE DIR ARGS``: the command line of the source tree DIR (not the
installed one)."""


def _child_times_s(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Wall, user and system seconds of one child process (and whatever it waited for)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime, after.ru_stime - before.ru_stime


def _child_cpu_s(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one child process."""
    wall, user, system = _child_times_s(cmd, env)
    return wall, user + system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--baseline", default=None, help="source tree to compare with (A/B)")
    args = ap.parse_args()
    exe = str(Path(sys.executable).with_name("edge-agent"))
    aot = _aot_is_built()
    block = synthetic(args.minutes)
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        with RunWriter(run_dir, meta()) as w:
            w.sensors.write_block(block)
            w.gps.write_all(nmea(T0, int(len(block) / RATE_HZ)))
        replay = ["replay", str(run_dir), "--out", str(Path(tmp) / "out")]
        jit = {**os.environ, KERNELS_ENV: "jit"}
        commands: dict[str, tuple[list[str], dict[str, str] | None]] = {
            f"this tree, loops {'built ahead of time' if aot else 'from numba (no AOT build)'}": (
                [exe, *replay],
                None,
            ),
        }
        if aot:
            commands["this tree, loops from numba (FRICTIONMAP_KERNELS=jit)"] = (
                [exe, *replay],
                jit,
            )
        if args.baseline is not None:
            baseline = [sys.executable, "-c", FROM_TREE, args.baseline, *replay]
            commands[f"baseline {args.baseline}"] = (baseline, None)
        for cmd, env in commands.values():  # untimed: numba compiles a tree's loops first
            subprocess.run(cmd, check=True, capture_output=True, env=env)
        load_before = os.getloadavg()[0]
        runs: dict[str, list[tuple[float, float, float]]] = {label: [] for label in commands}
        for _ in range(args.repeats):  # alternating: each sees the same load
            for label, (cmd, env) in commands.items():
                runs[label].append(_child_times_s(cmd, env))
    imports = {
        name: min(_child_cpu_s([sys.executable, "-c", code])[1] for _ in range(3))
        for name, code in IMPORTS.items()
    }
    bare = min(_child_cpu_s([sys.executable, "-c", "pass"])[1] for _ in range(3))
    load = os.getloadavg()[0]
    current, modules = _bytecode_current()
    lines = [
        f"`edge-agent replay` on a synthetic {args.minutes:g}-minute run ({len(block)} samples), "
        f"{args.repeats} fresh processes; load average {load_before:.1f} before, {load:.1f} "
        f"after, on {os.cpu_count()} shared cores; current bytecode for {current} of this "
        f"tree's {modules} modules (the others compile at each start).",
        "",
        *[line for label, r in runs.items() for line in _table(r, args.minutes, label)],
        f"Import cost in a fresh interpreter (CPU s, best of 3, minus a bare start of "
        f"{bare:.2f} s):",
        "",
        "| import | CPU [s] |",
        "| --- | ---: |",
        *[f"| {name} | {max(cpu - bare, 0.0):.2f} |" for name, cpu in imports.items()],
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")


def _aot_is_built() -> bool:
    """Whether a fresh process gets the loops' current ahead-of-time build."""
    probe = "from edge_agent.estimator import kernels; print(kernels._AOT is not None)"
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True)
    return out.stdout.strip() == b"True"


def _bytecode_current() -> tuple[int, int]:
    """How many of the project's modules have current bytecode, of how many
    (``edge-agent build-kernels`` writes it; an editable install under
    PYTHONDONTWRITEBYTECODE has none, so every start compiles them)."""
    from edge_agent.commands.build_kernels import package_dirs

    sources = [p for d in package_dirs() for p in d.rglob("*.py")]
    return sum(_pyc_matches(p) for p in sources), len(sources)


def _pyc_matches(source: Path) -> bool:
    """Whether the import system would load ``source`` from its ``__pycache__`` (the
    bytecode's recorded source mtime and size, as importlib checks them)."""
    cached = Path(importlib.util.cache_from_source(str(source)))
    try:
        head = cached.read_bytes()[:16]
    except OSError:
        return False
    if len(head) < 16 or head[:4] != importlib.util.MAGIC_NUMBER:
        return False
    if int.from_bytes(head[4:8], "little"):  # hash-based bytecode: taken as current
        return True
    st = source.stat()
    return (
        int.from_bytes(head[8:12], "little") == int(st.st_mtime) & 0xFFFFFFFF
        and int.from_bytes(head[12:16], "little") == st.st_size & 0xFFFFFFFF
    )


def _table(runs: list[tuple[float, float, float]], minutes: float, label: str) -> list[str]:
    walls, cpus = [w for w, _, _ in runs], [u + s for _, u, s in runs]
    users, systems = [u for _, u, _ in runs], [s for _, _, s in runs]
    return [
        f"| {label} | best | median |",
        "| --- | ---: | ---: |",
        f"| wall [s] | {min(walls):.2f} | {statistics.median(walls):.2f} |",
        f"| CPU [s] | {min(cpus):.2f} | {statistics.median(cpus):.2f} |",
        f"| of it user / system [s] | {min(users):.2f} / {min(systems):.2f} | "
        f"{statistics.median(users):.2f} / {statistics.median(systems):.2f} |",
        f"| x real time (CPU) | {60 * minutes / min(cpus):.0f} | "
        f"{60 * minutes / statistics.median(cpus):.0f} |",
        "",
    ]


if __name__ == "__main__":
    main()
