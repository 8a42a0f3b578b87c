"""The tandem-axle (6x4) truck with active anti-roll actuators: the plant below the simulator.

The 14-DOF truck of "Ride comfort and roll characteristics of tandem-axled trucks"
(:mod:`truckroll_env.ride`) in its rolling-tyre form, with an ESVH actuator pair per axle (the
actuator of Vu Van Dinh et al., "Research on building a general model of active anti-roll
system in trucks", 2026), as a plant the simulator core can step (``docs/tandem.md``):

- :mod:`~truckroll_env.tandem.sizing`: the actuators and bump stops sized for this truck;
- :mod:`~truckroll_env.tandem.plant`: :class:`TandemPlant`, the continuous plant with named
  states, inputs, disturbances and outputs, steady states and bump-stop contact modes;
- :mod:`~truckroll_env.tandem.discrete`: exact discretisation at the control period, the road
  on an internal grid (first-order hold), the step as one matrix;
- :mod:`~truckroll_env.tandem.road`: the per-episode ISO 8608 road table of the six paths;
- :mod:`~truckroll_env.tandem.comfort`: ISO 2631-1 weightings as state-space filters, the
  running weighted r.m.s. and the total value;
- ``python -m truckroll_env.tandem {sizing,modes,steady,comfort,hold}``: the reference figures.
"""

from truckroll_env.tandem.plant import (
    ACTUATORS,
    DISTURBANCE_NAMES,
    INPUT_NAMES,
    STATE_NAMES,
    TandemPlant,
)

__all__ = ["ACTUATORS", "DISTURBANCE_NAMES", "INPUT_NAMES", "STATE_NAMES", "TandemPlant"]
