"""Applicator control: where material lands, and when to switch so it lands on the ice."""

from domain.landing import DROP_HEIGHT_DEFAULT_M, LandingModel
from edge_agent.control.controller import (
    Advisory,
    ApplicatorCommand,
    ApplicatorController,
    ControlInput,
    ControllerConfig,
    ControlOutput,
    FinishedPatch,
    KnownIceAhead,
    ManualMode,
    Switch,
    Zone,
)

__all__ = [
    "DROP_HEIGHT_DEFAULT_M",
    "Advisory",
    "ApplicatorCommand",
    "ApplicatorController",
    "ControlInput",
    "ControlOutput",
    "ControllerConfig",
    "FinishedPatch",
    "KnownIceAhead",
    "LandingModel",
    "ManualMode",
    "Switch",
    "Zone",
]
