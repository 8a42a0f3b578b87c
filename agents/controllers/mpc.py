"""Receding-horizon MPC baselines for TruckRoll-v0: ``mpc`` (causal) and ``mpc_preview``.

Every step, :class:`MPCPolicy` solves a quadratic program over a horizon of ``N`` control steps
on the same design problem as the LQR baselines (:func:`agents.controllers.lqr.design_system`:
the 10-state antisymmetric model discretised at the env's ``dt``, in the scaled observation
coordinates, the env's quadratic stage cost with tuning multipliers) and applies the first move:

    minimise   sum_{k<N} z_k' Q z_k + u_k' R u_k  +  [z_N; d_N]' P [z_N; d_N]
               + rho_travel sum_k (e_f,k + e_r,k)  +  rho_relief sum f  +  w_peak t^2
    subject to z_{k+1} = A z_k + B u_k + e w_k          (w_k: the predicted steering, held)
               |u_k| <= 1                                (|i| <= i_max)
               |dP(t)| <= P_s (1 - relief_margin) + f    (relief valves shut), at every step's
                                                         end and at its interior sub-step instants
               |s_k| <= 1 - travel_margin + e_k, e_k >= 0 (s: suspension roll / susp_roll_max)
               |R_k| <= t, t >= the episode's peak so far (only with w_peak > 0)

``P`` is the stabilising Riccati solution of the matching infinite-horizon LQR
(:func:`agents.controllers.lqr.design_lqr`), augmented by the steering oscillator of the LQR-FF,
and ``d_N`` the predicted steering state at the end of the horizon. With no constraint active the
first move is then exactly the LQR's (Bellman's principle: ``z'Pz`` is the LQR's cost-to-go),
which the tests pin: the constraints are all the MPC adds. The travel and relief limits are soft
with exact (L1) penalties (``f, e >= 0`` their excesses), so the QP is always feasible, and where
they can be held they are; the current limit is hard.

The relief constraint holds where the env looks for a relief event: at each step's end and at the
step's interior sub-step instants ``k dt / K`` (``K`` the env's ``valve_substeps``; the instants
are :func:`truckroll_env.dynamics.substep_times`, the states there the exact zero-order hold of
the same model over that fraction of the step, :meth:`truckroll_env.model.TruckModel.discretize`).
A pressure within the limit at all of them opens no relief valve in the env (whose step is then
the one exact product, :mod:`truckroll_env.hydraulics`).

The steering ahead, ``w_k``, is

* ``"none"``: zero (the plain LQR's belief; only for the equality test with :class:`LQRPolicy`);
* ``"oscillator"`` (``mpc``): predicted from the measured angle and rate by the LQR-FF's steering
  oscillator (:class:`agents.controllers.lqr.SteeringOscillator`), exactly its disturbance model;
* ``"preview"`` (``mpc_preview``): the env's steering preview (``steering_preview=T``: samples
  0.1 s apart), linearly interpolated to the ``dt`` grid, and beyond ``T`` the oscillator started
  from the last preview sample and the slope of the last two.

Solvers (``solver=``):

* ``"daqp"`` (the default): the condensed QP (the states eliminated through the dynamics: the
  moves and ``t`` are the only variables, the travel rows DAQP's soft constraints with the same
  linear penalty) solved by DAQP's dual active-set method (Arnström, Bemporad, Axehill, "A dual
  active-set solver for embedded quadratic programming using recursive LDL' updates", IEEE TAC
  2022), warm-started by the previous step's working set; an active-set solution is exact, not
  within a tolerance.
* ``"osqp"``: the sparse QP (states and moves variables, the dynamics as equality rows, an explicit
  slack per travel row) solved by OSQP's ADMM, warm-started by the previous step's iterate.

Both solve the same rows (:class:`QPRows`). A solve is bounded (DAQP: ``iter_limit``; OSQP:
``max_iter``): a step whose solve does not converge applies the **fallback**, the previous step's
plan shifted by one step (its moves are within the current limit; its predicted pressures held the
relief limit as predicted then), or LQR-FF's move clipped to the current limit when there is no
previous plan (the episode's first step). Fallbacks are counted (:attr:`MPCPolicy.fallbacks`, per
episode :attr:`MPCPolicy.episode_fallbacks`) and no unconverged iterate is ever applied.

The QP is built once per 0.5 km/h speed grid point (like the LQR gains; :meth:`MPCPolicy.prepare`
builds it, and the solver's workspace, before an episode); each step only updates its vectors
(initial state, steering, terminal linear term, the peak so far). Per-step solve times are the
process's CPU time (:attr:`MPCPolicy.solve_times`, :meth:`MPCPolicy.solve_time_stats`).

Run ``python -m agents.evaluation.baselines mpc`` for the table of ``docs/mpc.md``.

>>> import gymnasium as gym
>>> import truckroll_env
>>> env = gym.make("TruckRoll-v0")
>>> obs, _ = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 85})
>>> policy = make_mpc(env, preview=False)
>>> action, state = policy.predict(obs)
>>> action.shape, state is None, len(policy.solve_times), policy.fallbacks
((4,), True, 1, 0)
"""

from __future__ import annotations

import math
import time
from ctypes import c_int
from dataclasses import dataclass
from typing import Any

import daqp
import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from agents.controllers.lqr import (
    DEFAULT_FF_MULTIPLIERS,
    DEFAULT_LQR_MULTIPLIERS,
    PROJECTION_10,
    SPEED_OBS_INDEX,
    STEERING_OBS_INDEX,
    STEERING_RATE_OBS_INDEX,
    GainSchedule,
    LQRDesign,
    LQRMultipliers,
    SteeringOscillator,
    _env_config,
    design_lqr,
    speed_key,
)
from agents.controllers.policy import BasePolicy
from truckroll_env import simulation as sim
from truckroll_env.dynamics import substep_times
from truckroll_env.model import AXLE_STATE_NAMES, STATE_NAMES, TruckModel, state_index
from truckroll_env.reward import RewardWeights

