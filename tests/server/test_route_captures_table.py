"""The route-geometry table in docs/maps.md is what bench/maps/route_captures.py makes."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_docs_table_matches_the_script() -> None:
    spec = importlib.util.spec_from_file_location(
        "route_captures", ROOT / "bench" / "maps" / "route_captures.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    made = mod.table([*mod.capture_rows(), mod.gpx_row(), *mod.synthetic_rows()])
    doc = (ROOT / "docs" / "maps.md").read_text(encoding="utf-8")
    block = doc.split(mod.START, 1)[1].split(mod.END, 1)[0].strip("\n")
    assert block == made.strip("\n"), "re-run bench/maps/route_captures.py --write"
