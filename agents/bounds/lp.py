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
* :func:`step_rows`: the dynamics of every block of states from its parent block, and the
  pressures at the interior sub-step instants of every step (the instants at which the env
  decides whether a relief valve opens), with, for the relaxed-relief form, a relief flow per
  sub-step;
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
from truckroll_env.model import AXLE_MAP, AXLE_STATE_NAMES, TruckModel, state_index, zoh
from truckroll_env.params import VehicleParams

#: Relative margin kept under ``P_s`` by the relief constraint and under the travel limit, so that
#: solver tolerance (~1e-9) and the float32 actions of a replay never open the env's relief valve
#: nor count as a bump-stop violation in the env.
RELIEF_MARGIN = 1e-6
#: Default weight of the tie-break cost: this times the L1 norm of the normalised currents (summed
#: over the four actuators and all steps) is added to the peak.
TIE_BREAK = 1e-6
HIGHS_METHODS = ("highs-ipm", "highs-ds", "highs")

#: Bound (in ``P_s`` per sub-step) of the relaxed-relief form's relief flow: the pressure change
#: one sub-step's relief flow makes on its own. The env's relief flow is whatever holds a pressure
#: at the setting, bounded by the valve's and the piston's flows; every solve checks that no
#: optimum reaches this box (so that it is the optimum without the box too).
RELIEF_BOX = 20.0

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
    :param substeps: ``K``, the env's ``valve_substeps``: the sub-steps of a control step.
    :param Phi: ``(K - 1, 2, 10)`` the scaled pressures ``dP_f, dP_r`` at the interior sub-step
        instants ``t_k + j dt / K`` (``j = 1 .. K - 1``) per scaled state at ``t_k`` (the exact
        zero-order hold over ``j dt / K``); ``Gam`` ``(K - 1, 2, 2)`` per normalised current,
        ``gam`` ``(K - 1, 2)`` per rad of steering held over the step.
    :param Q_end: ``(K, 10, 2)`` the scaled state at the step's end per unit relief flow held over
        sub-step ``i`` (``i = 0 .. K - 1``), in the relaxed-relief form's units: one unit of flow
        over a sub-step changes that pressure by ``P_s`` on its own.
    :param Q_int: ``(K - 1, K, 2, 2)`` the scaled pressures at interior instant ``j`` per unit
        relief flow held over sub-step ``i`` (zero for ``i >= j``: a flow acts only after it).
    """

    S: np.ndarray
    As: np.ndarray
    Bs: np.ndarray
    ws: np.ndarray
    Cs: np.ndarray
    C: np.ndarray
    substeps: int
    Phi: np.ndarray
    Gam: np.ndarray
    gam: np.ndarray
    Q_end: np.ndarray
    Q_int: np.ndarray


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
    i_max = config.actuator.i_max
    K = int(config.valve_substeps)
    h = config.dt / K
    P = list(PRESSURES)
    # the pressures at the interior sub-step instants: the exact ZOH over j h, as the env's step
    # product samples them (truckroll_env.dynamics.step_matrix)
    Phi = np.zeros((K - 1, 2, N_STATES))
    Gam = np.zeros((K - 1, 2, 2))
    gam = np.zeros((K - 1, 2))
    for j in range(1, K):
        Aj, B1j, B2j = reduced.discretize(j * h)
        Phi[j - 1] = (Aj * S[None, :] / S[:, None])[P]
        Gam[j - 1] = (B2j * i_max / S[:, None])[P]
        gam[j - 1] = (B1j[:, 0] / S)[P]
    # a relief flow into each reduced pressure, held over one sub-step (the relaxed form): the
    # extra inflow input of the model's hydraulic system, projected as the currents are
    A_h, B_h = model.hydraulic_system()
    inflow = AXLE_MAP.projection @ B_h[:, 5:9] @ AXLE_MAP.expansion  # (10, 2)
    if not np.allclose(AXLE_MAP.projection @ A_h @ AXLE_MAP.lift_matrix, reduced.A,
                       rtol=1e-9, atol=1e-9 * np.abs(reduced.A).max()):  # fmt: skip
        raise RuntimeError("the hydraulic system does not reduce to the antisymmetric model")
    Ah, Bq = zoh(reduced.A, inflow, h)
    Gq = Bq / S[:, None]  # scaled state per m^3/s held over a sub-step
    unit = np.array([Gq[P[0], 0], Gq[P[1], 1]])  # its own pressure's change per m^3/s
    Gq = Gq / unit[None, :]  # one unit: a change of P_s (one scaled unit) on its own
    Ahs = Ah * S[None, :] / S[:, None]
    powers = [np.eye(N_STATES)]
    for _ in range(K):
        powers.append(Ahs @ powers[-1])
    Q_end = np.stack([powers[K - 1 - i] @ Gq for i in range(K)])
    Q_int = np.zeros((K - 1, K, 2, 2))
    for j in range(1, K):
        for i in range(j):
            Q_int[j - 1, i] = (powers[j - 1 - i] @ Gq)[P]
    return ScaledPlant(
        S=S,
        As=Ad * S[None, :] / S[:, None],
        Bs=Bd2 * i_max / S[:, None],
        ws=Bd1[:, 0] / S,
        Cs=C * S[None, :],
        C=C,
        substeps=K,
        Phi=Phi,
        Gam=Gam,
        gam=gam,
        Q_end=Q_end,
        Q_int=Q_int,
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
    lower: np.ndarray,
    upper: np.ndarray,
    start: int,
    stop: int,
    P_s: float,
    S: np.ndarray,
    fraction: float = 1.0 - RELIEF_MARGIN,
) -> None:
    """Bound the pressure columns of the state blocks in ``lower[start:stop]``, ``upper[...]``
    to ``|dP| <= fraction P_s`` (default ``P_s (1 - RELIEF_MARGIN)``: the relief valves never
    open).

    :param start: the first state column; the blocks of :data:`N_STATES` columns follow.
    :param stop: one past the last state column.
    :param P_s: the relief pressure (Pa); ``S`` the state scales.
    :param fraction: the bound in ``P_s`` (:func:`relief_limit`).
    """
    relief = P_s * fraction
    for j in PRESSURES:
        lower[start + j : stop : N_STATES] = -relief / S[j]
        upper[start + j : stop : N_STATES] = relief / S[j]


@dataclass(frozen=True, eq=False)
class StepRows:
    """The equality rows of the dynamics of ``M`` blocks (steps, or tree nodes), by column group.

    Rows: per block its 10 state rows, then ``2 (K - 1)`` interior-pressure rows. Columns: the
    blocks' states ``xs`` (``M 10``), their normalised currents ``a`` (``M 2``: the caller puts
    ``+U`` on ``a+`` and ``-U`` on ``a-``), the interior pressures ``p`` (``M 2 (K - 1)``, scaled
    by ``P_s``) and, in the relaxed-relief form, the relief flows ``r`` (``M 2 K``).

    :param X: rows on ``xs``; ``U`` on ``a``; ``Pint`` on ``p``; ``R`` on ``r`` (or None).
    :param b: the right-hand side (the steering's terms).
    """

    X: sp.csr_matrix
    U: sp.csr_matrix
    Pint: sp.csr_matrix
    R: sp.csr_matrix | None
    b: np.ndarray

    @property
    def n_interior(self) -> int:
        """Interior-pressure columns (``M 2 (K - 1)``)."""
        return int(self.Pint.shape[1])

    @property
    def n_relief(self) -> int:
        """Relief-flow columns (0 without relief)."""
        return 0 if self.R is None else int(self.R.shape[1])


def step_rows(
    plant: ScaledPlant, parent: np.ndarray, steering: np.ndarray, relief: bool = False
) -> StepRows:
    """The dynamics of every block from its parent, and its step's interior pressures.

    Block ``g`` holds the state at the end of its step, its current ``a_g`` and steering ``w_g``
    (held over the step); its step starts from the state of block ``parent[g]`` (``-1``: from
    rest, ``xs = 0``). Rows, per block:

    * ``xs_g - As xs_parent - Bs a_g [- sum_i Q_end[i] r_g,i] = ws w_g`` (10 rows);
    * ``p_g,j - Phi_j xs_parent - Gam_j a_g [- sum_{i<j} Q_int[j,i] r_g,i] = gam_j w_g``,
      ``j = 1 .. K - 1`` (2 rows each): the pressures at the instants ``t + j dt / K``, which
      :func:`bound_pressures` then bounds like the step ends' (:func:`interior_bounds`).

    A chain (one episode) is ``parent = [-1, 0, 1, ...]``.

    :param plant: the scaled plant (:func:`scaled_plant`), its sub-steps ``K`` the env's.
    :param parent: ``(M,)`` ints, each block's parent block or -1.
    :param steering: ``(M,)`` the steering held over each block's step (rad).
    :param relief: add the relaxed-relief form's relief flow per sub-step (``r``, ``2 K`` per
        block, in ``P_s`` per sub-step: :data:`RELIEF_BOX`).
    """
    parent = np.asarray(parent, dtype=np.int64)
    M, n, K = parent.size, N_STATES, plant.substeps
    child = np.flatnonzero(parent >= 0)
    Par = sp.csr_matrix((np.ones(child.size), (child, parent[child])), shape=(M, M))
    n_int = 2 * (K - 1)
    # state rows
    X_state = sp.eye(M * n, format="csr") - sp.kron(Par, sp.csr_matrix(plant.As), format="csr")
    U_state = -sp.kron(sp.eye(M), sp.csr_matrix(plant.Bs), format="csr")
    # interior pressure rows (2 per interior instant)
    Phi = plant.Phi.reshape(n_int, n)
    Gam = plant.Gam.reshape(n_int, 2)
    X_int = -sp.kron(Par, sp.csr_matrix(Phi), format="csr")
    U_int = -sp.kron(sp.eye(M), sp.csr_matrix(Gam), format="csr")
    I_int = sp.eye(M * n_int, format="csr")
    w = np.asarray(steering, dtype=float)
    b = np.concatenate([(w[:, None] * plant.ws[None, :]), (w[:, None] * plant.gam.reshape(1, -1))],
                       axis=1)  # fmt: skip
    # order the rows block by block: [10 state rows, n_int interior rows] per block
    order = _interleave(M, n, n_int)
    X = sp.vstack([X_state, X_int], format="csr")[order]
    U = sp.vstack([U_state, U_int], format="csr")[order]
    Pint = sp.vstack([sp.csr_matrix((M * n, M * n_int)), I_int], format="csr")[order]
    R = None
    if relief:
        Q_end = np.concatenate(list(plant.Q_end), axis=1)  # (10, 2 K): [r_0, r_1, ...]
        Q_int = plant.Q_int.transpose(0, 2, 1, 3).reshape(n_int, 2 * K)
        R = sp.vstack([-sp.kron(sp.eye(M), sp.csr_matrix(Q_end), format="csr"),
                       -sp.kron(sp.eye(M), sp.csr_matrix(Q_int), format="csr")],
                      format="csr")[order]  # fmt: skip
    return StepRows(X=X, U=U, Pint=Pint, R=R, b=b.reshape(-1))


def _interleave(M: int, n: int, n_int: int) -> np.ndarray:
    """The row order that puts block ``g``'s ``n`` state rows and ``n_int`` interior rows together
    (the stacked rows hold all state rows first)."""
    state = np.arange(M * n).reshape(M, n)
    interior = M * n + np.arange(M * n_int).reshape(M, n_int)
    return np.hstack([state, interior]).reshape(-1)


def interior_bounds(
    lower: np.ndarray, upper: np.ndarray, start: int, stop: int, P_s_scaled: float
) -> None:
    """Bound the interior-pressure columns ``lower[start:stop]`` to ``+-P_s_scaled``."""
    lower[start:stop], upper[start:stop] = -P_s_scaled, P_s_scaled


def relief_limit(relaxed: bool) -> float:
    """The pressure bound of a form, in ``P_s``: just under it with the valves shut (so that a
    replay never opens one), exactly ``P_s`` in the relaxed form (a floor: the env's relief holds
    the pressure at exactly ``P_s``)."""
    return 1.0 if relaxed else 1.0 - RELIEF_MARGIN


def check_relief_box(r: np.ndarray) -> None:
    """:raises RuntimeError: if an optimum's relief flow reaches :data:`RELIEF_BOX` (then it is
    not the optimum of the form without the box)."""
    if r.size and np.abs(r).max() > RELIEF_BOX * (1.0 - 1e-6):
        raise RuntimeError(
            f"the relaxed optimum's relief flow reaches the box RELIEF_BOX = {RELIEF_BOX} P_s per "
            "sub-step: raise it"
        )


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
