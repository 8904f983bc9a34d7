"""The friction estimator: the report's chapter-2 signal chain, causal, sample by sample.

Stages (one module each): :mod:`lowpass`, :mod:`xcorr`, :mod:`lms`, :mod:`maneuver`,
:mod:`bqmf`, :mod:`detector`, :mod:`decision`, :mod:`health`; the chains that join them
in :mod:`chains` and the factory :func:`make_estimator`.

The names below are loaded on first use (PEP 562), so ``from edge_agent.estimator.config
import METHODS`` (a command's ``--help``) does not pull in numpy and scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from edge_agent.estimator.chains import Estimate, EstimateBatch, FrictionEstimator
    from edge_agent.estimator.config import METHODS, EstimatorConfig
    from edge_agent.estimator.decision import Decision
    from edge_agent.estimator.factory import make_estimator

_WHERE = {
    "Estimate": "chains",
    "EstimateBatch": "chains",
    "FrictionEstimator": "chains",
    "METHODS": "config",
    "EstimatorConfig": "config",
    "Decision": "decision",
    "make_estimator": "factory",
}

__all__ = [
    "METHODS",
    "Decision",
    "Estimate",
    "EstimateBatch",
    "EstimatorConfig",
    "FrictionEstimator",
    "make_estimator",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
