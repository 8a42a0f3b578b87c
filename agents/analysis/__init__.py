"""The seed paper's analyses (Vu Van Dinh et al. 2026, sections 4.1-4.2), as commands and functions.

* :mod:`agents.analysis.frequency`: responses from the steering angle to each actuator's
  force, load flow, spool travel and current, and to roll, load transfer and lateral acceleration,
  open loop (zero current) and LQR closed loop, by python-control (seed Fig. 4-5).
* :mod:`agents.analysis.dlc`: the double lane change through the env, its path in the plane
  and the actuator time responses (seed Fig. 6-8), passive / zero current / LQR compared.

Run ``python -m agents.analysis frequency --out DIR`` or ``... dlc --out DIR``.

It lives beside the controllers because it closes loops with them (LQR, LQR-FF); the env package
``truckroll_env`` imports no controller.
"""
