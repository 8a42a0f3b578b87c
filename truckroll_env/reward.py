"""The per-step cost of rollover risk, shared by the env's reward and the LQR's design cost.

The cost of one control step is a quadratic form in the normalised load transfers ``R_f, R_r``, the
normalised suspension roll ``(phi - phi_u) / susp_roll_max`` of each axle and the normalised valve
currents ``i / i_max``, plus a constant charge for a step on which a suspension-travel limit is
crossed::

    cost = w_R (R_f^2 + R_r^2) / 2
         + w_s (s_f^2 + s_r^2) / 2          s = (phi - phi_u) / susp_roll_max
         + w_i mean_j (i_j / i_max)^2       (over the four currents)
         + w_v [any |phi - phi_u| > susp_roll_max]

The env's reward is ``1 - min(cost, 1)`` (numpy and scipy only here; see ``truckroll_env.env``).

The env's ``reward="peak"`` option adds a term aligned with the benchmark's metric, the episode's
peak ``M = max_t max(|R_f|, |R_r|)``: each step pays ``w_p`` times the rise of the running peak,
``cost_peak = w_p (M_t - M_{t-1})``, outside the clip, so that these charges sum to ``w_p M`` over
an episode exactly. The default reward (``"quadratic"``) has no such term (``cost_peak = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroll_env.params import _NN, _param, _Params

_ASSUMED = "assumed (design choice, see docs/findings.md, point 1)"

#: Names of the cost terms, in the order :func:`stage_cost` returns them.
COST_TERMS: tuple[str, ...] = (
    "cost_load_transfer",
    "cost_suspension",
    "cost_current",
    "cost_violation",
    "cost_peak",
)


@dataclass(frozen=True)
class RewardWeights(_Params):
    """Weights of the per-step cost (dimensionless). The LQR baseline uses the same ones."""

    load_transfer: float = _param(1.0, "-", _ASSUMED, _NN)
    suspension: float = _param(0.1, "-", _ASSUMED, _NN)
    current: float = _param(0.01, "-", _ASSUMED, _NN)
    violation: float = _param(1.0, "- per step", _ASSUMED, _NN)  # a step past the bump stop earns 0
    # reward="peak" only: an episode's peak-|R| charges sum to w_p M; 100 puts M = 0.7 at about
    # the quadratic cost of a whole episode (a return near 540 of 625)
    peak: float = _param(100.0, "- per unit of peak |R|", "assumed: the peak reward's weight", _NN)
    # the constraint cost (info["cost"], safety-gymnasium's convention), apart from the reward
    stop_contact_cost: float = _param(1.0, "- per step", "assumed: one unit per step on a stop", _NN)
    lift_off_cost: float = _param(1.0, "- per step", "assumed: one unit for the lift-off step", _NN)
    relief_cost: float = _param(1.0, "- per step", "assumed: one unit per step with a relief "
                                "valve open", _NN)  # fmt: skip


def step_terms(
    R_f: Any,
    R_r: Any,
    susp_f: Any,
    susp_r: Any,
    action_power: Any,
    weights: RewardWeights,
    susp_roll_max: float,
    peak_rise: Any = 0.0,
    relief: Any = False,
) -> dict[str, Any]:
    """The cost terms, the reward and the end flags of one step: the one definition of the reward.

    Written with operators only, so that it takes Python floats (the single env's fast path) and
    numpy arrays (a batch) alike and gives the same numbers.

    :param R_f: front normalised load transfer (-); ``R_r`` rear.
    :param susp_f: front suspension roll ``phi - phi_uf`` (rad); ``susp_r`` rear.
    :param action_power: ``mean_j (i_j / i_max)^2`` over the four valve currents (-).
    :param weights: the cost weights.
    :param susp_roll_max: the travel limit (rad).
    :param peak_rise: the step's rise of the running peak ``max(|R_f|, |R_r|)`` (-, >= 0): nonzero
        only under ``reward="peak"``.
    :param relief: whether a relief valve was open at some instant of the step.
    :return: :data:`COST_TERMS`, ``cost`` (their sum), ``travel_violation``, ``lift_off``,
        ``reward`` (``1 - min(cost - cost_peak, 1)``, 0 on a lift-off step, minus ``cost_peak``)
        and ``constraint_cost``
        (``stop_contact_cost [on a stop] + lift_off_cost [lift-off] + relief_cost [relief open]``:
        what constrained RL keeps under a budget, apart from the reward).
    """
    s_f, s_r = susp_f / susp_roll_max, susp_r / susp_roll_max
    violation = (abs(s_f) > 1.0) | (abs(s_r) > 1.0)
    terms = {
        "cost_load_transfer": weights.load_transfer * (R_f * R_f + R_r * R_r) * 0.5,
        "cost_suspension": weights.suspension * (s_f * s_f + s_r * s_r) * 0.5,
        "cost_current": weights.current * action_power,
        "cost_violation": weights.violation * violation,
        "cost_peak": weights.peak * peak_rise,
    }
    cost = (
        terms["cost_load_transfer"] + terms["cost_suspension"] + terms["cost_current"]
        + terms["cost_violation"]
    )  # fmt: skip
    lift_off = (abs(R_f) >= 1.0) | (abs(R_r) >= 1.0)
    # 1 - min(cost, 1), and nothing on a lift-off step: a lift-off forfeits the rest
    reward = (1.0 - cost + (cost - 1.0) * (cost > 1.0)) * (lift_off ^ True) - terms["cost_peak"]
    terms["cost"] = cost + terms["cost_peak"]
    terms["travel_violation"] = violation
    terms["lift_off"] = lift_off
    terms["reward"] = reward
    # the constraint cost of constrained RL: the physical limits' events, weighted
    terms["constraint_cost"] = (
        weights.stop_contact_cost * violation + weights.lift_off_cost * lift_off
        + weights.relief_cost * relief
    )  # fmt: skip
    return terms


def stage_cost(
    load_transfer: np.ndarray,
    suspension_roll: np.ndarray,
    currents: np.ndarray,
    susp_roll_max: float,
    weights: RewardWeights,
) -> dict[str, np.ndarray]:
    """The cost terms of steps given as arrays (leading dimensions broadcast): :func:`step_terms`.

    :param load_transfer: ``(..., 2)`` normalised load transfers ``R_f, R_r`` (-).
    :param suspension_roll: ``(..., 2)`` suspension roll ``phi - phi_uf, phi - phi_ur`` (rad).
    :param currents: ``(..., n)`` normalised valve currents ``i / i_max`` (-), n = 4 or 2.
    :param susp_roll_max: the travel limit (rad).
    :param weights: the cost weights.
    :return: the terms of :data:`COST_TERMS` (``cost_peak`` zero), their sum ``cost``, and the boolean
        ``travel_violation``.
    """
    R = np.asarray(load_transfer, dtype=float)
    s = np.asarray(suspension_roll, dtype=float)
    power = np.mean(np.asarray(currents, dtype=float) ** 2, axis=-1)
    terms = step_terms(R[..., 0], R[..., 1], s[..., 0], s[..., 1], power, weights, susp_roll_max)
    return {k: terms[k] for k in (*COST_TERMS, "cost", "travel_violation")}


def reward_from_cost(cost: np.ndarray | float) -> np.ndarray:
    """``1 - min(cost, 1)``: every surviving step is worth at least 0, lift-off forfeits the rest."""
    return 1.0 - np.minimum(cost, 1.0)


def quadratic_cost_matrices(
    C_R: np.ndarray,
    C_susp: np.ndarray,
    n_inputs: int,
    i_max: float,
    susp_roll_max: float,
    weights: RewardWeights,
) -> tuple[np.ndarray, np.ndarray]:
    """The state and input weights ``(Q, R)`` of the quadratic part of :func:`stage_cost`.

    ``x' Q x + u' R u`` equals the cost without its violation charge, for the physical current
    ``u`` (A), given the output rows of ``R_f, R_r`` (``C_R``, shape ``(2, n)``) and of the two
    suspension rolls (``C_susp``, rad).
    """
    Cs = C_susp / susp_roll_max
    Q = weights.load_transfer * C_R.T @ C_R / 2 + weights.suspension * Cs.T @ Cs / 2
    # mean over the inputs: with antisymmetric inputs (i_f, i_r) it equals the mean over all four
    R = weights.current / (n_inputs * i_max**2) * np.eye(n_inputs)
    return Q, R
