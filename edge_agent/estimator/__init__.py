"""The friction estimator: the report's chapter-2 signal chain, causal, sample by sample.

Stages (one module each): :mod:`lowpass`, :mod:`xcorr`, :mod:`lms`, :mod:`maneuver`,
:mod:`bqmf`, :mod:`detector`, :mod:`decision`, :mod:`health`; the chains that join them
in :mod:`chains` and the factory :func:`make_estimator`.
"""

from edge_agent.estimator.chains import Estimate, EstimateBatch, FrictionEstimator
from edge_agent.estimator.config import METHODS, EstimatorConfig
from edge_agent.estimator.decision import Switch
from edge_agent.estimator.factory import make_estimator

__all__ = [
    "METHODS",
    "Estimate",
    "EstimateBatch",
    "EstimatorConfig",
    "FrictionEstimator",
    "Switch",
    "make_estimator",
]
