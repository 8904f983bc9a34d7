"""``edge-agent validate --out DIR``: the scenario library through every estimator."""

from __future__ import annotations

from pathlib import Path

import typer

from edge_agent.commands import fail, require_lab
from edge_agent.estimator.config import METHODS


def validate(
    out: Path = typer.Option(..., "--out", help="directory for report.md and its PNG figures"),
    scenario: list[str] = typer.Option(
        [], "--scenario", help="only these library scenarios (name or path); repeatable"
    ),
    method: list[str] = typer.Option([], "--method", help="only these estimators; repeatable"),
    heldout: bool = typer.Option(
        True, "--heldout/--no-heldout", help="also run every scenario on the held-out trucks"
    ),
    randomized: int = typer.Option(
        0,
        "--randomized",
        min=0,
        help="instead of the library: N randomized trucks and roads (randomized.md)",
    ),
    seed: int = typer.Option(15, "--seed", help="seed of the randomized set (15: held-out)"),
    baseline: list[Path] = typer.Option(
        [],
        "--baseline",
        help="a randomized summary JSON to show beside this build's; repeatable (oldest first)",
    ),
) -> None:
    """Simulate, calibrate, replay and score every scenario; write the validation report."""
    require_lab()
    from rich.console import Console

    if randomized:
        _validate_randomized(out, randomized, seed, baseline)
        return

    from edge_agent.calibration import CalibrationError
    from edge_agent.runlog import RunLogError
    from frictionlab.sim import load_scenario, scenario_library
    from frictionlab.sim.scenario import ScenarioError
    from frictionlab.validation.report import summarise
    from frictionlab.validation.report import validate as run_validation

    methods = list(method) or list(METHODS)
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise fail(f"--method must be one of {', '.join(METHODS)}; got {', '.join(bad)}")
    library = {p.stem: p for p in scenario_library()}
    paths: list[Path] = []
    for ref in scenario:
        if ref in library:
            paths.append(library[ref])
        elif Path(ref).is_file():
            paths.append(Path(ref))
        else:
            raise fail(f"--scenario {ref!r}: not a library scenario ({', '.join(library)}) or file")
    paths = paths or list(library.values())
    console = Console(emoji=False, soft_wrap=True)
    try:
        for p in paths:
            load_scenario(p)  # fail fast on a bad file, before the long part
        with console.status("validating") as status:
            results = run_validation(
                out,
                paths,
                methods,
                progress=lambda name: status.update(f"scenario {name}"),
                heldout=heldout,
            )
    except (ScenarioError, CalibrationError, RunLogError) as exc:
        raise fail(str(exc)) from None
    except OSError as exc:
        raise fail(f"{exc.filename or out}: {exc.strerror}") from None
    s = summarise(results)
    fa = sum(s.false_alarms_by_scenario.values())
    lat = sorted(s.lms_latencies_s)
    med = f"{1000 * lat[len(lat) // 2]:.0f} ms" if lat else "n/a"
    console.print(
        f"wrote {out / 'report.md'}: {len(results)} scenarios; lms median latency {med}, "
        f"{s.lms_misses} missed, {fa} false alarms, steady MAE {s.lms_steady_mae:.3f}",
        highlight=False,
    )


def _validate_randomized(out: Path, runs: int, seed: int, baseline: list[Path]) -> None:
    """``--randomized N``: the seeded set of :mod:`frictionlab.validation.randomized`."""
    import json

    from rich.console import Console

    from frictionlab.validation.randomized import write_randomized

    for path in baseline:
        try:
            json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise fail(f"--baseline {path}: not a readable summary JSON ({exc})") from None
    console = Console(emoji=False, soft_wrap=True)
    try:
        with console.status("validating") as status:
            s, _ = write_randomized(
                out,
                runs,
                seed,
                baseline=baseline,
                progress=lambda i: status.update(f"randomized run {i + 1} of {runs}"),
                command=f"edge-agent validate --randomized {runs} --seed {seed}"
                + "".join(f" --baseline {path}" for path in baseline)
                + f" --out {out}",
            )
    except TypeError as exc:  # a JSON that is not a summary
        names = ", ".join(str(p) for p in baseline)
        raise fail(f"--baseline {names}: {exc}") from None
    except OSError as exc:
        raise fail(f"{exc.filename or out}: {exc.strerror}") from None
    n, med, p90 = s.latency_ms["all"][:3]
    console.print(
        f"wrote {out / 'randomized.md'}: seed {seed}, {s.runs} runs, {s.onsets} onsets; "
        f"median {med or float('nan'):.0f} ms, p90 {p90 or float('nan'):.0f} ms, "
        f"{s.missed} missed, {sum(s.false_alarms.values())} false alarms, MAE {s.mae:.3f}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    """Add ``validate`` to the CLI."""
    app.command("validate")(validate)
