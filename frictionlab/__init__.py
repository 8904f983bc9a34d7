"""The lab: what studies the truck's software rather than runs on the truck.

The friction-wheel simulator and its scenario library (:mod:`frictionlab.sim`,
``frictionlab/scenarios/``), replay of a run log through the estimator's batch path
(:mod:`frictionlab.replay`), the validation report (:mod:`frictionlab.validation`),
calibration fitting (:mod:`frictionlab.fitting`), the applicator coverage model
(:mod:`frictionlab.coverage`) and run plots (:mod:`frictionlab.plot`).

Installed with ``pip install frictionmap[lab]``. The lab imports the truck's code
(``edge_agent``: the estimator, run logs, the landing model); the truck's runtime never
imports the lab (the ``edge-agent`` lab commands load it when they run).
"""
