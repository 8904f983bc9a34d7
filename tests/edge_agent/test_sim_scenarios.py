"""Scenario files: the library, loading and its errors, and the command line."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from edge_agent.cli import _register, app
from edge_agent.runlog import open_run
from frictionlab.sim import (
    MPH,
    ScenarioError,
    generate_library,
    library_names,
    load_scenario,
    scenario_from_dict,
    scenario_from_toml,
    scenario_library,
)
from tests.edge_agent.conftest import scenario_dict

REPORT_TESTS = {
    "skid_pad_20mph",
    "skid_pad_30mph",
    "skid_pad_35mph",
    "skid_pad_40mph",
    "cold_weather_ice_patches",
    "black_ice_vs_wet",
    "weaving_dry",
    "accel_brake_0_30_0",
    "slippery_sheet_delay",
    "rough_road_bumps_45mph",
    "packed_snow",
    "mixed_route",
    "sensor_faults_stuck_accel",
    "sensor_faults_dead_accel",
}


def test_library_holds_the_report_tests() -> None:
    assert set(library_names()) == REPORT_TESTS
    assert {p.stem for p in scenario_library()} == REPORT_TESTS
    for name in library_names():
        scen = load_scenario(name)
        assert scen.name == name and scen.description


def test_skid_pad_runs_share_the_road_and_differ_in_speed() -> None:
    pads = [load_scenario(f"skid_pad_{v}mph") for v in (20, 30, 35, 40)]
    assert len({(p.road, p.seed) for p in pads}) == 1
    assert [p.speed.knots[0][1] / MPH for p in pads] == pytest.approx([20, 30, 35, 40])
    road = pads[0].road
    assert road.surfaces[0].start_m == pytest.approx(500 * 2 / 3, abs=1)
    assert [s.name for s in road.surfaces] == ["wet_asphalt", "soft_ice", "hard_ice"]


def test_cold_weather_road_has_two_75_ft_patches_300_ft_apart() -> None:
    a, b = load_scenario("cold_weather_ice_patches").road.surfaces
    assert a.end_m - a.start_m == pytest.approx(75 * 0.3048)
    assert b.start_m - a.end_m == pytest.approx(300 * 0.3048, abs=0.1)


def test_surfaces_keep_wet_asphalt_well_above_ice() -> None:
    wet = load_scenario("black_ice_vs_wet").road.surfaces[1]
    ice = load_scenario("black_ice_vs_wet").road.surfaces[0]
    assert wet.mu >= 0.65 and 0.1 <= ice.mu <= 0.3


@pytest.mark.slow
def test_whole_library_generates_readable_runs(tmp_path: Path) -> None:
    """Every library scenario and its calibration run (the time it takes: bench/sim)."""
    dirs = generate_library(tmp_path)
    for d in dirs:
        open_run(d)
        open_run(d / "calibration")
        assert (d / "truth.csv").is_file() and (d / "calibration" / "LABELS.csv").is_file()


def test_scenario_from_toml_string_with_extends() -> None:
    scen = scenario_from_toml('extends = "skid_pad_30mph"\nname = "mine"\n[speed]\nmph = 25\n')
    assert scen.name == "mine" and scen.speed.knots[0][1] == pytest.approx(25 * MPH)
    assert len(scen.road.surfaces) == 3


def test_yaml_scenario(tmp_path: Path) -> None:
    p = tmp_path / "s.yaml"
    p.write_text(
        "name: y\nroad: {start: [45.0, -93.0], length_m: 200}\nspeed: {kmh: 40}\n"
        "surface: [{name: hard_ice, start_m: 50, end_m: 80}]\n"
    )
    scen = load_scenario(p)
    assert scen.road.surfaces[0].mu == 0.15 and scen.speed.knots[0][1] == pytest.approx(40 / 3.6)


def test_truck_overrides_and_defaults() -> None:
    scen = scenario_from_dict(scenario_dict(truck={"loadcell_sign": 1, "wheel_mass_kg": 25}))
    assert scen.truck.loadcell_sign == 1 and scen.truck.wheel_mass_kg == 25.0
    assert scen.truck.vertical_load_n == 900.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"speed": {"mhp": 30}}, "[speed] mhp: unknown key (did you mean"),
        ({"speed": {}}, "[speed] give exactly one of"),
        ({"speed": {"by_distance": [[0, 30], [100, 0]]}}, "stops need 'by_time'"),
        ({"road": {"start": [45, -93]}}, "[road] length_m: is required with 'start'"),
        (
            {"road": {"start": [95, -93], "length_m": 10}},
            "[road] start: latitude must be in [-90, 90]",
        ),
        ({"road": {"length_m": 10}}, "give 'points' (a polyline) or 'start'"),
        ({"roughness": "Z"}, "[road] roughness: ISO 8608 class must be one of A-E"),
        ({"surfaces": [{"name": "moon_dust", "start_m": 1, "end_m": 2}]}, "#1 mu: is required for"),
        (
            {"surfaces": [{"name": "hard_ice", "start_m": 5, "end_m": 2}]},
            "[[surface]] #1 end_m: must be after start_m",
        ),
        (
            {
                "surfaces": [
                    {"name": "hard_ice", "start_m": 0, "end_m": 20},
                    {"name": "soft_ice", "start_m": 10, "end_m": 30},
                ]
            },
            "surface: stretches 'hard_ice' and 'soft_ice' overlap",
        ),
        ({"truck": {"loadcell_sign": 0}}, "[truck] 'loadcell_sign' must be +1 or -1"),
        ({"truck": {"wheel_mass": 3}}, "[truck] wheel_mass: unknown key (did you mean"),
        ({"truck": {"loadcell_sign": 0.5}}, "loadcell_sign: Input should be a valid integer"),
        ({"faults": {"accel_axis": "x"}}, "[faults] accel_axis: Input should be 'acc_vert_ms2'"),
        ({"start_time": "yesterday"}, "start_time: Input should be a valid datetime"),
        ({"start_time": "2009-02-10T15:00:00"}, "start_time: Input should have timezone info"),
        (
            {"weave": [{"start_m": 5, "end_m": 1, "amplitude_ms2": 1, "period_s": 2}]},
            "[[weave]] #1 end: must be after the start (5.0), got 1.0",
        ),
        ({"colour": "red"}, "colour: unknown key"),
        # numbers are numbers: not strings, not booleans
        ({"speed": {"mph": "30"}}, "[speed] mph: Input should be a valid number, got '30'"),
        ({"seed": 1.5}, "seed: Input should be a valid integer, got 1.5"),
        (
            {"surfaces": [{"name": "hard_ice", "start_m": 1, "end_m": 4, "mu": True}]},
            "[[surface]] #1 mu: Input should be a valid number, got True",
        ),
        ({"bump": [{"at_m": 3, "height_m": 0.5}]}, "[[bump]] #1 height_m: Input should be less"),
        ({"faults": {"gps_outages": [[1]]}}, "[faults] gps_outages[0][1]: Field required"),
        (
            {"road": {"points": [[45, -93], [45, -93, 1, 2]]}},
            "[road] points: [1] has 4 numbers; give [lat, lon(, elevation_m)]",
        ),
        (
            {"calibration": {"stretches": [["moon_dust", 30]]}},
            "[calibration] stretches: [0] = ['moon_dust', 30]: give the mu of surface",
        ),
        ({"speed": {"mph": 30, "kmh": 40}}, "[speed] give exactly one of mph, kmh, mps"),
    ],
)
def test_scenario_mistakes_are_named(change: dict[str, object], message: str) -> None:
    data = scenario_dict(**change)  # type: ignore[arg-type]
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data, source="s.toml")
    assert message in str(err.value)
    assert str(err.value).startswith("s.toml: ")


def test_every_mistake_is_listed_with_its_file_and_key(tmp_path: Path) -> None:
    """A file with three mistakes gets three lines, each naming the file and the key."""
    p = tmp_path / "three.toml"
    p.write_text(
        'extends = "skid_pad_30mph"\nseed = -1\n[speed]\nmph = "fast"\n'
        "[truck]\nwheel_mass_kg = 30\nwheel_mas = 3\n"
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    lines = str(err.value).splitlines()
    assert lines == [
        f"{p}: seed: Input should be greater than or equal to 0, got -1",
        f"{p}: [speed] mph: Input should be a valid number, got 'fast'",
        f"{p}: [truck] wheel_mas: unknown key (did you mean 'wheel_mass_kg'?)",
    ]


def test_a_single_table_reads_as_an_array_of_one() -> None:
    one = {"name": "hard_ice", "start_m": 50, "end_m": 80}
    assert scenario_from_dict(scenario_dict(surface=one)).road.surfaces[0].end_m == 80.0


def test_a_yaml_mistake_names_the_file_and_key(tmp_path: Path) -> None:
    p = tmp_path / "s.yaml"
    p.write_text("name: y\nroad: {start: [45.0, -93.0], length_m: 0.5}\nspeed: {kmh: 40}\n")
    with pytest.raises(ScenarioError, match=r"s.yaml: \[road\] length_m: Input should be greater"):
        load_scenario(p)


def test_extends_loop_and_missing_files(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError, match="loops back"):
        load_scenario(tmp_path / "a.toml")
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match="no scenario file or library scenario 'nope'"):
        load_scenario("nope")


def test_bad_toml_syntax(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("name = \n")
    with pytest.raises(ScenarioError, match=r"bad.toml: invalid TOML"):
        load_scenario(p)


# -- the command line ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cli() -> CliRunner:
    _register()
    return CliRunner()


def test_cli_simulate_and_plot(cli: CliRunner, tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = cli.invoke(app, ["simulate", "slippery_sheet_delay", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "slippery_sheet_delay" in res.output
    open_run(out)
    assert (out / "calibration" / "LABELS.csv").is_file()
    res = cli.invoke(app, ["plot", str(out), "--out", str(tmp_path / "p.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_list(cli: CliRunner) -> None:
    res = cli.invoke(app, ["simulate", "--list"])
    assert res.exit_code == 0 and "mixed_route" in res.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "nope", "--out", "{tmp}/r"], "no scenario file or library scenario 'nope'"),
        (["simulate", "{tmp}/bad.toml", "--out", "{tmp}/r"], "invalid TOML"),
        (
            ["simulate", "{tmp}/typo.toml", "--out", "{tmp}/r"],
            "typo.toml: [speed] mhp: unknown key (did you mean 'mph'?)",
        ),
        (
            ["validate", "--scenario", "{tmp}/typo.toml", "--out", "{tmp}/v"],
            "typo.toml: [speed] mhp: unknown key",
        ),
        (["simulate", "skid_pad_30mph"], "--out RUN is required"),
        (["simulate", "--all", "skid_pad_30mph", "--out", "{tmp}/r"], "not both"),
        (["plot", "{tmp}/missing"], "run directory does not exist"),
        (["plot", "{tmp}"], "meta.json: file not found"),
    ],
)
def test_cli_mistakes_are_messages_not_tracebacks(
    cli: CliRunner, tmp_path: Path, args: list[str], message: str
) -> None:
    (tmp_path / "bad.toml").write_text("name = [\n")
    (tmp_path / "typo.toml").write_text('extends = "skid_pad_30mph"\n[speed]\nmhp = 30\n')
    res = cli.invoke(app, [a.replace("{tmp}", str(tmp_path)) for a in args])
    assert res.exit_code == 2
    assert message in res.output
    assert (
        "Traceback" not in res.output
        and res.exception is None
        or isinstance(res.exception, SystemExit)
    )