STEERING_MODELS = ("none", "oscillator", "preview")
SOLVERS = ("daqp", "osqp")

# ---- defaults (see docs/mpc.md for the measurements behind them) -------------------------------
HORIZON_S = 1.0  # s, prediction horizon: 1.5 and 2.5 s measured no better (docs/mpc.md)
RELIEF_MARGIN = 0.02  # relative margin under P_s: OSQP's tolerance must not open the valve (assumed)
TRAVEL_MARGIN = 0.02  # relative margin under susp_roll_max: the same reason (assumed)
TRAVEL_PENALTY = 1e3  # exact-penalty weight per unit of normalised travel excess per step (assumed)
#: exact-penalty weight per unit of normalised pressure excess over the relief limit, per row: the
#: relief rows are soft as well, because a step that starts past the limit (a state the MPC did
#: not steer, or a disturbance) cannot return under it at the first interior instant, 5 ms on, and
#: a hard row would make the QP infeasible; wherever the hard rows are feasible the exact penalty
#: (ten times the travel's, far above their multipliers) gives the same optimum (tested)
RELIEF_PENALTY = 1e4
PEAK_WEIGHT = 10.0  # weight of the peak term w t^2 (0: none); chosen on training cases (docs/mpc.md)
SOLVER = "daqp"  # docs/mpc.md: its worst step on the suite is a tenth of OSQP's
#: DAQP settings: an iteration bound (a step that needs more falls back), its default tolerances.
#: Measured (docs/mpc.md): about 0.45 ms a step plus 0.045-0.06 ms an iteration of CPU on this
#: project's loaded 2-core machine, so 250 iterations take about 16 ms, under the 20 ms period; the
#: hardest step met (an aggressive tuning's lane change) took 122
DAQP_SETTINGS: dict[str, Any] = {"iter_limit": 250}
#: DAQP's soft constraints: the reciprocal of the quadratic weight on a travel excess (a linear
#: weight TRAVEL_PENALTY makes the exact penalty; the quadratic one 1e-6 only keeps it regular)
SOFT_RHO = 1e6
#: OSQP settings: tolerances 1e-4 (the margins above are 200 times wider), no polishing (it
#: costs a factorisation per step: measured 5-15 ms against about 1 ms), adaptive rho
OSQP_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-4,
    "eps_rel": 1e-4,
    "polishing": False,
    "max_iter": 4000,
    "verbose": False,
    "warm_starting": True,
}

DEFAULT_RHO = 0.1  # OSQP's default ADMM step rho
_INF = 1e30  # DAQP's infinity
_NZ, _NU = 10, 2
_DP = tuple(state_index(("dP_f", "dP_r"), AXLE_STATE_NAMES).tolist())  # its pressures
_R = (4, 5)  # scaled phi_uf, phi_ur are R_f, R_r (their observation scale is the lift-off roll)
#: DAQP's exit flags: optimal, optimal with a soft constraint exceeded (a travel excess), and its
#: iteration limit
_DAQP_STATUS = {1: "solved", 2: "solved", -4: "maximum iterations reached"}


