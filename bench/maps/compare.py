"""Side-by-side Markdown tables of map bench results (``bench/maps/results/*.json``).

``compare.py BEFORE.json AFTER.json [--step N]``: per query the p95 and the server CPU per
request before and after, with each run's load average. ``compare.py --growth SMALL.json
LARGE.json``: the CPU per request at two sizes and its growth (LARGE / SMALL).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def _step(path: Path, index: int) -> dict[str, Any]:
    return json.loads(path.read_text())["steps"][index]


def _load(step: dict[str, Any]) -> str:
    a, b = step["load_average"]
    return f"{a[0]:.1f} → {b[0]:.1f}"


def _cell(v: float | None) -> str:
    return "–" if v is None else f"{v:g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("first", type=Path)
    ap.add_argument("second", type=Path)
    ap.add_argument("--step", type=int, nargs=2, default=(-1, -1), help="step index in each")
    ap.add_argument("--growth", action="store_true", help="CPU growth from first to second")
    args = ap.parse_args()
    a, b = _step(args.first, args.step[0]), _step(args.second, args.step[1])
    n_a, n_b = a["counts"]["observations"], b["counts"]["observations"]
    print(
        f"{args.first.name} ({n_a:,} obs, load {_load(a)}), "
        f"{args.second.name} ({n_b:,} obs, load {_load(b)})\n"
    )
    if args.growth:
        print("| query | CPU ms (first) | CPU ms (second) | growth | p95 ms (second) |")
        print("|---|---:|---:|---:|---:|")
    else:
        print("| query | before p95 | before CPU | after p95 | after CPU |")
        print("|---|---:|---:|---:|---:|")
    for query, t in b["timings"].items():
        s = a["timings"].get(query)
        if args.growth:
            cpu0 = s and s["cpu_ms"]
            growth = f"{t['cpu_ms'] / cpu0:.2f}×" if cpu0 and t["cpu_ms"] else "–"
            print(
                f"| {query} | {_cell(cpu0)} | {_cell(t['cpu_ms'])} | {growth} "
                f"| {_cell(t['p95_ms'])} |"
            )
        else:
            before = (s["p95_ms"], s["cpu_ms"]) if s else (None, None)
            print(
                f"| {query} | {_cell(before[0])} | {_cell(before[1])} "
                f"| {_cell(t['p95_ms'])} | {_cell(t['cpu_ms'])} |"
            )


if __name__ == "__main__":
    main()
