"""Physics simulator of the friction wheel (report chapter 2) and its scenario library.

>>> scen = load_scenario("skid_pad_30mph")             # doctest: +SKIP
>>> result = simulate(scen)                             # doctest: +SKIP
>>> run_scenario(scen, Path("out/skid30"))              # doctest: +SKIP
"""

from frictionlab.sim.calibration import calibration_scenario, labels, simulate_calibration
from frictionlab.sim.engine import SimResult, Truth, simulate
from frictionlab.sim.output import read_truth, write_result
from frictionlab.sim.runner import generate_library, run_scenario
from frictionlab.sim.scenario import (
    MPH,
    SURFACE_MU,
    Scenario,
    ScenarioError,
    library_names,
    load_scenario,
    scenario_from_dict,
    scenario_from_toml,
    scenario_library,
)
from frictionlab.sim.truck import TruckParams

__all__ = [
    "MPH",
    "SURFACE_MU",
    "Scenario",
    "ScenarioError",
    "SimResult",
    "TruckParams",
    "Truth",
    "calibration_scenario",
    "generate_library",
    "labels",
    "library_names",
    "load_scenario",
    "run_scenario",
    "read_truth",
    "scenario_from_dict",
    "scenario_from_toml",
    "scenario_library",
    "simulate",
    "simulate_calibration",
    "write_result",
]
