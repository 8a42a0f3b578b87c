"""The clairvoyant bound: the least peak load transfer any current sequence can reach.

For one episode (plant, steering), :func:`clairvoyant_bound` finds the valve currents that
minimise the peak ``z = max_k max(|R_f,k|, |R_r,k|)`` over the episode, knowing the whole future
steering, on the env's own discrete plant and within the env's limits:

* the valve current ``|i_j,k| <= i_max``;
* the relief pressure ``|dP_j| <= P_s`` at every step's end and at every interior sub-step
  instant ``t_k + j dt / K`` (``K`` the env's ``valve_substeps``), as a constraint: the instants
  at which the env decides whether a relief valve opens, so that no relief valve ever opens on
  the optimal sequence and every step is the env's one exact product (the plant stays linear);
* the suspension travel ``|phi_k - phi_u,k| <= susp_roll_max`` per axle at every step.

It is a linear program (scipy's HiGHS, built by :mod:`agents.bounds.lp`), on the antisymmetric
10-state model, with the states as variables and the dynamics as sparse equality constraints. See
``docs/oracle.md`` for the formulation, its size and measured solve times.

:class:`ReplayPolicy` replays the optimum through the env like any policy;
:func:`simulate_actions` steps any open-loop sequence through the simulator core.

The bound is over sequences that keep the relief valves shut: "inside the physics". A policy
that opens them acts on the truck in a way the LP excludes (the pressure held at ``P_s`` while the
excess flow leaves); ``relax_relief=True`` gives the floor for every policy, relief valves open or
shut: the actuators as force sources bounded by ``A_p P_s`` at every instant
(:func:`agents.bounds.lp.force_source_plant`), loose because it ignores the valve.

Run ``python -m agents.bounds --manoeuvre dlc --speed-kmh 80 --amplitude-deg 2.2``; the causal
and preview bounds over a scenario set (:mod:`agents.bounds.preview`) are
``python -m agents.bounds preview --preview-s 0 0.5 1 2 inf --scenarios N --seed S --out DIR``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from agents.bounds.lp import (
    FORCE_SUBSTEPS,
    PRESSURES,
    TIE_BREAK,
    LPStats,
    block_bounds,
    block_columns,
    block_cuts,
    block_equalities,
    check_options,
    check_positive,
    force_source_plant,
    force_source_rows,
    output_rows,
    scaled_plant,
    solve,
    step_rows,
)
from agents.controllers.policy import BasePolicy
from truckroll_env import simulation as sim
from truckroll_env.core import TruckBatch, rollout
from truckroll_env.model import PRESSURE_INDEX
from truckroll_env.units import KMH


@dataclass(frozen=True, eq=False)
class BoundResult(LPStats):
    """The optimum of :func:`clairvoyant_bound` and what it predicts (SI units throughout).

    Time histories are sampled at ``t = k dt``, ``k = 0..steps`` (``k = 0`` is the reset state, as
    in the env's ``info`` after ``reset()``; entry ``k`` is what ``info`` reports after step ``k``).

    :param peak: the bound, ``max_k max(|R_f,k|, |R_r,k|)`` of the predicted histories (-).
    :param currents: optimal valve currents ``i_fl, i_fr, i_rl, i_rr`` per step (A), ``(steps, 4)``.
    :param actions: the same as normalised env actions ``i / i_max`` in [-1, 1], ``(steps, 4)``.
    :param time: sample instants (s), ``(steps + 1,)``.
    :param R_f: predicted front normalised load transfer (-), ``(steps + 1,)``; ``R_r`` rear.
    :param susp_roll_f: predicted front suspension roll ``phi - phi_uf`` (rad); ``susp_roll_r``.
    :param phi: predicted body roll (rad).
    :param pressures: predicted ``dP_fl, dP_fr, dP_rl, dP_rr`` (Pa), ``(steps + 1, 4)``.
    :param substep_pressures: strict form: the same at the interior sub-step instants of each
        step, ``t_k + j dt / K`` (``j = 1 .. K - 1``, ``K`` the env's ``valve_substeps``),
        ``(steps, K - 1, 4)`` (Pa), bounded like the step ends', so that the env's relief valves
        stay shut; relaxed form: the mean pressure of each of its sub-steps, ``(steps,
        force_substeps, 4)`` (Pa), and ``pressures`` past ``k = 0`` is NaN (not a variable).
    :param relax_relief: whether this is the relaxed-relief form (the actuators as force
        sources: it has no currents, and ``actions`` are zeros).
    :param susp_roll_max: the travel limit imposed (rad), or None without one.
    :param i_max: the current limit (A); ``P_s`` the relief pressure (Pa).
    :param tie_break: the weight of the L1 tie-break cost.
    The LP's size, times and status are :class:`~agents.bounds.lp.LPStats`'s fields.
    """

    peak: float
    currents: np.ndarray
    actions: np.ndarray
    time: np.ndarray
    R_f: np.ndarray
    R_r: np.ndarray
    susp_roll_f: np.ndarray
    susp_roll_r: np.ndarray
    phi: np.ndarray
    pressures: np.ndarray
    substep_pressures: np.ndarray
    relax_relief: bool
    susp_roll_max: float | None
    i_max: float
    P_s: float
    tie_break: float

    @property
    def steps(self) -> int:
        """Number of control steps."""
        return int(self.actions.shape[0])

    @property
    def dt(self) -> float:
        """Sample time (s)."""
        return float(self.time[1] - self.time[0])

    @property
    def peak_susp_roll(self) -> float:
        """Peak ``|phi - phi_u|`` over both axles (rad)."""
        return float(max(np.abs(self.susp_roll_f).max(), np.abs(self.susp_roll_r).max()))

    @property
    def peak_body_roll(self) -> float:
        """Peak ``|phi|`` (rad)."""
        return float(np.abs(self.phi).max())

    def antisymmetric_actions(self) -> np.ndarray:
        """The actions of the ``antisymmetric`` action mode, ``(steps, 2)``: ``i_f, i_r`` / i_max."""
        return self.actions[:, [1, 3]].copy()




def check_inputs(episode: Any, config: Any, steps: Any) -> int:
    if not isinstance(config, sim.EnvConfig):
        raise ValueError(f"config must be a truckroll_env.simulation.EnvConfig, got {config!r}")
    if not isinstance(episode, sim.Episode):
        raise ValueError(f"episode must be a truckroll_env.simulation.Episode, got {episode!r}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if not math.isclose(episode.plant.dt, config.dt, rel_tol=1e-12):
        raise ValueError(
            f"episode.plant.dt = {episode.plant.dt!r} s differs from config.dt = {config.dt!r} s; "
            "draw the episode with the same config"
        )
    if episode.plant.model.n_states != 14:
        raise ValueError("episode.plant must be the 14-state plant with actuators")
    return int(steps)


steering_sequence = sim.steering_sequence


def clairvoyant_bound(
    episode: sim.Episode,
    config: sim.EnvConfig,
    steps: int | None = None,
    *,
    travel_limit: bool = True,
    susp_roll_max: float | None = None,
    tie_break: float = TIE_BREAK,
    method: str = "highs-ipm",
    relax_relief: bool = False,
    force_substeps: int = FORCE_SUBSTEPS,
) -> BoundResult:
    """The current sequence of least peak ``max(|R_f|, |R_r|)``, knowing the future steering.

    The plant is the episode's (``x_{k+1} = Ad x_k + Bd1 delta_k + Bd2 u_k``, ``x_0 = 0``), with
    ``delta_k`` the steering the env holds over step ``k``; the limits are the env's, from
    ``config`` (``actuator.i_max``, ``actuator.P_s``, ``vehicle.susp_roll_max``).

    :param episode: the episode (``simulation.draw_episode`` or ``env.unwrapped.episode``).
    :param config: the env configuration the episode was drawn with (its dt and limits).
    :param steps: control steps of the horizon (default: the episode, ``config.episode_steps``).
    :param travel_limit: impose the suspension-travel limit (False drops it, for comparison).
    :param susp_roll_max: travel limit (rad) instead of ``config.vehicle.susp_roll_max``.
    :param tie_break: weight (-) of ``sum_k sum_j |i_j,k / i_max|`` added to the peak, to pick a
        tidy optimum among degenerate ones; it raises the peak by at most ``tie_break`` times that
        L1 norm (measured: 1e-5 at most on the suite). 0 disables it.
    :param method: the HiGHS solver of ``linprog``: ``"highs-ipm"`` (default, interior point with
        crossover: about 3 times faster here than simplex), ``"highs-ds"`` or ``"highs"``.
    :param relax_relief: the floor for every policy, relief valves open or shut: the actuators as
        force sources, ``|dP(t)| <= P_s`` at every instant and the valve ignored
        (:func:`agents.bounds.lp.force_source_plant`). It has no currents to replay.
    :param force_substeps: the relaxed form's resolution, sub-steps per step over which the
        mean pressure is a variable (a floor at every value; finer is tighter).
    :return: the optimum and its predicted time histories.
    :raises ValueError: on a bad argument (naming it and its value).
    :raises RuntimeError: if HiGHS does not find an optimum (naming its status), e.g. when the
        limits cannot all be met on this episode.
    """
    steps = check_inputs(episode, config, config.episode_steps if steps is None else steps)
    check_options(tie_break, method)
    if susp_roll_max is not None:
        limit: float | None = check_positive("susp_roll_max", susp_roll_max)
    else:
        limit = config.vehicle.susp_roll_max
    if not travel_limit:
        limit = None
    act = config.actuator
    i_max, P_s = act.i_max, act.P_s

    t0 = time.perf_counter()
    # scaled variables: x = S xs, u = i_max a (a the normalised current of one axle)
    plant = scaled_plant(episode.plant.model, config)
    delta = steering_sequence(episode, steps)
    N = steps
    # the chain of steps (step k from step k - 1's end, the first from rest), in the form asked
    if relax_relief:
        forces = force_source_plant(episode.plant.model, config, force_substeps)
        rows = force_source_rows(forces, np.arange(N) - 1, delta)
    else:
        rows = step_rows(plant, np.arange(N) - 1, delta)
    n = rows.n_state
    # columns: z | the states of steps 1..N | a+ | a- (strict) | the form's extra groups
    cols = block_columns(rows, N, 1)
    n_var = cols["end"].start
    A_eq = block_equalities(rows, sp.csr_matrix((rows.n_rows, 1)))
    b_eq = rows.b
    ix = cols["states"].start

    # peak: +-R_{f,r}(xs_k) - z <= 0, k = 1..N; travel: +-s_{f,r}(xs_k) <= limit
    G, z_col, b_row = output_rows(rows.Cs, limit, N)
    Z = sp.csr_matrix(np.tile(z_col, (N, 1)))  # one peak z for the whole episode
    A_ub = sp.hstack([Z, G, sp.csr_matrix((G.shape[0], n_var - ix - N * n))], format="csr")
    b_ub = np.tile(b_row, N)
    C_ub, c_ub = block_cuts(rows, cols, n_var)  # the form's own rows (the moments' tangents)
    A_ub, b_ub = sp.vstack([A_ub, C_ub], format="csr"), np.r_[b_ub, c_ub]

    # bounds: z >= 0; the form's own (pressures, currents, means, slack)
    lower = np.full(n_var, -np.inf)
    upper = np.full(n_var, np.inf)
    lower[0] = 0.0
    block_bounds(rows, cols, lower, upper)
    cost = np.zeros(n_var)
    cost[0] = 1.0
    if not relax_relief:
        cost[cols["a+"]] = cost[cols["a-"]] = 2.0 * tie_break  # an axle's current drives two
    build_time = time.perf_counter() - t0

    res, solve_time = solve(cost, A_ub, b_ub, A_eq, b_eq, lower, upper, method)
    if res.status != 0 or res.x is None:
        raise RuntimeError(
            f"HiGHS found no optimum for the clairvoyant bound (status {res.status}: "
            f"{res.message}) on {episode.manoeuvre.name} at {episode.speed / KMH:.1f} km/h, "
            f"amplitude {np.degrees(episode.manoeuvre.amplitude):.3g} deg, travel limit "
            f"{'none' if limit is None else f'{np.degrees(limit):.3g} deg'}"
        )

    S = plant.S
    y = np.vstack([np.zeros(n), res.x[cols["states"]].reshape(N, n)])
    x = y * S[None, :n]
    outputs = (y @ rows.Cs.T)
    R = outputs[:, :2]
    K = plant.substeps
    if relax_relief:
        a = np.zeros((N, 2))
        pressures = np.full((N + 1, 4), np.nan)
        pressures[0] = 0.0
        means = res.x[cols["mean_pressures"]].reshape(N, forces.substeps, 2) * P_s
        sub = np.stack([-means[..., 0], means[..., 0], -means[..., 1], means[..., 1]], axis=-1)
    else:
        a = res.x[cols["a+"]].reshape(N, 2) - res.x[cols["a-"]].reshape(N, 2)
        pressures = np.column_stack([-x[:, 6], x[:, 6], -x[:, 8], x[:, 8]])
        inner = res.x[cols["interior_pressures"]].reshape(N, K - 1, 2) * S[PRESSURES[0]]
        sub = np.stack([-inner[..., 0], inner[..., 0], -inner[..., 1], inner[..., 1]], axis=-1)
    actions = np.clip(np.column_stack([-a[:, 0], a[:, 0], -a[:, 1], a[:, 1]]), -1.0, 1.0)
    return BoundResult(
        peak=float(np.abs(R).max()),
        currents=actions * i_max,
        actions=actions,
        time=np.arange(N + 1) * config.dt,
        R_f=R[:, 0].copy(),
        R_r=R[:, 1].copy(),
        susp_roll_f=outputs[:, 2].copy(),
        susp_roll_r=outputs[:, 3].copy(),
        phi=x[:, 2].copy(),
        pressures=pressures,
        substep_pressures=sub,
        relax_relief=bool(relax_relief),
        status=int(res.status),
        message=str(res.message),
        solve_time=solve_time,
        build_time=build_time,
        susp_roll_max=limit,
        i_max=i_max,
        P_s=P_s,
        tie_break=float(tie_break),
        n_variables=n_var,
        n_equalities=A_eq.shape[0],
        n_inequalities=A_ub.shape[0],
    )


@dataclass(frozen=True, eq=False)
class Rollout:
    """Time histories of an open-loop current sequence on the env's plant (``k = 0..steps``).

    :param R_f: front load transfer (-); ``R_r`` rear.
    :param susp_roll_f: front suspension roll (rad); ``susp_roll_r`` rear.
    :param phi: body roll (rad).
    :param pressures: ``dP_fl, dP_fr, dP_rl, dP_rr`` (Pa), ``(steps + 1, 4)``.
    :param relief: per step, True where the relief clip acted (``(steps,)``).
    """

    R_f: np.ndarray
    R_r: np.ndarray
    susp_roll_f: np.ndarray
    susp_roll_r: np.ndarray
    phi: np.ndarray
    pressures: np.ndarray
    relief: np.ndarray

    @property
    def peak(self) -> float:
        """Peak ``max(|R_f|, |R_r|)`` (-)."""
        return float(max(np.abs(self.R_f).max(), np.abs(self.R_r).max()))


def simulate_actions(
    episode: sim.Episode,
    config: sim.EnvConfig,
    actions: np.ndarray | None,
    steps: int | None = None,
) -> Rollout:
    """Step the env's plant open loop through the simulator core (exact ZOH, relief clip).

    Unlike the env, it does not stop at lift-off, so the peak of a truck that would roll over is
    still the linear model's.

    :param episode: the episode.
    :param config: its env configuration.
    :param actions: normalised actions ``(steps, 4)`` in [-1, 1]; None for zero current.
    :param steps: steps to run (default: the episode length).
    """
    steps = check_inputs(episode, config, config.episode_steps if steps is None else steps)
    if actions is None:
        actions = np.zeros((steps, 4))
    actions = np.asarray(actions, dtype=float)
    if actions.shape != (steps, 4):
        raise ValueError(f"actions must have shape {(steps, 4)}, got {actions.shape}")
    independent = (
        config
        if config.action_mode == "independent" and config.observation == "state"
        else dataclasses.replace(config, action_mode="independent", observation="state")
    )
    core = TruckBatch(independent, 1)
    core.reset(episodes=[episode])
    out = np.zeros((steps + 1, 5))
    relief = np.zeros(steps, dtype=bool)
    pressures = np.zeros((steps + 1, 4))
    keys = ("R_f", "R_r", "susp_roll_f", "susp_roll_r", "phi")
    for k in range(steps):
        _, _, _, info = core.step_one(np.clip(actions[k], -1.0, 1.0))
        out[k + 1] = [info[key] for key in keys]
        relief[k] = info["relief_active"]
        pressures[k + 1] = core.state[0, PRESSURE_INDEX]
    return Rollout(out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4], pressures, relief)


class ReplayPolicy(BasePolicy):
    """Replays the actions of a :class:`BoundResult`, one step per ``predict`` call.

    The observation is ignored except to count steps; :meth:`reset` (or ``episode_start`` True)
    rewinds. It serves one env at a time (a batch of one observation).

    :param result: the bound to replay.
    :param observation_dim: the env's observation length (17 for ``observation="state"``).
    :param action_mode: ``"independent"`` (4 actions) or ``"antisymmetric"`` (2).
    """

    name = "bound"

    def __init__(
        self, result: BoundResult, observation_dim: int = 17, action_mode: str = "independent"
    ) -> None:
        if not isinstance(result, BoundResult):
            raise ValueError(f"result must be a BoundResult, got {result!r}")
        if result.relax_relief:
            raise ValueError("result is the relaxed-relief form (force sources): it has no "
                             "currents to replay")  # fmt: skip
        if action_mode not in sim.ACTION_MODES:
            raise ValueError(
                f"unknown action_mode {action_mode!r}; valid: {', '.join(sim.ACTION_MODES)}"
            )
        self._actions = (
            result.actions if action_mode == "independent" else result.antisymmetric_actions()
        )
        super().__init__(observation_dim, self._actions.shape[1])
        self.result = result
        self.step_index = 0

    def reset(self) -> None:
        """Rewind to the first step."""
        self.step_index = 0

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """The next action of the sequence (see :meth:`BasePolicy.predict`)."""
        if episode_start is not None and np.any(episode_start):
            self.reset()
        return super().predict(observation, state, episode_start, deterministic)

    def act(self, observations: np.ndarray) -> np.ndarray:
        if observations.shape[0] != 1:
            raise ValueError(
                f"{self.name}: replays one episode, got a batch of {observations.shape[0]}"
            )
        if self.step_index >= self._actions.shape[0]:
            raise RuntimeError(
                f"{self.name}: the sequence has only {self._actions.shape[0]} steps; call reset()"
            )
        action = self._actions[self.step_index][None, :]
        self.step_index += 1
        return action




def replay_in_env(result: BoundResult, env: Any) -> tuple[np.ndarray, bool]:
    """Run :class:`ReplayPolicy` of ``result`` through a reset env until it ends.

    :param result: the bound of the episode the env was reset to.
    :param env: a TruckRoll env (``gymnasium.make`` or :class:`TruckRollEnv`), already reset.
    :return: the ``(R_f, R_r)`` that ``info`` reported, ``(steps + 1, 2)`` from the reset state,
        and whether the relief valves ever opened.
    """
    base = env.unwrapped
    if base.episode is None or base.step_count != 0:
        raise ValueError("replay_in_env needs a freshly reset env")
    first = base.last_info
    policy = ReplayPolicy(result, env.observation_space.shape[0], base.config.action_mode)
    traj = rollout(env, policy, reset=False)
    R = np.vstack([[first["R_f"], first["R_r"]], np.column_stack([traj["R_f"], traj["R_r"]])])
    return R, bool(traj["relief_active"].any())

