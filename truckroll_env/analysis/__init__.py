"""The seed paper's analyses (seed 000, sections 4.1-4.2), as commands and functions.

* :mod:`truckroll_env.analysis.frequency`: responses from the steering angle to each actuator's
  force, load flow, spool travel and current, and to roll, load transfer and lateral acceleration,
  open loop (zero current) and LQR closed loop, by python-control (seed Fig. 4-5).
* :mod:`truckroll_env.analysis.dlc`: the double lane change through the env, its path in the plane
  and the actuator time responses (seed Fig. 6-8), passive / zero current / LQR compared.

Run ``python -m truckroll_env.analysis frequency --out DIR`` or ``... dlc --out DIR``.

A tool layer: it closes loops with the baselines of :mod:`agents`, imported inside the functions
that need them. ``import truckroll_env`` does not import this sub-package.
"""
