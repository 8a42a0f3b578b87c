"""The truck without actuators: the baseline that has no controller at all.

:func:`simulate_passive` drives the passive truck (6 states,
:meth:`truckroll_env.model.TruckModel.passive`) with the env's steering samples, so that the
evaluation can put "passive" beside the policies. It has no policy because it has no input. It is
*not* closed valves (:class:`agents.controllers.policy.ZeroCurrentPolicy`): with the valves
closed the actuators act as a stiff, leaking hydraulic anti-roll bar (``docs/model.md``).

>>> from truckroll_env.manoeuvres import make_manoeuvre
>>> run = simulate_passive(make_manoeuvre("dlc", 0.02, 80 / 3.6), dt=0.02, steps=500)
>>> sorted(run)[:4], run["t"].shape
(['R_f', 'R_r', 'a_y', 'delta_f'], (501,))
"""

from __future__ import annotations

from typing import Any

import numpy as np

from truckroll_env.manoeuvres import Manoeuvre
from truckroll_env.model import TruckModel, simulate
from truckroll_env.params import VehicleParams

#: outputs of :func:`simulate_passive`, besides ``t`` and ``delta_f``
PASSIVE_OUTPUTS: tuple[str, ...] = ("R_f", "R_r", "phi", "a_y", "susp_roll_f", "susp_roll_r")


def simulate_passive(
    manoeuvre: Manoeuvre,
    dt: float,
    steps: int,
    vehicle: VehicleParams | None = None,
    variant: str = "consistent",
) -> dict[str, Any]:
    """The truck without actuators driven by the env's steering, stopped at lift-off like the env.

    The steering is sampled at ``t_k = k dt`` and held over step k (zero-order hold), as the env
    does; the outputs at ``t_k`` use the steering sample ``delta_f(t_k)`` (``a_y`` has a direct
    feedthrough from it), as the env's ``info`` does. The run stops after the first sample with
    ``max(|R_f|, |R_r|) >= 1`` (the env terminates there: the linear model is invalid past it).

    :param manoeuvre: the steering manoeuvre (its speed is the truck's speed, m/s).
    :param dt: sample time (s).
    :param steps: number of steps (the episode length; 500 at the default 10 s and 0.02 s).
    :param vehicle: truck parameters (default :class:`VehicleParams`).
    :param variant: model variant, ``"consistent"`` or ``"published"``.
    :return: time histories ``t`` (s), ``delta_f`` (rad), ``R_f``, ``R_r`` (-), ``phi`` (rad),
        ``a_y`` (m/s^2), ``susp_roll_f``, ``susp_roll_r`` (rad), each of length ``n + 1`` for
        the ``n <= steps`` steps run; ``lift_off`` (bool), ``lift_off_time`` (s, or None),
        ``peak_load_transfer`` (peak ``max(|R_f|, |R_r|)``, -) and ``steps`` (``n``).
    :raises ValueError: on a non-positive ``steps`` or ``dt``, or a bad vehicle or variant.
    """
    if not isinstance(manoeuvre, Manoeuvre):
        raise ValueError(f"manoeuvre must be a Manoeuvre, got {type(manoeuvre).__name__}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    model = TruckModel.passive(manoeuvre.speed, vehicle=vehicle, variant=variant)
    t = np.arange(steps + 1) * float(dt)  # discretize() validates dt below
    delta = np.asarray(manoeuvre.steering(t), dtype=float)
    x = simulate(model, dt, delta[:steps])
    C, D1, _ = model.output_matrix(PASSIVE_OUTPUTS)
    y = x @ C.T + delta[:, None] * D1[:, 0]
    peak = np.max(np.abs(y[:, :2]), axis=1)
    lifted = np.flatnonzero(peak >= 1.0)
    n = int(lifted[0]) if lifted.size else steps
    result: dict[str, Any] = {"t": t[: n + 1], "delta_f": delta[: n + 1]}
    for k, name in enumerate(PASSIVE_OUTPUTS):
        result[name] = y[: n + 1, k]
    result["lift_off"] = bool(lifted.size)
    result["lift_off_time"] = float(t[n]) if lifted.size else None
    result["peak_load_transfer"] = float(peak[: n + 1].max())
    result["steps"] = n
    return result
