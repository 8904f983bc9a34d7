"""The truck program's footprint: CLI start-up time, what it imports, its memory (RSS).

    .venv/bin/python bench/agent/bench_agent_footprint.py --seconds 60

1. ``edge-agent --help`` and ``frictionmap --help``: best of 5 starts, wall clock and the
   child's CPU time (the latter unaffected by other load; target: under 0.5 s each);
2. the heavy packages a fresh interpreter loads with the agent's runtime and its ``run``
   command (target: none of fastapi, sqlalchemy, psycopg, folium, matplotlib, numba);
3. ``edge-agent run`` on the simulator in real time with the operator screen and the
   outbox running (no server): the resident set size sampled every second from
   ``/proc/PID/status``; the steady state is the largest value after the first 10 s
   (target: under 120 MB).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
HEAVY = ("fastapi", "sqlalchemy", "psycopg", "folium", "matplotlib", "numba", "llvmlite")
SCENARIO = ROOT / "frictionlab" / "scenarios" / "cold_weather_ice_patches.toml"


def help_time_s(command: str, runs: int = 5) -> tuple[float, float]:
    """Best wall-clock and best CPU (user + system) seconds of ``command --help``."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(runs):
        t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([str(BIN / command), "--help"], check=True, capture_output=True)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, c1.ru_utime - c0.ru_utime + c1.ru_stime - c0.ru_stime)
    return best, best_cpu


def heavy_imports() -> list[str]:
    code = (
        "import sys, edge_agent.cli, edge_agent.commands.run, edge_agent.runtime.build;"
        f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return out.stdout.split()


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def agent_rss(seconds: float, port: int) -> tuple[float, float, list[float]]:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "truck.toml"
        cfg.write_text(
            f'[truck]\nid = "plow-rss"\n[sensors]\nsource = "sim"\nscenario = "{SCENARIO}"\n'
            f'[storage]\ndir = "{tmp}/agent"\n'
            f"[screen]\nenabled = true\nport = {port}\n"
        )
        proc = subprocess.Popen(
            [str(BIN / "edge-agent"), "run", "--config", str(cfg), "--duration", str(seconds)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        samples: list[float] = []
        t0 = time.monotonic()
        while proc.poll() is None:
            value = rss_mb(proc.pid)
            if value is not None:
                samples.append(value)
            time.sleep(1.0)
        elapsed = time.monotonic() - t0
        if proc.returncode != 0:
            raise SystemExit(f"edge-agent run failed with {proc.returncode}")
    steady = samples[10:] or samples
    return max(steady), elapsed, samples


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--port", type=int, default=8499, help="the operator screen's port")
    args = ap.parse_args()
    for command in ("edge-agent", "frictionmap"):
        wall, cpu = help_time_s(command)
        print(f"{command + ' --help':20s} {wall:.2f} s wall, {cpu:.2f} s CPU (best of 5)")
    print(f"heavy packages imported by the agent's run path: {heavy_imports() or 'none'}")
    steady, elapsed, samples = agent_rss(args.seconds, args.port)
    print(
        f"edge-agent run (sim, screen, outbox) for {elapsed:.0f} s: steady RSS "
        f"{steady:.0f} MB (max after 10 s), peak {max(samples):.0f} MB; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )


if __name__ == "__main__":
    main()