@dataclass(frozen=True, eq=False)
class QPRows:
    """The QP of one speed over ``y = [u_0 .. u_{N-1}, z_1 .. z_N, (t)]`` and the parameters
    ``p = [z_0, w_0 .. w_{N-1}, d_N]`` (scaled coordinates), as both solvers read it.

    Cost ``y' H y / 2 + (q0 + Qp p)' y``; dynamics ``Eu u + Ez z + Ep p = 0``; rows
    ``lower <= Cu u + Cz z + Ct t + Cp p <= upper`` (``soft``: the travel and relief rows, with
    the exact penalty ``penalty`` per unit excess, per row); variable bounds ``|u| <= 1`` and
    ``t >=`` the peak so far.

    :param H: ``(n_y, n_y)`` dense, block diagonal (moves, states, ``t``).
    :param names: per row its kind: ``"relief"`` (step ends), ``"relief interior"``,
        ``"travel"`` or ``"peak"``.
    """

    H: np.ndarray
    q0: np.ndarray
    Qp: np.ndarray
    Eu: np.ndarray
    Ez: np.ndarray
    Ep: np.ndarray
    Cu: np.ndarray
    Cz: np.ndarray
    Ct: np.ndarray
    Cp: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    soft: np.ndarray
    names: tuple[str, ...]
    penalty: np.ndarray

    @property
    def n_rows(self) -> int:
        return self.Cu.shape[0]


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """The QP of one speed, built once.

    :param design: the augmented LQR design (plant, oscillator, ``P``).
    :param horizon: ``N`` (steps).
    :param A: plant matrix (10, 10); ``B`` (10, 2); ``e`` the steering column (10,), all over one
        control step.
    :param P_xd: the terminal cross term (10, 2) of ``P``.
    :param C_s: normalised suspension-roll rows (2, 10), ``|C_s z| <= 1`` is the travel limit.
    :param interior: the interior sub-step instants (s) where the relief limit is also held, and
        ``A_sub``, ``B_sub``, ``e_sub`` the plant's transition over each (``(K - 1, 10, 10)``, ...).
    :param rows: the QP (:class:`QPRows`); ``Zu``, ``Zp`` the predicted states ``z = Zu u + Zp p``.
    :param solver: ``"daqp"`` or ``"osqp"``; ``qp`` its data (:class:`_CondensedQP` or
        :class:`_SparseQP`).
    :param n_variables: the solver's QP columns; ``n_constraints`` its rows (bounds included).
    :param peak: whether the peak term (the variable ``t``) is in.
    """

    design: LQRDesign
    horizon: int
    A: np.ndarray
    B: np.ndarray
    e: np.ndarray
    P_xd: np.ndarray
    C_s: np.ndarray
    interior: tuple[float, ...]
    A_sub: np.ndarray
    B_sub: np.ndarray
    e_sub: np.ndarray
    rows: QPRows
    Zu: np.ndarray
    Zp: np.ndarray
    solver: str
    qp: Any
    n_variables: int
    n_constraints: int
    peak: bool

    def parameters(self, z0: np.ndarray, w: np.ndarray, d_N: np.ndarray) -> np.ndarray:
        """``p = [z_0, w, d_N]``."""
        return np.concatenate([z0, w, d_N])

    def states(self, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The predicted states ``z_1 .. z_N`` ``(N, 10)`` of the moves ``u`` ``(N, 2)``."""
        return (self.Zu @ u.reshape(-1) + self.Zp @ p).reshape(self.horizon, _NZ)

    def objective(self, u: np.ndarray, p: np.ndarray, peak_so_far: float = 0.0) -> float:
        """The QP's cost of the moves ``u`` ``(N, 2)`` at parameters ``p``, whichever solver: the
        quadratic cost, the exact penalties of the soft rows' excesses, with ``t`` at its best
        (the predicted peak, at least ``peak_so_far``). Constant terms left out."""
        rows, u = self.rows, np.asarray(u, dtype=float).reshape(-1)
        z = self.Zu @ u + self.Zp @ p
        t = [max(peak_so_far, float(np.abs(z.reshape(-1, _NZ)[:, list(_R)]).max()))] * self.peak
        y = np.concatenate([u, z, t])
        value = rows.Cu @ u + rows.Cz @ z + rows.Cp @ p + (rows.Ct @ t if self.peak else 0.0)
        excess = np.maximum(value - rows.upper, 0.0) + np.maximum(rows.lower - value, 0.0)
        return float(0.5 * y @ rows.H @ y + (rows.q0 + rows.Qp @ p) @ y + rows.penalty @ excess)


@dataclass(frozen=True)
class Prediction:
    """The optimal predicted trajectory of one solve (scaled coordinates).

    :param u: normalised currents ``(N, 2)``; ``z``: states ``(N + 1, 10)`` (``z[0]`` measured);
    :param steering: the predicted steering ``w_k`` ``(N,)`` (scaled by ``SCALE_STEERING``);
    :param slack: the travel excess ``(N, 2)`` (normalised, >= 0); ``status``: the solver's
        status text, or ``"fallback: ..."`` when the step applied the fallback plan;
    :param iterations: the solver's iterations.
    """

    u: np.ndarray
    z: np.ndarray
    steering: np.ndarray
    slack: np.ndarray
    status: str
    iterations: int = 0

    @property
    def fallback(self) -> bool:
        """Whether this plan is the fallback (the solve did not converge)."""
        return self.status.startswith("fallback")


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return float(value)


def _fraction(name: str, value: Any) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and 0 <= value < 1):
        raise ValueError(f"{name} must be in [0, 1), got {value!r}")
    return float(value)


def scaled_transition(model: TruckModel, config: sim.EnvConfig, t: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The antisymmetric model's exact zero-order hold over ``t`` seconds in the design's scaled
    coordinates (as :func:`agents.controllers.lqr.design_system` scales it): ``(A, B, e)``, the
    state ``z(t) = A z + B u + e w`` for moves ``u`` (``i / i_max``) and steering ``w`` (``delta /
    SCALE_STEERING``) held from 0.

    :param model: the antisymmetric :class:`~truckroll_env.model.TruckModel`.
    :param config: the env's configuration (state scales, ``i_max``).
    :param t: the time (s), > 0.
    """
    Ad, Bd1, Bd2 = model.discretize(t)
    by_name = sim.state_scales(config)
    scales = np.array([by_name[name] for name in AXLE_STATE_NAMES])
    A = Ad / scales[:, None] * scales[None, :]
    B = Bd2 / scales[:, None] * config.actuator.i_max
    e = Bd1[:, 0] / scales * sim.SCALE_STEERING
    return A, B, e


class _CondensedQP:
    """The condensed QP of :class:`QPRows` for DAQP: variables ``[u, (t)]``, the states
    eliminated (``z = Zu u + Zp p``), the travel rows soft.

    Per step: ``f = f0 + F p``, row bounds ``lower - S p``, ``upper - S p``.
    """

    def __init__(self, rows: QPRows, Zu: np.ndarray, Zp: np.ndarray, peak: bool,
                 settings: dict[str, Any], bounded: bool = True) -> None:  # fmt: skip
        nu, nz = rows.Eu.shape[1], rows.Ez.shape[0]
        self.bounded = bounded
        H = rows.H
        Huu, Hzz = H[:nu, :nu], H[nu : nu + nz, nu : nu + nz]
        n = nu + int(peak)
        Hc = np.zeros((n, n))
        Hc[:nu, :nu] = Huu + Zu.T @ Hzz @ Zu
        if peak:
            Hc[nu, nu] = H[-1, -1]
        self.H = (Hc + Hc.T) / 2
        q0z, Qpz = rows.q0[nu : nu + nz], rows.Qp[nu : nu + nz]
        self.f0 = np.concatenate([rows.q0[:nu] + Zu.T @ q0z, rows.q0[nu + nz :]])
        F = np.zeros((n, rows.Qp.shape[1]))
        F[:nu] = rows.Qp[:nu] + Zu.T @ (Hzz @ Zp + Qpz)
        self.F = F
        self.A = np.ascontiguousarray(np.hstack([rows.Cu + rows.Cz @ Zu, rows.Ct[:, : int(peak)]]))
        self.S = rows.Cz @ Zp + rows.Cp
        self.lower, self.upper = rows.lower, rows.upper
        self.n, self.nu, self.peak = n, nu, peak
        m = rows.n_rows
        self.sense = np.zeros(n + m, dtype=c_int)
        self.sense[n:][rows.soft] = 8  # DAQP's soft constraint
        w = np.zeros(n + m)
        w[n:] = rows.penalty
        self.soft_w = w
        self.soft_rho = np.full(n + m, SOFT_RHO)
        self.settings = dict(settings)
        self.n_constraints = n + m if bounded else m
        if not bounded and m == 0:  # no constraint at all: the exact minimiser, by Cholesky
            self._cholesky = scipy.linalg.cho_factor(self.H)

    def data(self, p: np.ndarray, peak_so_far: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = self.f0 + self.F @ p
        shift = self.S @ p
        lo = np.maximum(self.lower - shift, -_INF)
        hi = np.minimum(self.upper - shift, _INF)
        bl = np.concatenate([-np.ones(self.nu), [peak_so_far] * self.peak, lo])
        bu = np.concatenate([np.ones(self.nu), [_INF] * self.peak, hi])
        return f, bu, bl

    def new_workspace(self, p: np.ndarray, peak_so_far: float) -> Any:
        """A DAQP model set up cold (empty working set) at the parameters ``p``."""
        if not self.bounded:
            return None
        model = daqp.Model()
        f, bu, bl = self.data(p, peak_so_far)
        model.settings = self.settings
        model.setup(self.H, f, self.A, bu, bl, self.sense.copy())
        model.soft_weights(rho_l=self.soft_rho, rho_u=self.soft_rho, w_l=self.soft_w,
                           w_u=self.soft_w)  # fmt: skip
        return model

    def solve(self, workspace: Any, p: np.ndarray, peak_so_far: float, fresh: bool
              ) -> tuple[np.ndarray | None, str, int]:  # fmt: skip
        """Solve on ``workspace`` (warm: its working set from the last solve). Returns the moves
        ``u`` (``None`` when not converged), the status and the iterations."""
        if not self.bounded:
            f = self.f0 + self.F @ p
            return -scipy.linalg.cho_solve(self._cholesky, f)[: self.nu], "solved", 0
        if not fresh:
            f, bu, bl = self.data(p, peak_so_far)
            workspace.update(f=f, bupper=bu, blower=bl)
        x, _, flag, info = workspace.solve()
        status = _DAQP_STATUS.get(int(flag), f"daqp exit flag {int(flag)}")
        iterations = int(info["iterations"])
        if int(flag) not in (1, 2) or not np.all(np.isfinite(x)):
            return None, status, iterations
        return np.asarray(x[: self.nu], dtype=float), status, iterations


class _SparseQP:
    """The sparse QP of :class:`QPRows` for OSQP: variables ``[u, z, e, (t)]`` (``e``: a slack per
    soft row), every constraint a row (dynamics as equalities)."""

    def __init__(self, rows: QPRows, peak: bool, settings: dict[str, Any],
                 bounded: bool = True) -> None:  # fmt: skip
        nu, nz = rows.Eu.shape[1], rows.Ez.shape[0]
        soft = np.flatnonzero(rows.soft)
        ne, nt = soft.size, int(peak)
        n = nu + nz + ne + nt
        iz, ie = nu, nu + nz
        Hy = rows.H
        H = np.zeros((n, n))
        H[: nu + nz, : nu + nz] = Hy[: nu + nz, : nu + nz]
        if peak:
            H[-1, -1] = Hy[-1, -1]
        q0 = np.zeros(n)
        q0[: nu + nz] = rows.q0[: nu + nz]
        q0[ie : ie + ne] = rows.penalty[soft]
        Qp = np.zeros((n, rows.Qp.shape[1]))
        Qp[: nu + nz] = rows.Qp[: nu + nz]
        blocks, gp, lo, hi = [], [], [], []

        def add(G: np.ndarray, Gp: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
            blocks.append(sp.csc_matrix(G))
            gp.append(Gp)
            lo.append(lower)
            hi.append(upper)

        G = np.zeros((nz, n))
        G[:, :nu], G[:, iz:ie] = rows.Eu, rows.Ez
        add(G, rows.Ep, np.zeros(nz), np.zeros(nz))  # the dynamics
        if bounded:
            G = np.zeros((nu, n))
            G[:, :nu] = np.eye(nu)
            add(G, np.zeros((nu, Qp.shape[1])), -np.ones(nu), np.ones(nu))  # |u| <= 1
        m = rows.n_rows
        G = np.zeros((m, n))
        G[:, :nu], G[:, iz:ie] = rows.Cu, rows.Cz
        if peak:
            G[:, -1] = rows.Ct[:, 0]
        hard = ~rows.soft
        add(G[hard], rows.Cp[hard], rows.lower[hard], rows.upper[hard])
        Gs = G[soft].copy()
        Gs[np.arange(ne), ie + np.arange(ne)] = -1.0  # s - e <= upper
        add(Gs, rows.Cp[soft], np.full(ne, -np.inf), rows.upper[soft])
        Gs = G[soft].copy()
        Gs[np.arange(ne), ie + np.arange(ne)] = 1.0  # s + e >= lower
        add(Gs, rows.Cp[soft], rows.lower[soft], np.full(ne, np.inf))
        G = np.zeros((ne, n))
        G[np.arange(ne), ie + np.arange(ne)] = 1.0
        add(G, np.zeros((ne, Qp.shape[1])), np.zeros(ne), np.full(ne, np.inf))  # e >= 0
        if peak:
            G = np.zeros((1, n))
            G[0, -1] = 1.0
            add(G, np.zeros((1, Qp.shape[1])), np.zeros(1), np.full(1, np.inf))  # t >= peak
        self.G = sp.vstack(blocks, "csc")
        self.Gp = np.vstack(gp)
        self.lower, self.upper = np.concatenate(lo), np.concatenate(hi)
        self.q0, self.Qp, self.H = q0, Qp, sp.csc_matrix(H)
        self.n, self.nu, self.peak = n, nu, peak
        self.n_constraints = self.G.shape[0]
        self.settings = dict(settings)
        self.osqp = osqp.OSQP()
        self.osqp.setup(sp.triu(self.H, format="csc"), q0, self.G, self.lower, self.upper,
                        **self.settings)  # fmt: skip

    def data(self, p: np.ndarray, peak_so_far: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        shift = self.Gp @ p
        lo, hi = self.lower - shift, self.upper - shift
        if self.peak:
            lo[-1] = peak_so_far
        return self.q0 + self.Qp @ p, lo, hi

    def new_workspace(self, p: np.ndarray, peak_so_far: float) -> Any:
        """A cold start: a zero iterate (and OSQP's default rho: adaptive rho persists in the
        solver), so that an episode does not depend on the one before."""
        return {"x": np.zeros(self.n), "y": np.zeros(self.n_constraints), "cold": True}

    def solve(self, workspace: Any, p: np.ndarray, peak_so_far: float, fresh: bool
              ) -> tuple[np.ndarray | None, str, int]:  # fmt: skip
        q, lo, hi = self.data(p, peak_so_far)
        self.osqp.update(q=q, l=lo, u=hi)
        if workspace.pop("cold", False):
            self.osqp.update_settings(rho=self.settings.get("rho", DEFAULT_RHO))
        self.osqp.warm_start(x=workspace["x"], y=workspace["y"])
        result = self.osqp.solve(raise_error=False)
        status = str(result.info.status)
        x = result.x
        if status != "solved" or x is None or not np.all(np.isfinite(x)):
            return None, status, int(result.info.iter)
        workspace["x"], workspace["y"] = x, result.y  # unshifted: measured fewer iterations
        return np.asarray(x[: self.nu], dtype=float), status, int(result.info.iter)


class MPCPolicy(BasePolicy):
    """Gain-scheduled constrained MPC on the env's ``"state"`` observation.

    :param env: a TruckRoll env (single, wrapped, batched or the SB3 adapter).
    :param steering_model: ``"oscillator"`` (causal, default), ``"preview"`` (needs an env made
        with ``steering_preview > 0``) or ``"none"`` (zero steering ahead).
    :param horizon_s: prediction horizon (s), rounded to whole steps of the env's ``dt``.
    :param multipliers: cost multipliers (default: the LQR-FF's, or the LQR's with ``"none"``).
    :param oscillator: the steering model (default: the LQR-FF's).
    :param weights: base cost weights (default: the env's ``reward_weights``).
    :param relief_margin: relative margin under ``P_s`` of the relief constraint (-).
    :param travel_margin: relative margin under ``susp_roll_max`` of the travel constraint (-).
    :param travel_penalty: L1 penalty per unit normalised travel excess per step (-), > 0.
    :param relief_penalty: L1 penalty per unit pressure excess (over ``P_s``) per row (-), > 0.
    :param peak_weight: weight of the predicted peak ``max |R|`` over the horizon (-), >= 0.
    :param constraints: False drops every constraint (the unconstrained MPC: the LQR's move,
        solved exactly by a Cholesky factorisation of the condensed Hessian).
    :param interior: hold the relief limit at the interior sub-step instants too (default True;
        False: at the step ends only, as before the env's valves acted within the step).
    :param solver: ``"daqp"`` (default) or ``"osqp"``.
    :param solver_settings: overrides of :data:`DAQP_SETTINGS` or :data:`OSQP_SETTINGS`.
    :param osqp_settings: overrides of :data:`OSQP_SETTINGS` (kept for callers of the OSQP
        solver; implies nothing about ``solver``).
    :raises ValueError: on any bad argument, naming it.
    """

    name = "mpc"

    def __init__(
        self,
        env: Any,
        steering_model: str = "oscillator",
        horizon_s: float = HORIZON_S,
        multipliers: LQRMultipliers | None = None,
        oscillator: SteeringOscillator | None = None,
        weights: RewardWeights | None = None,
        relief_margin: float = RELIEF_MARGIN,
        travel_margin: float = TRAVEL_MARGIN,
        travel_penalty: float = TRAVEL_PENALTY,
        relief_penalty: float = RELIEF_PENALTY,
        peak_weight: float = PEAK_WEIGHT,
        constraints: bool = True,
        interior: bool = True,
        solver: str = SOLVER,
        solver_settings: dict[str, Any] | None = None,
        osqp_settings: dict[str, Any] | None = None,
    ) -> None:
        config = _env_config(env)
        if config.observation != "state":
            raise ValueError(
                f"{self.name}: observation={config.observation!r} is not supported; the MPC needs "
                "observation='state' (the full plant state: there is no observer)"
            )
        if steering_model not in STEERING_MODELS:
            raise ValueError(
                f"steering_model must be one of {', '.join(STEERING_MODELS)}, got {steering_model!r}"
            )
        if steering_model == "preview" and config.n_preview == 0:
            raise ValueError(
                "steering_model='preview' needs an env made with steering_preview > 0 (s), got "
                f"steering_preview={config.steering_preview!r}"
            )
        super().__init__(len(sim.observation_names(config)), config.n_actions)
        self.config = config
        self.steering_model = steering_model
        if steering_model == "preview":
            self.name = "mpc_preview"
        self.horizon_s = _positive("horizon_s", horizon_s)
        self.horizon = int(round(self.horizon_s / config.dt))
        if self.horizon < 1:
            raise ValueError(
                f"horizon_s must be at least one step (dt = {config.dt} s), got {horizon_s!r}"
            )
        self.weights = config.reward_weights if weights is None else weights
        if not isinstance(self.weights, RewardWeights):
            raise ValueError(f"weights must be a RewardWeights, got {weights!r}")
        default = DEFAULT_LQR_MULTIPLIERS if steering_model == "none" else DEFAULT_FF_MULTIPLIERS
        self.multipliers = default if multipliers is None else multipliers
        if not isinstance(self.multipliers, LQRMultipliers):
            raise ValueError(f"multipliers must be an LQRMultipliers, got {multipliers!r}")
        self.oscillator = SteeringOscillator() if oscillator is None else oscillator
        if not isinstance(self.oscillator, SteeringOscillator):
            raise ValueError(f"oscillator must be a SteeringOscillator, got {oscillator!r}")
        self.relief_margin = _fraction("relief_margin", relief_margin)
        self.travel_margin = _fraction("travel_margin", travel_margin)
        self.travel_penalty = _positive("travel_penalty", travel_penalty)
        self.relief_penalty = _positive("relief_penalty", relief_penalty)
        self.peak_weight = _positive("peak_weight", peak_weight, allow_zero=True)
        for flag, value in (("constraints", constraints), ("interior", interior)):
            if not isinstance(value, bool):
                raise ValueError(f"{flag} must be a bool, got {value!r}")
        self.constraints, self.interior = constraints, interior
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.solver = solver
        for label, value in (("solver_settings", solver_settings), ("osqp_settings", osqp_settings)):
            if value is not None and not isinstance(value, dict):
                raise ValueError(f"{label} must be a dict, got {value!r}")
        self.osqp_settings = {**OSQP_SETTINGS, **(osqp_settings or {})}
        if solver == "osqp":
            self.solver_settings = {**self.osqp_settings, **(solver_settings or {})}
        else:
            self.solver_settings = {**DAQP_SETTINGS, **(solver_settings or {})}
        self.scales = sim.observation_scales(config)
        d_scales = np.array([sim.SCALE_STEERING, sim.SCALE_STEERING_RATE])
        Adist = scipy.linalg.expm(self.oscillator.continuous() * config.dt)
        self._Adist = Adist / d_scales[:, None] * d_scales[None, :]  # scaled oscillator step
        self._problems = GainSchedule(self._build, self.name)
        self.solve_times: list[float] = []  # s, CPU time of each step's QP (update + solve)
        self.statuses: dict[str, int] = {}
        self.iterations: list[int] = []  # the solver's iterations per step
        self.fallbacks = 0  # steps that applied the fallback, over the policy's life
        self.reset()

    # ---- problem construction ------------------------------------------------------------------

    speed_key = staticmethod(speed_key)

    def problem(self, speed: float) -> MPCProblem:
        """The cached QP at the grid point nearest ``speed`` (m/s)."""
        return self._problems.at(speed)

    def _rows(self, N: int, A: np.ndarray, B: np.ndarray, e: np.ndarray, Q: np.ndarray,
              R: np.ndarray, P_xx: np.ndarray, P_xd: np.ndarray, C_s: np.ndarray,
              subs: list[tuple[np.ndarray, np.ndarray, np.ndarray]], peak: bool) -> QPRows:  # fmt: skip
        nu, nz, nt = _NU * N, _NZ * N, int(peak)
        n_p = _NZ + N + 2
        iw, idN = _NZ, _NZ + N  # parameter columns: z0, w, d_N
        ny = nu + nz + nt
        H = np.zeros((ny, ny))
        H[:nu, :nu] = np.kron(np.eye(N), 2 * R)
        H[nu : nu + nz - _NZ, nu : nu + nz - _NZ] = np.kron(np.eye(N - 1), 2 * Q)
        H[nu + nz - _NZ : nu + nz, nu + nz - _NZ : nu + nz] = 2 * P_xx
        if peak:
            H[-1, -1] = 2 * self.peak_weight
        q0 = np.zeros(ny)
        Qp = np.zeros((ny, n_p))
        Qp[nu + nz - _NZ : nu + nz, idN:] = 2 * P_xd  # the terminal cross term 2 z_N' P_xd d_N
        # dynamics: z_{k+1} - A z_k - B u_k - e w_k = 0 (z_0 a parameter)
        Eu, Ez, Ep = np.zeros((nz, nu)), np.eye(nz), np.zeros((nz, n_p))
        for k in range(N):
            r = slice(_NZ * k, _NZ * (k + 1))
            Eu[r, _NU * k : _NU * (k + 1)] = -B
            Ep[r, iw + k] = -e
            if k == 0:
                Ep[r, :_NZ] = -A
            else:
                Ez[r, _NZ * (k - 1) : _NZ * k] = -A
        Cu, Cz, Ct, Cp, lo, hi, pen, names = [], [], [], [], [], [], [], []

        def add(name: str, cu: np.ndarray, cz: np.ndarray, ct: np.ndarray, cp: np.ndarray,
                lower: np.ndarray, upper: np.ndarray, penalty: float = 0.0) -> None:  # fmt: skip
            Cu.append(cu), Cz.append(cz), Ct.append(ct), Cp.append(cp)
            lo.append(lower), hi.append(upper)
            pen.append(np.full(len(lower), penalty)), names.extend([name] * len(lower))

        if self.constraints:
            sel = np.zeros((2, _NZ))
            sel[0, _DP[0]] = sel[1, _DP[1]] = 1.0
            limit = 1.0 - self.relief_margin  # dP is scaled by P_s
            m = 2 * N
            zeros_t, zeros_p, zeros_u = np.zeros((m, nt)), np.zeros((m, n_p)), np.zeros((m, nu))
            add("relief", zeros_u, np.kron(np.eye(N), sel), zeros_t, zeros_p,
                np.full(m, -limit), np.full(m, limit), self.relief_penalty)  # fmt: skip
            for A_t, B_t, e_t in subs:  # the pressures at an interior instant of every step
                cu, cz, cp = np.zeros((m, nu)), np.zeros((m, nz)), np.zeros((m, n_p))
                for j in range(N):
                    r = slice(2 * j, 2 * j + 2)
                    cu[r, _NU * j : _NU * (j + 1)] = sel @ B_t
                    cp[r, iw + j] = sel @ e_t
                    if j == 0:
                        cp[r, :_NZ] = sel @ A_t
                    else:
                        cz[r, _NZ * (j - 1) : _NZ * j] = sel @ A_t
                add("relief interior", cu, cz, zeros_t, cp, np.full(m, -limit), np.full(m, limit),
                    self.relief_penalty)  # fmt: skip
            limit = 1.0 - self.travel_margin
            add("travel", zeros_u, np.kron(np.eye(N), C_s), zeros_t, zeros_p,
                np.full(m, -limit), np.full(m, limit), self.travel_penalty)  # fmt: skip
            if peak:
                selR = np.zeros((2, _NZ))
                selR[0, _R[0]] = selR[1, _R[1]] = 1.0
                Rz = np.kron(np.eye(N), selR)
                add("peak", zeros_u, Rz, -np.ones((m, 1)), zeros_p, np.full(m, -np.inf),
                    np.zeros(m))  # R - t <= 0
                add("peak", zeros_u, Rz, np.ones((m, 1)), zeros_p, np.zeros(m),
                    np.full(m, np.inf))  # R + t >= 0
        if not Cu:
            empty = np.zeros((0, 1))
            return QPRows(H, q0, Qp, Eu, Ez, Ep, np.zeros((0, nu)), np.zeros((0, nz)),
                          np.zeros((0, nt)), np.zeros((0, n_p)), empty[:, 0], empty[:, 0],
                          np.zeros(0, bool), (), np.zeros(0))  # fmt: skip
        penalty = np.concatenate(pen)
        return QPRows(H, q0, Qp, Eu, Ez, Ep, np.vstack(Cu), np.vstack(Cz), np.vstack(Ct),
                      np.vstack(Cp), np.concatenate(lo), np.concatenate(hi), penalty > 0,
                      tuple(names), penalty)  # fmt: skip

    def _build(self, speed: float) -> MPCProblem:
        config, N = self.config, self.horizon
        design = design_lqr(config, speed, self.multipliers, self.weights, self.oscillator)
        A, B, e = design.A[:_NZ, :_NZ], design.B[:_NZ], design.A[:_NZ, _NZ]
        Q, R = design.Q[:_NZ, :_NZ], design.R
        P_xx, P_xd = design.P[:_NZ, :_NZ], design.P[:_NZ, _NZ:]
        if self.steering_model == "none":
            # the plain LQR's terminal cost: its own Riccati solution, no steering states
            plain = design_lqr(config, speed, self.multipliers, self.weights, None)
            P_xx, P_xd = plain.P, np.zeros((_NZ, 2))
        model = TruckModel(
            speed, vehicle=config.vehicle, actuator=config.actuator, variant=config.variant
        ).antisymmetric()
        C_s, _, _ = model.output_matrix(["susp_roll_f", "susp_roll_r"])
        by_name = sim.state_scales(config)
        scales10 = np.array([by_name[name] for name in AXLE_STATE_NAMES])
        C_s = C_s * scales10[None, :] / config.vehicle.susp_roll_max
        # the env's interior sub-step instants, and the plant's exact transition over each
        interior = substep_times(config.dt, config.valve_substeps)[:-1] if self.interior else ()
        subs = [scaled_transition(model, config, t) for t in interior]
        peak = self.peak_weight > 0 and self.constraints
        rows = self._rows(N, A, B, e, Q, R, P_xx, P_xd, C_s, subs, peak)
        # the predicted states: z = Zu u + Zp p (Ez is unit lower block-bidiagonal)
        Z = scipy.linalg.solve_triangular(rows.Ez, -np.hstack([rows.Eu, rows.Ep]), lower=True,
                                          unit_diagonal=True)  # fmt: skip
        Zu, Zp = Z[:, : _NU * N], Z[:, _NU * N :]
        if self.solver == "daqp":
            qp: Any = _CondensedQP(rows, Zu, Zp, peak, self.solver_settings, self.constraints)
        else:
            qp = _SparseQP(rows, peak, self.solver_settings, self.constraints)
        stack = (lambda i: np.stack([s[i] for s in subs]) if subs else np.zeros((0, _NZ)))  # noqa: E731
        return MPCProblem(design, N, A, B, e, P_xd, C_s, tuple(interior), stack(0), stack(1),
                          stack(2), rows, Zu, Zp, self.solver, qp, qp.n, qp.n_constraints, peak)  # fmt: skip

    # ---- steering ahead ------------------------------------------------------------------------

    def predicted_steering(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The steering ``w_k`` held over steps ``0..N-1`` and the steering state ``d_N`` at ``N``.

        Scaled units (angle / ``SCALE_STEERING``, rate / ``SCALE_STEERING_RATE``).

        :param observation: one scaled observation ``(obs_dim,)``.
        """
        N, dt = self.horizon, self.config.dt
        d0 = observation[[STEERING_OBS_INDEX, STEERING_RATE_OBS_INDEX]].astype(float)
        if self.steering_model == "none":
            return np.zeros(N), np.zeros(2)
        if self.steering_model == "oscillator":
            w = np.empty(N)
            d = d0
            for k in range(N):
                w[k] = d[0]
                d = self._Adist @ d
            return w, d
        # preview: samples at t = j * interval, j = 1..n (the angle, scaled like delta_f)
        interval = self.config.preview_stride * dt
        n = len(sim.STATE_OBS_NAMES)  # the preview samples follow the state entries
        samples = observation[n : n + self.config.n_preview].astype(float)
        t_s = interval * np.arange(samples.size + 1)
        v_s = np.concatenate([[d0[0]], samples])
        t = dt * np.arange(N + 1)
        w_all = np.interp(t, t_s, v_s)  # held flat past the last sample; replaced below
        slope = (v_s[-1] - v_s[-2]) / interval  # scaled angle per second
        d_last = np.array([v_s[-1], slope * sim.SCALE_STEERING / sim.SCALE_STEERING_RATE])
        k_last = int(round(t_s[-1] / dt))
        if k_last < N:
            d = d_last
            for k in range(k_last, N + 1):
                w_all[k] = d[0]
                if k == N:
                    break
                d = self._Adist @ d
            return w_all[:N], d
        segment = min(int(t[N] // interval), samples.size - 1)  # the sample interval holding t_N
        rate_N = (v_s[segment + 1] - v_s[segment]) / interval  # its secant slope
        return w_all[:N], np.array([w_all[N], rate_N * sim.SCALE_STEERING / sim.SCALE_STEERING_RATE])

    # ---- one solve -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the episode: warm starts, plans, the peak so far and the episode's fallbacks."""
        self._workspaces: dict[int, tuple[int, Any]] = {}
        self._plans: dict[int, np.ndarray] = {}
        self._peak_so_far: dict[int, float] = {}
        self.episode_fallbacks = 0

    def _parameters(self, observation: np.ndarray) -> tuple[MPCProblem, np.ndarray, np.ndarray,
                                                           np.ndarray]:  # fmt: skip
        speed = float(observation[SPEED_OBS_INDEX] * self.scales[SPEED_OBS_INDEX])
        prob = self.problem(speed)
        z0 = observation[: len(STATE_NAMES)].astype(float) @ PROJECTION_10.T
        w, d_N = self.predicted_steering(observation)
        return prob, z0, w, prob.parameters(z0, w, d_N)

    def prepare(self, observation: np.ndarray, row: int = 0) -> None:
        """Before an episode's first step: build the QP of its speed and the row's solver
        workspace (what a controller on a truck holds ready, tabulated over the speed grid), so
        that the steps' times are the steps' own.

        :param observation: the episode's first scaled observation ``(obs_dim,)``.
        :param row: the batch row.
        """
        obs = np.asarray(observation, dtype=float).reshape(-1)
        prob, z0, _, p = self._parameters(obs)
        if row not in self._workspaces or self._workspaces[row][0] != id(prob):
            peak = self._peak_start(row, z0) if prob.peak else 0.0
            # set up with these data, updated again at the step (which may see others)
            self._workspaces[row] = (id(prob), prob.qp.new_workspace(p, peak), False)

    def _peak_start(self, row: int, z0: np.ndarray) -> float:
        return max(self._peak_so_far.get(row, 0.0), float(np.abs(z0[list(_R)]).max()))

    def solve(self, observation: np.ndarray, row: int = 0) -> Prediction:
        """Solve the QP of one scaled observation; the episode memory is that of batch row ``row``.

        A solve that does not converge within the solver's bound gives the fallback plan (the
        previous plan shifted, or LQR-FF's move clipped), its status ``"fallback: <status>"``.
        """
        prob, z0, w, p = self._parameters(observation)
        N = prob.horizon
        start = time.process_time()
        peak = 0.0
        if prob.peak:
            peak = self._peak_so_far[row] = self._peak_start(row, z0)
        found = self._workspaces.get(row)
        fresh = found is None or found[0] != id(prob)
        if fresh:  # a new episode (or row, or speed) starts cold: independent of the last one
            workspace = prob.qp.new_workspace(p, peak)
        else:
            workspace, fresh = found[1], found[2]
        self._workspaces[row] = (id(prob), workspace, False)
        u, status, iterations = prob.qp.solve(workspace, p, peak, fresh)
        if u is None:
            self.fallbacks += 1
            self.episode_fallbacks += 1
            status = f"fallback: {status}"
            plan = self._plans.get(row)
            if plan is not None and plan.shape == (N, _NU):  # the last plan, one step on
                u_seq = np.vstack([plan[1:], plan[-1:]])
            else:  # no plan yet: LQR-FF's move, clipped to the current limit
                d0 = observation[[STEERING_OBS_INDEX, STEERING_RATE_OBS_INDEX]].astype(float)
                u0 = np.clip(-prob.design.K @ np.concatenate([z0, d0]), -1.0, 1.0)
                u_seq = np.tile(u0, (N, 1))
        else:
            u_seq = u.reshape(N, _NU)
        self._plans[row] = u_seq
        self.solve_times.append(time.process_time() - start)
        self.statuses[status] = self.statuses.get(status, 0) + 1
        self.iterations.append(iterations)
        z = np.vstack([z0, prob.states(u_seq, p)])
        s = z[1:] @ prob.C_s.T
        slack = np.maximum(np.abs(s) - (1.0 - self.travel_margin), 0.0) if self.constraints else (
            np.zeros((N, 2)))  # fmt: skip
        return Prediction(u_seq, z, w, slack, status, iterations)

    def act(self, observations: np.ndarray) -> np.ndarray:
        u = np.zeros((observations.shape[0], 2))
        for row, obs in enumerate(observations):
            u[row] = self.solve(obs, row).u[0]
        u = np.clip(u, -1.0, 1.0)
        if self.action_dim == 2:
            return u
        return np.stack([-u[:, 0], u[:, 0], -u[:, 1], u[:, 1]], axis=1)

    def solve_time_stats(self) -> dict[str, float]:
        """Mean, median and max of the recorded per-step solve times (CPU ms), their count, the
        most iterations of a step and the fallbacks."""
        t = 1e3 * np.asarray(self.solve_times)
        if t.size == 0:
            return {"mean_ms": math.nan, "median_ms": math.nan, "max_ms": math.nan, "steps": 0,
                    "max_iterations": 0, "fallbacks": self.fallbacks}  # fmt: skip
        return {"mean_ms": float(t.mean()), "median_ms": float(np.median(t)),
                "max_ms": float(t.max()), "steps": int(t.size),
                "max_iterations": int(max(self.iterations)), "fallbacks": self.fallbacks}  # fmt: skip


def make_mpc(env: Any, preview: bool = False, **kwargs: Any) -> MPCPolicy:
    """The baseline ``mpc`` (``preview=False``) or ``mpc_preview`` (``preview=True``) for ``env``.

    :param env: a TruckRoll env; for ``preview=True`` made with ``steering_preview > 0``.
    :param preview: read the true steering ahead from the observation instead of predicting it.
    :param kwargs: further :class:`MPCPolicy` arguments.
    """
    if not isinstance(preview, bool):
        raise ValueError(f"preview must be a bool, got {preview!r}")
    return MPCPolicy(env, steering_model="preview" if preview else "oscillator", **kwargs)
