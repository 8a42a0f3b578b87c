"""The one linear-program builder of the bounds: the scaled plant, the rows, the solve, the sizes.

Every bound (:mod:`agents.bounds.clairvoyant`, :mod:`agents.bounds.preview`) optimises over the
env's antisymmetric 10-state plant (common-mode current moves no vehicle state, so
``i_fl = -i_f``, ``i_fr = i_f`` loses nothing and halves the inputs) in scaled variables,
``x = S xs`` and ``u = i_max a``: the physical states span ten orders of magnitude (pressures
~1e7 Pa, spool travels ~1e-3 m), the scaled ones are of order one. A bound is built on
*blocks*: the state at the end of one control step, with the step's inputs, starting from its
parent block's state (a chain for one episode, a scenario tree for the causal and preview
bounds). This module writes once what they share:

* :func:`scaled_plant`: the discrete plant, its outputs ``R_f, R_r, s_f, s_r``, the scales, and
  the pressures at the interior sub-step instants of a step;
* :func:`step_rows`: the strict form (relief valves shut): each block's dynamics from its parent
  and its step's pressures at the interior sub-step instants ``t + j dt / K`` (``K`` the env's
  ``valve_substeps``: the instants at which the env decides whether a relief valve opens), all
  bounded by ``P_s``;
* :func:`force_source_plant`, :func:`force_source_rows`: the relaxed-relief form (a floor for
  every policy, relief valves open or shut): the actuators as force sources, ``|dP(t)| <= P_s``
  at every instant and nothing else;
* :func:`output_rows`: the peak rows ``+-R(xs) - z <= 0`` and the travel rows
  ``+-s(xs) <= limit`` of one block of states;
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
from truckroll_env.model import AXLE_STATE_NAMES, TruckModel, state_index, zoh
from truckroll_env.params import VehicleParams

#: Relative margin kept under ``P_s`` by the relief constraint and under the travel limit, so that
#: solver tolerance (~1e-9) and the float32 actions of a replay never open the env's relief valve
#: nor count as a bump-stop violation in the env.
RELIEF_MARGIN = 1e-6
#: Default weight of the tie-break cost: this times the L1 norm of the normalised currents (summed
#: over the four actuators and all steps) is added to the peak.
TIE_BREAK = 1e-6
HIGHS_METHODS = ("highs-ipm", "highs-ds", "highs")

#: Resolution of the relaxed-relief form's pressure: sub-steps per control step over which it
#: takes the mean pressure as its variable (:func:`force_source_plant`). Valid at any value (the
#: error of the means is a bounded slack); finer is tighter and larger (docs/oracle.md).
FORCE_SUBSTEPS = 4
#: The grid of the slack's integral (points per sub-step) and its safety factor: the slack
#: bound is an upper sum of ``|kernel - mean|`` on that grid, times the factor.
SLACK_GRID = 256
SLACK_SAFETY = 1.01
#: the vehicle states of the antisymmetric model (the first six), which the pressures drive
N_VEHICLE = 6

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
    :param P_s: the relief setting (Pa).
    :param substeps: ``K``, the env's ``valve_substeps``: the sub-steps of a control step.
    :param Phi: ``(K - 1, 2, 10)`` the scaled pressures ``dP_f, dP_r`` at the interior sub-step
        instants ``t_k + j dt / K`` (``j = 1 .. K - 1``) per scaled state at ``t_k`` (the exact
        zero-order hold over ``j dt / K``); ``Gam`` ``(K - 1, 2, 2)`` per normalised current,
        ``gam`` ``(K - 1, 2)`` per rad of steering held over the step.
    """

    S: np.ndarray
    As: np.ndarray
    Bs: np.ndarray
    ws: np.ndarray
    Cs: np.ndarray
    C: np.ndarray
    P_s: float
    substeps: int
    Phi: np.ndarray
    Gam: np.ndarray
    gam: np.ndarray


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
    return ScaledPlant(
        S=S,
        As=Ad * S[None, :] / S[:, None],
        Bs=Bd2 * i_max / S[:, None],
        ws=Bd1[:, 0] / S,
        Cs=C * S[None, :],
        C=C,
        P_s=float(config.actuator.P_s),
        substeps=K,
        Phi=Phi,
        Gam=Gam,
        gam=gam,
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


@dataclass(frozen=True, eq=False)
class StepRows:
    """The equality rows of the dynamics of ``M`` blocks (steps, or tree nodes), by column group.

    The columns are the blocks' states (``M n_state``: the state at the end of each block's step),
    their normalised currents ``a`` (``M 2``; the caller puts ``+U`` on ``a+`` and ``-U`` on
    ``a-``; None in a form without currents), and extra groups of their own.

    :param n_state: state columns per block (10 strict, 6 relaxed: the vehicle states).
    :param Cs: ``(4, n_state)`` the outputs ``R_f, R_r, s_f, s_r`` per scaled block state.
    :param X: rows on the states; ``U`` on the currents (or None); ``b`` the right-hand side.
    :param state_lower: ``(M n_state,)`` bounds of the state columns; ``state_upper`` alike.
    :param extras: per extra group ``(name, rows on it, lower, upper)``, in column order.
    :param cuts: inequality rows ``cuts[0] @ extras <= cuts[1]`` on the extra columns (all
        groups in order), or None.
    """

    n_state: int
    Cs: np.ndarray
    X: sp.csr_matrix
    U: sp.csr_matrix | None
    b: np.ndarray
    state_lower: np.ndarray
    state_upper: np.ndarray
    extras: tuple[tuple[str, sp.csr_matrix, np.ndarray, np.ndarray], ...]
    cuts: tuple[sp.csr_matrix, np.ndarray] | None = None

    @property
    def n_rows(self) -> int:
        """Equality rows."""
        return int(self.X.shape[0])

    def extra_columns(self) -> int:
        """Columns of the extra groups."""
        return sum(int(m.shape[1]) for _, m, _, _ in self.extras)


def _parent_matrix(parent: np.ndarray) -> sp.csr_matrix:
    """``(M, M)``: a 1 at ``[g, parent[g]]`` (no entry where ``parent[g] = -1``: from rest)."""
    child = np.flatnonzero(parent >= 0)
    M = parent.size
    return sp.csr_matrix((np.ones(child.size), (child, parent[child])), shape=(M, M))


def _check_blocks(parent: Any, steering: Any) -> tuple[np.ndarray, np.ndarray]:
    parent = np.asarray(parent, dtype=np.int64)
    w = np.asarray(steering, dtype=float)
    if parent.ndim != 1 or w.shape != parent.shape:
        raise ValueError(
            f"parent and steering must be (M,) arrays of one length, got {parent.shape} and "
            f"{w.shape}"
        )
    if np.any(parent >= np.arange(parent.size)):
        raise ValueError("parent: every block's parent must come before it (or be -1)")
    return parent, w


def step_rows(plant: ScaledPlant, parent: np.ndarray, steering: np.ndarray) -> StepRows:
    """The strict form: every block's step from its parent, its interior pressures bounded.

    Block ``g`` holds the state at the end of its step, its current ``a_g`` and the steering
    ``w_g`` held over the step; the step starts from block ``parent[g]``'s state (``-1``: from
    rest, ``xs = 0``). Rows, per block:

    * ``xs_g - As xs_parent - Bs a_g = ws w_g`` (10 rows);
    * ``p_g,j - Phi_j xs_parent - Gam_j a_g = gam_j w_g``, ``j = 1 .. K - 1`` (2 rows each):
      ``p_g,j``, an extra column pair, is the pressure ``dP_f, dP_r`` at ``t + j dt / K``.

    The pressure states and every ``p_g,j`` are bounded by ``P_s (1 - RELIEF_MARGIN)``: the
    shut-valve step never reaches the setting at its end nor at any interior sub-step instant,
    which is exactly when the env's step is its one exact product (no relief event).
    A chain (one episode) is ``parent = [-1, 0, 1, ...]``.

    :param plant: the scaled plant (:func:`scaled_plant`), its sub-steps ``K`` the env's.
    :param parent: ``(M,)`` ints, each block's parent block (earlier) or -1.
    :param steering: ``(M,)`` the steering held over each block's step (rad).
    """
    parent, w = _check_blocks(parent, steering)
    M, n, K = parent.size, N_STATES, plant.substeps
    Par = _parent_matrix(parent)
    n_int = 2 * (K - 1)
    X_state = sp.eye(M * n, format="csr") - sp.kron(Par, sp.csr_matrix(plant.As), format="csr")
    U_state = -sp.kron(sp.eye(M), sp.csr_matrix(plant.Bs), format="csr")
    Phi = plant.Phi.reshape(n_int, n)
    Gam = plant.Gam.reshape(n_int, 2)
    X_int = -sp.kron(Par, sp.csr_matrix(Phi), format="csr")
    U_int = -sp.kron(sp.eye(M), sp.csr_matrix(Gam), format="csr")
    I_int = sp.eye(M * n_int, format="csr")
    b = np.concatenate([w[:, None] * plant.ws[None, :], w[:, None] * plant.gam.reshape(1, -1)],
                       axis=1)  # fmt: skip
    order = _interleave(M, n, n_int)  # block g's 10 state rows, then its interior rows
    X = sp.vstack([X_state, X_int], format="csr")[order]
    U = sp.vstack([U_state, U_int], format="csr")[order]
    Pint = sp.vstack([sp.csr_matrix((M * n, M * n_int)), I_int], format="csr")[order]
    lower = np.full(M * n, -np.inf)
    upper = np.full(M * n, np.inf)
    bound_pressures(lower, upper, 0, M * n, plant.P_s, plant.S)
    limit = (1.0 - RELIEF_MARGIN) * plant.P_s / plant.S[PRESSURES[0]]
    extras = (("interior_pressures", Pint, np.full(M * n_int, -limit), np.full(M * n_int, limit)),)
    return StepRows(n_state=n, Cs=plant.Cs, X=X, U=U, b=b.reshape(-1), state_lower=lower,
                    state_upper=upper, extras=extras)  # fmt: skip


def _interleave(M: int, n: int, n_int: int) -> np.ndarray:
    """The row order that puts block ``g``'s ``n`` state rows and ``n_int`` interior rows together
    (the stacked rows hold all state rows first)."""
    state = np.arange(M * n).reshape(M, n)
    interior = M * n + np.arange(M * n_int).reshape(M, n_int)
    return np.hstack([state, interior]).reshape(-1)


@dataclass(frozen=True, eq=False)
class ForceSourcePlant:
    """The vehicle driven by the actuators' pressures as free inputs: the relaxed-relief form.

    ``y_{k+1} = Phi y_k + sum_i G[i] p_k,i + Gw w_k + e_k``, ``y`` the six scaled vehicle states
    at the step ends, ``p_k,i`` the mean of ``dP_f, dP_r`` over sub-step ``i`` of step ``k`` (in
    ``P_s``), ``|e_k| <= eps`` componentwise: whatever the pressure does within the sub-steps.

    :param substeps: ``K``, the sub-steps over which the pressure's mean is a variable.
    :param S: ``(6,)`` the vehicle states' scales.
    :param Phi: ``(6, 6)`` the scaled vehicle's transition over a step; ``G`` ``(K, 6, 2)`` the
        step end per unit mean pressure of sub-step ``i``; ``H`` ``(K, 6, 2)`` per unit
        normalised first moment of sub-step ``i`` (None without moments); ``Gw`` ``(6,)`` per
        rad of steering.
    :param eps: ``(6,)`` the slack bound (scaled): ``P_s`` times the integral over the step of
        ``sum_c |kernel - G[i] / h|``, ``kernel(tau) = e^{A_v (dt - tau)} B_p``, an upper sum on
        :data:`SLACK_GRID` points per sub-step times :data:`SLACK_SAFETY`.
    :param Cs: ``(4, 6)`` the outputs ``R_f, R_r, s_f, s_r`` per scaled vehicle state.
    """

    substeps: int
    S: np.ndarray
    Phi: np.ndarray
    G: np.ndarray
    H: np.ndarray | None
    Gw: np.ndarray
    eps: np.ndarray
    Cs: np.ndarray


def force_source_plant(
    model: TruckModel,
    config: sim.EnvConfig,
    substeps: int = FORCE_SUBSTEPS,
    vehicle: VehicleParams | None = None,
    moments: bool = True,
) -> ForceSourcePlant:
    """The relaxed-relief form's plant: the vehicle with the pressures as bounded free inputs.

    In the env a relief valve holds its actuator's pressure at ``+-P_s`` (the excess flow leaving)
    and a shut one lets the valve and the piston move it; either way ``|dP(t)| <= P_s`` at every
    instant, and the vehicle feels the actuators only through ``A_p dP``: in the antisymmetric
    model the pressures drive the vehicle states and the spools drive nothing but the pressures
    (checked here). Over each sub-step ``h = dt / K`` write the pressure as its mean ``p_i`` plus a
    remainder: the step's end is ``Phi y + sum_i G_i p_i + Gw w + e`` with ``e`` the remainder's
    effect, ``|e_l| <= P_s int_0^dt sum_c |kernel_lc(tau) - G_i,lc / h| dtau`` (``i`` the
    sub-step of ``tau``). So every pressure history of the env, whatever its currents and
    whenever its relief valves open, is a point of this form (``p_i`` its means, ``e`` its
    remainder) with the env's own vehicle states at every step end: a floor at every ``K``,
    tighter as ``K`` grows (``eps = O(dt / K)``).

    With ``moments`` each sub-step also carries the pressure's first moment
    ``nu_i = int (tau - c_i) dP dtau / (P_s h^2 / 4)`` (``c_i`` its centre; ``|nu_i| <= 1`` for
    every ``|dP| <= P_s``) against the kernel's slope over the sub-step (its least-squares line),
    and the remainder is what the line leaves: ``eps = O((dt / K)^2)``, the same floor with far
    fewer sub-steps.

    :param model: the 14-state plant with actuators.
    :param config: the env configuration (dt, ``P_s``).
    :param substeps: ``K`` (a positive integer).
    :param vehicle: whose lift-off roll scales the axle rolls (:func:`axle_scales`).
    :param moments: carry each sub-step's first moment of the pressure too.
    :raises ValueError: on a bad ``substeps``.
    :raises RuntimeError: if a spool or a pressure enters the vehicle otherwise than assumed.
    """
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    K = int(substeps)
    reduced = model.antisymmetric()
    A, B1 = reduced.A, reduced.B1[:, 0]
    v = np.arange(N_VEHICLE)
    P = list(PRESSURES)
    spools = [i for i in range(N_STATES) if i >= N_VEHICLE and i not in P]
    if np.abs(A[np.ix_(v, spools)]).max() > 1e-12 * np.abs(A[np.ix_(v, v)]).max():
        raise RuntimeError("a spool drives a vehicle state directly: the force-source form fails")
    C, _, _ = reduced.output_matrix(["R_f", "R_r", "susp_roll_f", "susp_roll_r"])
    if np.any(C[:, N_VEHICLE:]):
        raise RuntimeError("an output reads a hydraulic state: the force-source form fails")
    Av, Bp, Bw = A[np.ix_(v, v)], A[np.ix_(v, P)], B1[v]
    S_all = axle_scales(config, vehicle)
    S = S_all[v]
    P_s = config.actuator.P_s
    dt, h = config.dt, config.dt / K
    Phi_dt, Gw = zoh(Av, Bw[:, None], dt)
    Phi_h, Gh = zoh(Av, Bp, h)
    powers = [np.eye(N_VEHICLE)]
    for _ in range(K - 1):
        powers.append(Phi_h @ powers[-1])
    G = np.stack([powers[K - 1 - i] @ Gh for i in range(K)])  # (K, 6, 2), physical
    # the slack: int |kernel(tau) - G_i / h| over each sub-step, an upper sum on a fine grid
    n_grid = SLACK_GRID
    step_fine, _ = zoh(Av, np.zeros((N_VEHICLE, 1)), h / n_grid)
    eps = np.zeros(N_VEHICLE)
    # kernel at s = dt - tau, s from 0 to dt: e^{Av s} Bp, on the grid s_m = m h / n_grid
    E = np.eye(N_VEHICLE)
    values = [E @ Bp]
    for _ in range(K * n_grid):
        E = step_fine @ E
        values.append(E @ Bp)
    kern = np.stack(values)  # (K n_grid + 1, 6, 2) at s = 0 .. dt
    H = np.zeros_like(G)  # the step end per unit normalised first moment of sub-step i
    for i in range(K):  # sub-step i covers tau in [i h, (i + 1) h], s in [dt - (i+1) h, dt - i h]
        lo = (K - 1 - i) * n_grid
        piece = kern[lo : lo + n_grid + 1]  # (n_grid + 1, 6, 2), s ascending: tau descending
        offset = (dt - np.arange(lo, lo + n_grid + 1) * (h / n_grid)) - (i + 0.5) * h
        line = np.broadcast_to(G[i][None] / h, piece.shape)
        if moments:  # the least-squares slope of the kernel over the sub-step (trapezoid)
            moment = np.trapezoid(piece * offset[:, None, None], dx=h / n_grid, axis=0)
            slope = 12.0 * moment / h**3  # int (tau - c)^2 dtau = h^3 / 12
            line = line + slope[None] * offset[:, None, None]
            H[i] = slope * h**2 / 4.0
        dev = np.abs(piece - line)
        upper_sum = np.maximum(dev[:-1], dev[1:]).sum(axis=0) * (h / n_grid)  # (6, 2)
        eps += upper_sum.sum(axis=1)
    eps *= P_s * SLACK_SAFETY
    return ForceSourcePlant(
        substeps=K,
        S=S,
        Phi=Phi_dt * S[None, :] / S[:, None],
        G=G * P_s / S[None, :, None],
        H=H * P_s / S[None, :, None] if moments else None,
        Gw=Gw[:, 0] / S,
        eps=eps / S,
        Cs=C[:, :N_VEHICLE] * S[None, :],
    )


def force_source_rows(plant: ForceSourcePlant, parent: np.ndarray, steering: np.ndarray) -> StepRows:
    """The relaxed-relief form on blocks (see :func:`step_rows` for ``parent``, ``steering``).

    Rows, per block: ``y_g - Phi y_parent - sum_i (G_i p_g,i + H_i nu_g,i) - e_g = Gw w_g``
    (6 rows); extra columns: the mean pressures ``p_g,i`` (``2 K``, within ``+-1``: ``|dP| <=
    P_s``, exactly the setting: a floor), their first moments ``nu_g,i`` (``2 K``, within
    ``+-1``; with moments) and the slack ``e_g`` (6, within ``+-eps``). No currents: the form
    does not need the valve.
    """
    parent, w = _check_blocks(parent, steering)
    M, n, K = parent.size, N_VEHICLE, plant.substeps
    Par = _parent_matrix(parent)
    X = sp.eye(M * n, format="csr") - sp.kron(Par, sp.csr_matrix(plant.Phi), format="csr")
    Gcat = np.concatenate(list(plant.G), axis=1)  # (6, 2 K): [p_0, p_1, ...]
    Pm = -sp.kron(sp.eye(M), sp.csr_matrix(Gcat), format="csr")
    E = -sp.eye(M * n, format="csr")
    b = (w[:, None] * plant.Gw[None, :]).reshape(-1)
    eps = np.tile(plant.eps, M)
    unit = (np.full(M * 2 * K, -1.0), np.full(M * 2 * K, 1.0))
    extras: tuple[tuple[str, sp.csr_matrix, np.ndarray, np.ndarray], ...] = (
        ("mean_pressures", Pm, *unit),
    )
    cuts = None
    if plant.H is not None:  # the first moments, |nu| <= 1
        Hcat = np.concatenate(list(plant.H), axis=1)
        extras += (("pressure_moments", -sp.kron(sp.eye(M), sp.csr_matrix(Hcat), format="csr"),
                    *unit),)  # fmt: skip
        cuts = _moment_cuts(M, 2 * K)
    extras += (("slack", E, -eps, eps),)
    return StepRows(n_state=n, Cs=plant.Cs, X=X, U=None, b=b, state_lower=np.full(M * n, -np.inf),
                    state_upper=np.full(M * n, np.inf), extras=extras, cuts=cuts)  # fmt: skip


#: tangents ``(mu0, 1 + mu0^2)`` of the moment's bound ``|nu| <= 1 - mu^2``:
#: ``|nu| + 2 mu0 |mu| <= 1 + mu0^2`` holds wherever ``|nu| <= 1 - mu^2``
MOMENT_TANGENTS = (0.5, 1.0)


def _moment_cuts(M: int, pairs: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """The rows ``+-nu +- 2 mu0 mu <= 1 + mu0^2`` per mean ``mu`` and moment ``nu`` of one
    sub-step and axle (``|nu| <= 1 - mu^2`` for every ``|dP| <= P_s``: with ``dP = -P_s`` on a
    part and ``+P_s`` on the rest the moment is ``1 - mu^2``, and no pressure does more), on the
    extra columns ``[mu (M pairs) | nu (M pairs) | slack]``."""
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    for g in range(M):
        for q in range(pairs):
            mu, nu = g * pairs + q, M * pairs + g * pairs + q
            for mu0 in MOMENT_TANGENTS:
                for sn in (1.0, -1.0):
                    for sm in (1.0, -1.0):
                        rows += [r, r]
                        cols += [nu, mu]
                        vals += [sn, sm * 2.0 * mu0]
                        rhs.append(1.0 + mu0**2)
                        r += 1
    width = 2 * M * pairs + M * N_VEHICLE
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, width)), np.array(rhs)


