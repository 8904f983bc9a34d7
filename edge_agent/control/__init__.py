"""Applicator control: where material lands, and when to switch so it lands on the ice."""

from edge_agent.control.controller import (
    Advisory,
    ApplicatorCommand,
    ApplicatorController,
    ControlInput,
    ControllerConfig,
    ControlOutput,
    FinishedPatch,
    ManualMode,
    Switch,
    Zone,
)
from edge_agent.control.landing import DROP_HEIGHT_DEFAULT_M, LandingModel

__all__ = [
    "DROP_HEIGHT_DEFAULT_M",
    "Advisory",
    "ApplicatorCommand",
    "ApplicatorController",
    "ControlInput",
    "ControlOutput",
    "ControllerConfig",
    "FinishedPatch",
    "LandingModel",
    "ManualMode",
    "Switch",
    "Zone",
]
