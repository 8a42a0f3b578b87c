"""Receding-horizon MPC baselines for TruckRoll-v0 on OSQP: ``mpc`` (causal) and ``mpc_preview``.

Every step, :class:`MPCPolicy` solves a sparse quadratic program over a horizon of ``N`` control
steps on the same design problem as the LQR baselines (:func:`agents.controllers.lqr.design_system`: the
10-state antisymmetric model discretised at the env's ``dt``, in the scaled observation
coordinates, the env's quadratic stage cost with tuning multipliers) and applies the first move:

    minimise   sum_{k<N} z_k' Q z_k + u_k' R u_k  +  [z_N; d_N]' P [z_N; d_N]
               + rho_travel sum_k (e_f,k + e_r,k)  +  w_peak t^2
    subject to z_{k+1} = A z_k + B u_k + e w_k          (w_k: the predicted steering, held)
               |u_k| <= 1                                (|i| <= i_max)
               |dP_k| <= P_s (1 - relief_margin)         (relief valves shut)
               |s_k| <= 1 - travel_margin + e_k, e_k >= 0 (s: suspension roll / susp_roll_max)
               |R_k| <= t, t >= the episode's peak so far (only with w_peak > 0)

``P`` is the stabilising Riccati solution of the matching infinite-horizon LQR
(:func:`agents.controllers.lqr.design_lqr`), augmented by the steering oscillator of the LQR-FF, and ``d_N``
the predicted steering state at the end of the horizon. With no constraint active the first move
is then exactly the LQR's (Bellman's principle: ``z'Pz`` is the LQR's cost-to-go), which the tests
pin: the constraints are all the MPC adds. The travel limit is soft with an exact (L1) penalty, so
the QP is always feasible; the relief and current limits are hard.

The steering ahead, ``w_k``, is

* ``"none"``: zero (the plain LQR's belief; only for the equality test with :class:`LQRPolicy`);
* ``"oscillator"`` (``mpc``): predicted from the measured angle and rate by the LQR-FF's steering
  oscillator (:class:`agents.controllers.lqr.SteeringOscillator`), exactly its disturbance model;
* ``"preview"`` (``mpc_preview``): the env's steering preview (``steering_preview=T``: samples
  0.1 s apart), linearly interpolated to the ``dt`` grid, and beyond ``T`` the oscillator started
  from the last preview sample and the slope of the last two.

The QP is built once per 0.5 km/h speed grid point (like the LQR gains); each step only updates
its vectors (initial state, steering, terminal linear term, the peak so far) and warm-starts from
the previous step's solution (as is: shifting it by one step measured more iterations). Per-step solve times are recorded
(:attr:`MPCPolicy.solve_times`, :meth:`MPCPolicy.solve_time_stats`).

Run ``python -m agents.evaluation.baselines mpc`` for the table of ``docs/mpc.md``.

>>> import gymnasium as gym
>>> import truckroll_env
>>> env = gym.make("TruckRoll-v0")
>>> obs, _ = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 85})
>>> policy = make_mpc(env, preview=False)
>>> action, state = policy.predict(obs)
>>> action.shape, state is None, len(policy.solve_times)
((4,), True, 1)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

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
from truckroll_env.model import AXLE_STATE_NAMES, STATE_NAMES, TruckModel, state_index
from truckroll_env.reward import RewardWeights

STEERING_MODELS = ("none", "oscillator", "preview")

# ---- defaults (see docs/mpc.md for the measurements behind them) -------------------------------
HORIZON_S = 1.0  # s, prediction horizon: 1.5 and 2.5 s measured no better (docs/mpc.md)
RELIEF_MARGIN = 0.02  # relative margin under P_s: OSQP's tolerance must not open the valve (assumed)
TRAVEL_MARGIN = 0.02  # relative margin under susp_roll_max: the same reason (assumed)
TRAVEL_PENALTY = 1e3  # exact-penalty weight per unit of normalised travel excess per step (assumed)
PEAK_WEIGHT = 10.0  # weight of the peak term w t^2 (0: none); chosen on training cases (docs/mpc.md)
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
_NZ, _NU = 10, 2
_DP = tuple(state_index(("dP_f", "dP_r"), AXLE_STATE_NAMES).tolist())  # its pressures
_R = (4, 5)  # scaled phi_uf, phi_ur are R_f, R_r (their observation scale is the lift-off roll)


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """The QP of one speed, built once: ``min x'Hx/2 + q'x`` s.t. ``l <= G x <= h``.

    Variables ``[u_0 .. u_{N-1}, z_1 .. z_N, e_1 .. e_N, (t)]``; scaled coordinates.

    :param design: the augmented LQR design (plant, oscillator, ``P``).
    :param horizon: ``N`` (steps).
    :param A: plant matrix (10, 10); ``B`` (10, 2); ``e`` the steering column (10,).
    :param P_xd: the terminal cross term (10, 2) of ``P``.
    :param C_s: normalised suspension-roll rows (2, 10), ``|C_s z| <= 1`` is the travel limit.
    :param solver: the OSQP instance; ``lower``, ``upper`` its nominal bounds, ``q`` its nominal
        linear cost (the per-step parts are overwritten before each solve).
    :param n_variables: QP columns; ``n_constraints`` its rows (dynamics included).
    :param peak: whether the peak term (the last variable ``t``) is in.
    """

    design: LQRDesign
    horizon: int
    A: np.ndarray
    B: np.ndarray
    e: np.ndarray
    P_xd: np.ndarray
    C_s: np.ndarray
    solver: Any
    lower: np.ndarray
    upper: np.ndarray
    q: np.ndarray
    n_variables: int
    n_constraints: int
    peak: bool

    @property
    def iz(self) -> int:
        return _NU * self.horizon

    @property
    def ie(self) -> int:
        return (_NU + _NZ) * self.horizon


@dataclass(frozen=True)
class Prediction:
    """The optimal predicted trajectory of one solve (scaled coordinates).

    :param u: normalised currents ``(N, 2)``; ``z``: states ``(N + 1, 10)`` (``z[0]`` measured);
    :param steering: the predicted steering ``w_k`` ``(N,)`` (scaled by ``SCALE_STEERING``);
    :param slack: the travel slacks ``(N, 2)``; ``status``: OSQP's status text.
    """

    u: np.ndarray
    z: np.ndarray
    steering: np.ndarray
    slack: np.ndarray
    status: str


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


class MPCPolicy(BasePolicy):
    """Gain-scheduled constrained MPC on the env's ``"state"`` observation, solved by OSQP.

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
    :param peak_weight: weight of the predicted peak ``max |R|`` over the horizon (-), >= 0.
    :param constraints: False drops every constraint (the unconstrained MPC: the LQR's move).
    :param osqp_settings: overrides of :data:`OSQP_SETTINGS`.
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
        peak_weight: float = PEAK_WEIGHT,
        constraints: bool = True,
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
        self.peak_weight = _positive("peak_weight", peak_weight, allow_zero=True)
        if not isinstance(constraints, bool):
            raise ValueError(f"constraints must be a bool, got {constraints!r}")
        self.constraints = constraints
        self.osqp_settings = {**OSQP_SETTINGS, **(osqp_settings or {})}
        self.scales = sim.observation_scales(config)
        d_scales = np.array([sim.SCALE_STEERING, sim.SCALE_STEERING_RATE])
        Adist = scipy.linalg.expm(self.oscillator.continuous() * config.dt)
        self._Adist = Adist / d_scales[:, None] * d_scales[None, :]  # scaled oscillator step
        self._problems = GainSchedule(self._build, self.name)
        self.solve_times: list[float] = []  # s, wall time of each step's QP (update + solve)
        self.statuses: dict[str, int] = {}
        self.reset()

    # ---- problem construction ------------------------------------------------------------------

    speed_key = staticmethod(speed_key)

    def problem(self, speed: float) -> MPCProblem:
        """The cached QP at the grid point nearest ``speed`` (m/s)."""
        return self._problems.at(speed)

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

        peak = self.peak_weight > 0 and self.constraints
        nu, nz = _NU * N, _NZ * N
        ne = 2 * N if self.constraints else 0
        n = nu + nz + ne + int(peak)
        iz, ie = nu, nu + nz
        # Hessian (OSQP's 1/2 x'Hx): 2 R per move, 2 Q per state, 2 P_xx on z_N
        H_blocks = [sp.kron(sp.eye(N), 2 * R), sp.kron(sp.eye(N - 1), 2 * Q), sp.csc_matrix(2 * P_xx)]
        # the peak term w t^2 (quadratic: a linear w t leaves OSQP an LP-like problem that
        # measured 3-6 times more iterations and often hit max_iter); the L1 slacks are linear
        tail_diag = np.concatenate([np.zeros(ne), np.full(int(peak), 2 * self.peak_weight)])
        H = sp.block_diag(H_blocks + [sp.diags(tail_diag)], "csc")
        q = np.zeros(n)
        q[ie : ie + ne] = self.travel_penalty
        rows: list[sp.spmatrix] = []
        lower: list[np.ndarray] = []
        upper: list[np.ndarray] = []
        # dynamics: z_{k+1} - A z_k - B u_k = e w_k (+ A z_0 at k = 0)
        dyn = sp.lil_matrix((nz, n))
        for k in range(N):
            r = slice(_NZ * k, _NZ * (k + 1))
            dyn[r, iz + _NZ * k : iz + _NZ * (k + 1)] = np.eye(_NZ)
            dyn[r, _NU * k : _NU * (k + 1)] = -B
            if k > 0:
                dyn[r, iz + _NZ * (k - 1) : iz + _NZ * k] = -A
        rows.append(dyn.tocsc())
        lower.append(np.zeros(nz))
        upper.append(np.zeros(nz))
        if self.constraints:
            Iu = sp.hstack([sp.eye(nu), sp.csc_matrix((nu, n - nu))])
            rows.append(Iu)
            lower.append(-np.ones(nu))
            upper.append(np.ones(nu))
            sel = np.zeros((2, _NZ))
            sel[0, _DP[0]] = sel[1, _DP[1]] = 1.0
            relief = sp.hstack(
                [sp.csc_matrix((2 * N, nu)), sp.kron(sp.eye(N), sel), sp.csc_matrix((2 * N, n - nu - nz))]
            )
            rows.append(relief)
            limit = 1.0 - self.relief_margin  # dP is scaled by P_s
            lower.append(-limit * np.ones(2 * N))
            upper.append(limit * np.ones(2 * N))
            travel_z = sp.kron(sp.eye(N), C_s)
            tail = sp.csc_matrix((2 * N, int(peak)))
            zeros_u = sp.csc_matrix((2 * N, nu))
            limit = 1.0 - self.travel_margin
            rows.append(sp.hstack([zeros_u, travel_z, -sp.eye(2 * N), tail]))  # s - e <= limit
            lower.append(-np.inf * np.ones(2 * N))
            upper.append(limit * np.ones(2 * N))
            rows.append(sp.hstack([zeros_u, travel_z, sp.eye(2 * N), tail]))  # s + e >= -limit
            lower.append(-limit * np.ones(2 * N))
            upper.append(np.inf * np.ones(2 * N))
            rows.append(sp.hstack([sp.csc_matrix((ne, nu + nz)), sp.eye(ne), tail]))  # e >= 0
            lower.append(np.zeros(ne))
            upper.append(np.inf * np.ones(ne))
            if peak:
                selR = np.zeros((2, _NZ))
                selR[0, _R[0]] = selR[1, _R[1]] = 1.0
                Rz = sp.kron(sp.eye(N), selR)
                col = sp.csc_matrix(np.ones((2 * N, 1)))
                zeros_e = sp.csc_matrix((2 * N, ne))
                rows.append(sp.hstack([zeros_u, Rz, zeros_e, -col]))  # R - t <= 0
                lower.append(-np.inf * np.ones(2 * N))
                upper.append(np.zeros(2 * N))
                rows.append(sp.hstack([zeros_u, Rz, zeros_e, col]))  # R + t >= 0
                lower.append(np.zeros(2 * N))
                upper.append(np.inf * np.ones(2 * N))
                last = np.zeros((1, n))
                last[0, -1] = 1.0
                rows.append(sp.csc_matrix(last))  # t >= peak so far (updated each step)
                lower.append(np.zeros(1))
                upper.append(np.inf * np.ones(1))
        G = sp.vstack(rows, "csc")
        lo, hi = np.concatenate(lower), np.concatenate(upper)
        solver = osqp.OSQP()
        solver.setup(sp.triu(H, format="csc"), q, G, lo, hi, **self.osqp_settings)
        return MPCProblem(design, N, A, B, e, P_xd, C_s, solver, lo, hi, q, n, G.shape[0], peak)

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
        """Forget the episode: warm starts and the peak so far."""
        self._warm: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}
        self._peak_so_far: dict[int, float] = {}

    def solve(self, observation: np.ndarray, row: int = 0) -> Prediction:
        """Solve the QP of one scaled observation; the episode memory is that of batch row ``row``."""
        speed = float(observation[SPEED_OBS_INDEX] * self.scales[SPEED_OBS_INDEX])
        prob = self.problem(speed)
        N = prob.horizon
        start = time.perf_counter()
        z0 = observation[: len(STATE_NAMES)].astype(float) @ PROJECTION_10.T
        w, d_N = self.predicted_steering(observation)
        b = np.outer(w, prob.e).reshape(-1)
        b[:_NZ] += prob.A @ z0
        lo, hi = prob.lower.copy(), prob.upper.copy()
        lo[: _NZ * N] = hi[: _NZ * N] = b
        q = prob.q.copy()
        q[prob.iz + _NZ * (N - 1) : prob.iz + _NZ * N] = 2 * prob.P_xd @ d_N
        if prob.peak:
            peak = max(self._peak_so_far.get(row, 0.0), float(np.abs(z0[list(_R)]).max()))
            self._peak_so_far[row] = peak
            lo[-1] = peak
        prob.solver.update(q=q, l=lo, u=hi)
        warm = self._warm.get(row)
        if warm is not None and warm[0] == id(prob):
            prob.solver.warm_start(x=warm[1], y=warm[2])
        else:  # a new episode (or row) starts cold: the result must not depend on the last one
            # (adaptive rho persists in the solver, so it is reset too)
            prob.solver.update_settings(rho=self.osqp_settings.get("rho", DEFAULT_RHO))
            prob.solver.warm_start(x=np.zeros(prob.n_variables), y=np.zeros(prob.n_constraints))
        result = prob.solver.solve(raise_error=False)  # a failed solve falls back, below
        self.solve_times.append(time.perf_counter() - start)
        status = str(result.info.status)
        self.statuses[status] = self.statuses.get(status, 0) + 1
        x = result.x
        if x is None or not np.all(np.isfinite(x)):
            # no solution (cannot happen when feasible): the LQR move, clipped
            u0 = -prob.design.K @ np.concatenate([z0, observation[[STEERING_OBS_INDEX, STEERING_RATE_OBS_INDEX]]])
            u = np.tile(np.clip(u0, -1, 1), (N, 1))
            z = np.vstack([z0, np.zeros((N, _NZ))])
            return Prediction(u, z, w, np.zeros((N, 2)), status)
        self._warm[row] = (id(prob), x, result.y)  # unshifted: measured fewer iterations than shifted
        u = x[: _NU * N].reshape(N, _NU)
        z = np.vstack([z0, x[prob.iz : prob.iz + _NZ * N].reshape(N, _NZ)])
        ne = prob.ie + (2 * N if self.constraints else 0)
        slack = x[prob.ie : ne].reshape(-1, 2) if self.constraints else np.zeros((N, 2))
        return Prediction(u, z, w, slack, status)

    def act(self, observations: np.ndarray) -> np.ndarray:
        u = np.zeros((observations.shape[0], 2))
        for row, obs in enumerate(observations):
            u[row] = self.solve(obs, row).u[0]
        u = np.clip(u, -1.0, 1.0)
        if self.action_dim == 2:
            return u
        return np.stack([-u[:, 0], u[:, 0], -u[:, 1], u[:, 1]], axis=1)

    def solve_time_stats(self) -> dict[str, float]:
        """Mean, median and max of the recorded per-step solve times (ms), and their count."""
        t = 1e3 * np.asarray(self.solve_times)
        if t.size == 0:
            return {"mean_ms": math.nan, "median_ms": math.nan, "max_ms": math.nan, "steps": 0}
        return {"mean_ms": float(t.mean()), "median_ms": float(np.median(t)),
                "max_ms": float(t.max()), "steps": int(t.size)}  # fmt: skip


def make_mpc(env: Any, preview: bool = False, **kwargs: Any) -> MPCPolicy:
    """The baseline ``mpc`` (``preview=False``) or ``mpc_preview`` (``preview=True``) for ``env``.

    :param env: a TruckRoll env; for ``preview=True`` made with ``steering_preview > 0``.
    :param preview: read the true steering ahead from the observation instead of predicting it.
    :param kwargs: further :class:`MPCPolicy` arguments.
    """
    if not isinstance(preview, bool):
        raise ValueError(f"preview must be a bool, got {preview!r}")
    return MPCPolicy(env, steering_model="preview" if preview else "oscillator", **kwargs)