def block_cuts(rows: StepRows, cols: dict[str, slice], n_var: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """The form's inequality rows over all ``n_var`` columns (none: an empty block)."""
    if rows.cuts is None:
        return sp.csr_matrix((0, n_var)), np.zeros(0)
    first = cols[rows.extras[0][0]].start
    A, b = rows.cuts
    lead = sp.csr_matrix((A.shape[0], first))
    tail = sp.csr_matrix((A.shape[0], n_var - first - A.shape[1]))
    return sp.hstack([lead, A, tail], format="csr"), b


def block_columns(rows: StepRows, M: int, lead: int) -> dict[str, slice]:
    """Where each column group of ``rows`` sits when the LP's columns are ``lead`` columns of its
    own, then the states, the currents ``a+``, ``a-`` (if any) and the extra groups in order."""
    out: dict[str, slice] = {}
    at = lead
    out["states"] = slice(at, at + M * rows.n_state)
    at += M * rows.n_state
    if rows.U is not None:
        out["a+"] = slice(at, at + 2 * M)
        out["a-"] = slice(at + 2 * M, at + 4 * M)
        at += 4 * M
    for name, m, _, _ in rows.extras:
        out[name] = slice(at, at + int(m.shape[1]))
        at += int(m.shape[1])
    out["end"] = slice(at, at)
    return out


def block_equalities(rows: StepRows, lead: sp.csr_matrix) -> sp.csr_matrix:
    """The equality rows over all columns: ``lead`` (the caller's own columns, ``n_rows`` rows),
    the states, ``+U``/``-U`` and the extras, in :func:`block_columns`'s order."""
    blocks = [lead, rows.X]
    if rows.U is not None:
        blocks += [rows.U, -rows.U]
    blocks += [m for _, m, _, _ in rows.extras]
    return sp.hstack(blocks, format="csr")


def block_bounds(rows: StepRows, cols: dict[str, slice], lower: np.ndarray, upper: np.ndarray) -> None:
    """Put the bounds of the states (``|dP| <= P_s (1 - margin)`` in the strict form), of the
    currents (``0 <= a+- <= 1``) and of the extra groups into ``lower``, ``upper``."""
    lower[cols["states"]], upper[cols["states"]] = rows.state_lower, rows.state_upper
    if rows.U is not None:
        for key in ("a+", "a-"):
            lower[cols[key]], upper[cols[key]] = 0.0, 1.0
    for name, _, lo, hi in rows.extras:
        lower[cols[name]], upper[cols[name]] = lo, hi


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
