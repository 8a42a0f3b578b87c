"""The one linear-program builder of the bounds: the scaled plant, the rows, the solve, the sizes.

Every bound (:mod:`agents.bounds.clairvoyant`, :mod:`agents.bounds.preview`,
:mod:`agents.bounds.relief_clip`) optimises current sequences on the env's antisymmetric 10-state
plant (common-mode current moves no vehicle state, so ``i_fl = -i_f``, ``i_fr = i_f`` loses
nothing and halves the inputs) in scaled variables, ``x = S xs`` and ``u = i_max a``: the physical
states span ten orders of magnitude (pressures ~1e7 Pa, spool travels ~1e-3 m), the scaled ones
are of order one. This module writes once what they share:

* :func:`scaled_plant`: the discrete plant, its outputs ``R_f, R_r, s_f, s_r`` and the scales;
* :func:`output_rows`: the peak rows ``+-R(xs) - z <= 0`` and the travel rows
  ``+-s(xs) <= limit`` of one block of states;
* :func:`bound_pressures`: the relief constraint ``|dP| <= P_s`` as bounds of the pressure columns;
* :func:`solve`: HiGHS through ``scipy.optimize.linprog``, with simplex where the interior point
  meets numerical trouble;
* :class:`LPStats`: the size, times and status every result reports.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
import scipy.sparse as sp

from truckroll_env import simulation as sim
from truckroll_env.model import AXLE_STATE_NAMES, TruckModel, state_index
from truckroll_env.params import VehicleParams

#: Relative margin kept under ``P_s`` by the relief constraint and under the travel limit, so that
#: solver tolerance (~1e-9) and the float32 actions of a replay never open the env's relief valve
#: nor count as a bump-stop violation in the env.
RELIEF_MARGIN = 1e-6
#: Default weight of the tie-break cost: this times the L1 norm of the normalised currents (summed
#: over the four actuators and all steps) is added to the peak.
TIE_BREAK = 1e-6
HIGHS_METHODS = ("highs-ipm", "highs-ds", "highs")

#: states of the antisymmetric model
N_STATES = len(AXLE_STATE_NAMES)
#: the columns of its pressures ``dP_f, dP_r`` among its states
PRESSURES = tuple(state_index(("dP_f", "dP_r"), AXLE_STATE_NAMES).tolist())


def axle_scales(config: sim.EnvConfig, vehicle: VehicleParams | None = None) -> np.ndarray:
    """The LP's variable scales of the antisymmetric states: the observation scales by name.

    :param config: the env configuration (its actuator and, by default, its vehicle).
    :param vehicle: the vehicle whose lift-off roll scales the axle rolls (default: the config's).
    """
    scales = sim.state_scales(config)
    if vehicle is not None:
        scales["phi_uf"], scales["phi_ur"] = vehicle.liftoff_axle_roll
    return np.array([scales[name] for name in AXLE_STATE_NAMES])


@dataclass(frozen=True, eq=False)
class ScaledPlant:
    """The antisymmetric plant in the scaled variables ``x = S xs``, ``u = i_max a``.

    ``xs_{k+1} = As xs_k + Bs a_k + ws delta_k`` (``a`` the normalised current of one axle,
    ``delta`` the steering held over the step), outputs ``y = Cs xs``.

    :param S: the scale of each state (its SI unit), ``(10,)``.
    :param As: scaled state matrix; ``Bs`` input matrix, ``(10, 2)``; ``ws`` steering column.
    :param Cs: the outputs ``R_f, R_r, s_f, s_r`` (``s = phi - phi_u``, rad) per scaled state.
    :param C: the same per physical state.
    """

    S: np.ndarray
    As: np.ndarray
    Bs: np.ndarray
    ws: np.ndarray
    Cs: np.ndarray
    C: np.ndarray


def scaled_plant(
    model: TruckModel, config: sim.EnvConfig, vehicle: VehicleParams | None = None
) -> ScaledPlant:
    """The discrete antisymmetric plant of ``model`` at ``config.dt``, scaled.

    :param model: the 14-state plant with actuators (an episode's ``plant.model``).
    :param config: the env configuration (dt, actuator).
    :param vehicle: whose lift-off roll scales the axle rolls (:func:`axle_scales`).
    :raises RuntimeError: if ``R`` or the suspension roll had a direct feedthrough (the rows read
        the outputs from the state alone).
    """
    reduced = model.antisymmetric()
    Ad, Bd1, Bd2 = reduced.discretize(config.dt)
    C, D1, D2 = reduced.output_matrix(["R_f", "R_r", "susp_roll_f", "susp_roll_r"])
    if np.any(D1) or np.any(D2):  # pragma: no cover - a model change would break the LP's timing
        raise RuntimeError("R and suspension roll must be functions of the state alone")
    S = axle_scales(config, vehicle)
    return ScaledPlant(
        S=S,
        As=Ad * S[None, :] / S[:, None],
        Bs=Bd2 * config.actuator.i_max / S[:, None],
        ws=Bd1[:, 0] / S,
        Cs=C * S[None, :],
        C=C,
    )


def output_rows(
    Cs: np.ndarray, limit: float | None, blocks: int
) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """The peak and travel rows of ``blocks`` blocks of scaled states.

    Per block: ``+-R_{f,r}(xs) - z <= 0`` (the peak variable ``z`` carries the ``-1``) and, with a
    limit, ``+-s_{f,r}(xs) <= limit (1 - RELIEF_MARGIN)``.

    :param Cs: the scaled outputs (:attr:`ScaledPlant.Cs`).
    :param limit: the travel limit ``susp_roll_max`` (rad), or None without one.
    :param blocks: the number of state blocks (steps, or tree nodes).
    :return: the rows on the states, ``(blocks * 2 n_out, blocks * 10)``; the column of one
        block's rows on its peak variable, ``(2 n_out, 1)``; one block's right-hand side.
    """
    out_rows = Cs if limit is not None else Cs[:2]
    n_out = out_rows.shape[0]
    G = sp.kron(sp.eye(blocks), sp.csr_matrix(np.vstack([out_rows, -out_rows])), format="csr")
    z_col = np.zeros((2 * n_out, 1))
    z_col[[0, 1, n_out, n_out + 1], 0] = -1.0  # the R rows (not the travel rows) carry -z
    b_row = np.zeros(2 * n_out)
    if limit is not None:
        b_row[[2, 3, n_out + 2, n_out + 3]] = limit * (1.0 - RELIEF_MARGIN)
    return G, z_col, b_row


def bound_pressures(
    lower: np.ndarray, upper: np.ndarray, start: int, stop: int, P_s: float, S: np.ndarray
) -> None:
    """Bound the pressure columns of the state blocks in ``lower[start:stop]``, ``upper[...]``
    to ``|dP| <= P_s (1 - RELIEF_MARGIN)``: the relief valves never open.

    :param start: the first state column; the blocks of :data:`N_STATES` columns follow.
    :param stop: one past the last state column.
    :param P_s: the relief pressure (Pa); ``S`` the state scales.
    """
    relief = P_s * (1.0 - RELIEF_MARGIN)
    for j in PRESSURES:
        lower[start + j : stop : N_STATES] = -relief / S[j]
        upper[start + j : stop : N_STATES] = relief / S[j]


def check_options(tie_break: Any, method: Any) -> None:
    """:raises ValueError: a tie-break weight that is not a finite number >= 0, or an unknown
    HiGHS method."""
    if method not in HIGHS_METHODS:
        raise ValueError(f"unknown method {method!r}; valid: {', '.join(HIGHS_METHODS)}")
    if not (isinstance(tie_break, (int, float)) and math.isfinite(tie_break) and tie_break >= 0):
        raise ValueError(f"tie_break must be a finite number >= 0, got {tie_break!r}")


def check_positive(name: str, value: Any) -> float:
    """``value`` as a positive finite float; :raises ValueError: naming ``name`` otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def solve(
    cost: np.ndarray,
    A_ub: sp.csr_matrix,
    b_ub: np.ndarray,
    A_eq: sp.csr_matrix,
    b_eq: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    method: str,
) -> tuple[Any, float]:
    """``linprog`` (HiGHS) of ``min cost x`` with ``A_ub x <= b_ub``, ``A_eq x = b_eq``,
    ``lower <= x <= upper``; where the interior point meets numerical trouble (status 4, met on
    large relaxed-relief trees), simplex, its message saying so.

    :return: scipy's result and the wall time of the solve (s).
    """
    t0 = time.perf_counter()
    res = scipy.optimize.linprog(
        cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
        bounds=np.column_stack([lower, upper]), method=method,
    )  # fmt: skip
    if res.status == 4 and method == "highs-ipm":
        res = scipy.optimize.linprog(
            cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
            bounds=np.column_stack([lower, upper]), method="highs-ds",
        )  # fmt: skip
        res.message = f"highs-ipm failed (status 4), highs-ds: {res.message}"
    return res, time.perf_counter() - t0


@dataclass(frozen=True, eq=False)
class LPStats:
    """What every bound reports of its linear program.

    :param n_variables: LP columns; ``n_equalities``, ``n_inequalities`` its rows.
    :param build_time: wall time of assembling the LP (s); ``solve_time`` of ``linprog`` (s).
    :param status: HiGHS status (0: optimal); ``message`` its text.
    """

    n_variables: int
    n_equalities: int
    n_inequalities: int
    build_time: float
    solve_time: float
    status: int
    message: str
