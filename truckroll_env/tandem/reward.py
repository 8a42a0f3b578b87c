"""The per-step cost of TruckRollTandem-v0: rollover risk against ride comfort, one weight between.

One control step costs::

    cost = w_R mean_i R_i^2                         (i = 1, 2, 3: each axle's load transfer)
         + w_c a_v,k^2                              a_v,k^2 = sum_a (k_a a_w,a(t_k))^2
         + w_s mean_p (e_p / e_max,p)^2             (p = the six wheel paths' spring travel)
         + w_i mean_j (i_j / i_max)^2               (the normalised action's mean square)
         + w_v [any |e_p| > e_max,p]                (a step on a bump stop)

``a_w,a(t_k)`` are the ISO 2631-1 frequency-weighted seat accelerations at the step's end (axes
``y`` (W_d), ``z`` (W_k), roll (W_e), factors ``k_a`` 1, 1, 0.63 m/rad), so that the comfort
terms of an episode of ``K`` steps sum to ``w_c K a_v^2``, the square of the ISO 2631-1 total
value ``a_v`` over the episode, exactly: the reward's comfort part is the standard's metric. The
reward is ``1 - min(cost, 1)``, 0 on the step a wheel lifts off (``max_i |R_i| >= 1``): every
surviving step is worth at least nothing, as in ``TruckRoll-v0``.

The constraint cost (constrained RL's ``info["cost"]``, apart from the reward) is that of
``TruckRoll-v0``: ``stop_contact_cost [on a stop] + lift_off_cost [lift-off] + relief_cost
[a relief valve open]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroll_env.params import _NN, _param, _Params

_ASSUMED = "assumed (design choice, as TruckRoll-v0's RewardWeights)"

#: the cost terms, in the order :func:`tandem_step_terms` returns them
TANDEM_COST_TERMS: tuple[str, ...] = (
    "cost_load_transfer",
    "cost_comfort",
    "cost_suspension",
    "cost_current",
    "cost_violation",
)


@dataclass(frozen=True)
class TandemRewardWeights(_Params):
    """Weights of the per-step cost of ``TruckRollTandem-v0`` (the LQR designs read the same).

    ``comfort`` is the documented trade between rollover risk and comfort: 0.02 s^4/m^2 puts the
    closed valves' ride on a class C road at 80 km/h (``a_v`` about 3.5 m/s^2 over y, z, roll)
    at a mean cost of 0.25 per step, against a load transfer of 0.5 on every axle.
    """

    load_transfer: float = _param(1.0, "-", _ASSUMED, _NN)
    comfort: float = _param(0.02, "s^4/m^2", "assumed: the rollover-comfort trade (see docstring)",
                            _NN)  # fmt: skip
    suspension: float = _param(0.1, "-", _ASSUMED, _NN)
    current: float = _param(0.01, "-", _ASSUMED, _NN)
    violation: float = _param(1.0, "- per step", _ASSUMED, _NN)
    stop_contact_cost: float = _param(1.0, "- per step", "assumed: one unit per step on a stop", _NN)
    lift_off_cost: float = _param(1.0, "- per step", "assumed: one unit for the lift-off step", _NN)
    relief_cost: float = _param(1.0, "- per step", "assumed: one unit per step with a relief "
                                "valve open", _NN)  # fmt: skip


def tandem_step_terms(
    R: np.ndarray,
    travel_ratio: np.ndarray,
    weighted: np.ndarray,
    factors: np.ndarray,
    action_power: np.ndarray,
    weights: TandemRewardWeights,
    relief: np.ndarray,
) -> dict[str, np.ndarray]:
    """The cost terms, the reward and the end flags of one step of N trucks.

    :param R: ``(N, 3)`` the axles' normalised load transfers (-).
    :param travel_ratio: ``(N, 6)`` each wheel path's spring travel over its stop's travel (-).
    :param weighted: ``(N, n_axes)`` the ISO 2631-1 weighted seat accelerations (m/s^2, rad/s^2).
    :param factors: ``(n_axes,)`` their factors ``k`` (1, or m/rad).
    :param action_power: ``(N,)`` the normalised action's mean square (-).
    :param weights: the weights.
    :param relief: ``(N,)`` a relief valve was open at some instant of the step.
    :return: :data:`TANDEM_COST_TERMS`, ``cost`` (their sum), ``comfort_sq`` (``a_v,k^2``),
        ``travel_violation``, ``lift_off``, ``reward`` and ``constraint_cost``, each ``(N,)``.
    """
    scaled = weighted * factors
    comfort_sq = _row_sum(scaled * scaled)
    violation = (np.abs(travel_ratio) > 1.0).any(axis=1)
    terms = {
        "cost_load_transfer": weights.load_transfer * _row_sum(R * R) / R.shape[1],
        "cost_comfort": weights.comfort * comfort_sq,
        "cost_suspension": weights.suspension * _row_sum(travel_ratio * travel_ratio)
        / travel_ratio.shape[1],
        "cost_current": weights.current * action_power,
        "cost_violation": weights.violation * violation,
    }
    cost = sum(terms[name] for name in TANDEM_COST_TERMS)
    lift_off = (np.abs(R) >= 1.0).any(axis=1)
    terms["cost"] = cost
    terms["comfort_sq"] = comfort_sq
    terms["travel_violation"] = violation
    terms["lift_off"] = lift_off
    terms["reward"] = (1.0 - np.minimum(cost, 1.0)) * ~lift_off
    terms["constraint_cost"] = (weights.stop_contact_cost * violation
                                + weights.lift_off_cost * lift_off
                                + weights.relief_cost * relief)  # fmt: skip
    return terms


def _row_sum(a: np.ndarray) -> np.ndarray:
    """Each row's sum, column by column in order: the same bits for one truck as for many
    (numpy's reductions may add in another order for another shape)."""
    total = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        total += a[:, k]
    return total


def action_power(actions: np.ndarray) -> np.ndarray:
    """``(N,)``: the mean square of each row of normalised actions, added in order."""
    return _row_sum(actions * actions) / actions.shape[1]


def check_weights(weights: Any) -> TandemRewardWeights:
    """``weights`` if it is a :class:`TandemRewardWeights`, else a ``ValueError`` naming it."""
    if not isinstance(weights, TandemRewardWeights):
        raise ValueError(f"reward_weights must be a TandemRewardWeights, got {weights!r}")
    return weights


__all__ = ["TANDEM_COST_TERMS", "TandemRewardWeights", "action_power", "check_weights",
           "tandem_step_terms"]
