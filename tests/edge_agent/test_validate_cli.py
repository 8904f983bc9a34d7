"""``edge-agent validate`` on one library scenario: report, figures, the targets' table."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from edge_agent.cli import _register, app

_register()
runner = CliRunner()


def test_validate_one_scenario_writes_report_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "val"
    res = runner.invoke(
        app,
        [
            "validate",
            "--out",
            str(out),
            "--scenario",
            "slippery_sheet_delay",
            "--method",
            "lms",
            "--method",
            "lowpass",
            "--no-heldout",
        ],
    )
    assert res.exit_code == 0, res.output
    text = (out / "report.md").read_text()
    assert "| slippery_sheet_delay | lms | 1 | 0 | 0 |" in text  # one patch, found, no alarm
    assert "| slippery_sheet_delay | lowpass |" in text
    assert (out / "slippery_sheet_delay.png").stat().st_size > 10_000
    assert (out / "slippery_sheet_delay-onset.png").is_file()
    assert "0 missed" in res.output


def test_validate_rejects_unknown_scenario_and_method(tmp_path: Path) -> None:
    res = runner.invoke(app, ["validate", "--out", str(tmp_path), "--scenario", "nope"])
    assert res.exit_code == 2 and "not a library scenario" in res.output
    res = runner.invoke(app, ["validate", "--out", str(tmp_path), "--method", "magic"])
    assert res.exit_code == 2 and "--method" in res.output


def test_validate_randomized_writes_the_table_and_compares_a_baseline(tmp_path: Path) -> None:
    out = tmp_path / "rand"
    res = runner.invoke(app, ["validate", "--out", str(out), "--randomized", "1", "--seed", "3"])
    assert res.exit_code == 0, res.output
    text = (out / "randomized.md").read_text()
    assert text.startswith("# Randomized validation") and "| missed onsets |" in text
    assert "Seed 3: 1 runs," in text and "--randomized 1 --seed 3" in text
    summary = out / "randomized-seed3.json"
    res = runner.invoke(
        app,
        [
            "validate",
            "--out",
            str(tmp_path / "again"),
            "--randomized",
            "1",
            "--seed",
            "3",
            "--baseline",
            str(summary),
        ],
    )
    assert res.exit_code == 0, res.output
    again = (tmp_path / "again" / "randomized.md").read_text()
    assert "| | this build | this build |" in again  # the baseline's column beside this one
    args = ["validate", "--out", str(tmp_path / "three"), "--randomized", "1", "--seed", "3"]
    res = runner.invoke(app, [*args, "--baseline", str(summary), "--baseline", str(summary)])
    assert res.exit_code == 0, res.output
    three = (tmp_path / "three" / "randomized.md").read_text()
    assert "| | this build | this build | this build |" in three  # oldest first, then this


def test_validate_randomized_names_a_bad_baseline(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    res = runner.invoke(
        app, ["validate", "--out", str(tmp_path), "--randomized", "1", "--baseline", str(bad)]
    )
    assert res.exit_code == 2 and "--baseline" in res.output and "bad.json" in res.output
