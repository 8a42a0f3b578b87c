"""LQR baselines for TruckRollTandem-v0: state feedback, and state feedback plus steering feedforward.

Designed by :func:`control.dlqr` on the tandem plant of the env (:class:`truckroll_env.tandem.plant.TandemPlant`
at the episode's speed, its ISO 2631-1 seat filters appended, the exact zero-order-hold step of
:class:`truckroll_env.tandem.discrete.DiscreteTandem` at the env's ``dt``), gain-scheduled on the
env's 0.5 km/h speed grid (:class:`agents.controllers.lqr.GainSchedule`).

**Design coordinates: what the observation holds.** The observation (``TruckRollTandem-v0``'s
docstring) carries 38 plant coordinates: every plant state but the body's lateral position
``y_s`` and heading ``psi``, the axles' lateral positions and rates relative to the body, the
body's lateral velocity in its own axes ``v_lat``; it lacks ``y_s`` and ``psi`` (they drift), the
road and the 20 internal states of the weighting filters (it holds their three outputs
``aw_y, aw_z, aw_roll``). The design uses the plant in those 38 coordinates ``z = T x``
(:meth:`truckroll_env.tandem.simulation.TandemStepModel.state_map`): the two directions ``T``
drops (the rigid lateral shift and the rigid turn of the heading at the body's lateral velocity
``U psi``) span an invariant subspace of the plant on which no load transfer, travel or seat
signal depends, so ``A_z = T A T^+`` is the plant in these coordinates exactly (tested to
round-off), and the double zero eigenvalue of the free lateral position and heading (uncontrollable,
not stabilisable) is gone. The filter states are not observed but are driven only by the seat's
accelerations, which the observed state, the steering and the current fix: the policy carries
them as a model prediction ``x_f,k+1 = A_fz z_k + A_ff x_f,k + B_f u_k + b_f delta_k`` (the rows of
the exact step; the road's share within one step is left out), corrected at each step to the
three observed outputs (the least-norm correction). It is therefore stateful: it restarts at
``reset()`` (or ``episode_start``) with the filters at rest. The road is an unmeasured disturbance.

**Cost**: the env's per-step cost (:mod:`truckroll_env.tandem.reward`) less its violation charge
(no quadratic form): ``w_R mean_i R_i^2 + w_c sum_a (k_a aw_a)^2 + w_s mean_p (e_p / e_max,p)^2
+ w_i mean_j a_j^2`` on the normalised actions ``a`` (the independent six or the antisymmetric
three, as the env's ``action_mode``): ``w_R`` (the rollover weight) and ``w_c`` (the comfort
weight) are the knobs of the trade-off, by default the env's ``reward_weights``.

**Feedforward** (:class:`TandemLQRFeedforwardPolicy`): the steering as the output of a lightly
damped oscillator (:class:`agents.controllers.lqr.SteeringOscillator`, the two-axle design's
0.6 Hz, zeta 0.1), driving the plant through the exact step's steering column; the gain feeds
forward the observed steering angle and rate.

Both gains are mirror-symmetric (the truck is; the optimal gain of a mirror-symmetric problem is
unique, so it commutes with the mirror: tested to round-off) and give zero current at rest.

>>> import gymnasium as gym
>>> import truckroll_env
>>> env = gym.make("TruckRollTandem-v0")
>>> obs, _ = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 80})
>>> policy = TandemLQRFeedforwardPolicy(env)
>>> action, _ = policy.predict(obs)
>>> action.shape, bool(np.abs(policy.design(80 / 3.6).closed_loop_poles).max() < 1)
((6,), True)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from agents.controllers.lqr import GainSchedule, SteeringOscillator, speed_key
from agents.controllers.policy import BasePolicy
from truckroll_env import simulation as sim
from truckroll_env.ride.model import WHEEL_PATHS
from truckroll_env.tandem import simulation as tsim
from truckroll_env.tandem.comfort import WeightingFilters
from truckroll_env.tandem.discrete import DiscreteTandem
from truckroll_env.tandem.reward import TandemRewardWeights

#: the current weight w_i of the default designs (-): the env's reward has 0.01, at which the
#: LQRs saturate the valves, open the relief valves and meet the stops; the largest mean return
#: on the suite's cases at training seeds (``python -m agents.evaluation.tandem tune``,
#: docs/tandem.md s.10) is at 3 for both
DEFAULT_CURRENT_WEIGHT = 3.0
#: the weights a sweep sets by keyword (:class:`TandemRewardWeights` fields)
WEIGHT_FIELDS: tuple[str, ...] = ("load_transfer", "comfort", "suspension", "current")


def tandem_config(env: Any) -> tsim.TandemConfig:
    """The :class:`TandemConfig` of a (wrapped) single or batched TruckRollTandem env.

    :raises ValueError: if ``env`` is not a TruckRollTandem env.
    """
    for candidate in (env, getattr(env, "unwrapped", None), getattr(env, "env", None)):
        config = getattr(candidate, "config", None)
        if isinstance(config, tsim.TandemConfig):
            return config
    raise ValueError(f"env must be a TruckRollTandem env (with a .config TandemConfig), got "
                     f"{type(env).__name__}")  # fmt: skip


def design_weights(base: TandemRewardWeights, **overrides: float | None) -> TandemRewardWeights:
    """``base`` with the given :data:`WEIGHT_FIELDS` replaced (None keeps the base's).

    :param base: the env's reward weights.
    :param overrides: ``load_transfer`` (-), ``comfort`` (s^4/m^2), ``suspension`` (-),
        ``current`` (-): each finite and >= 0.
    :raises ValueError: an unknown field, or a weight not finite or negative, named with its value.
    """
    if not isinstance(base, TandemRewardWeights):
        raise ValueError(f"weights must be a TandemRewardWeights, got {base!r}")
    changes = {}
    for name, value in overrides.items():
        if name not in WEIGHT_FIELDS:
            raise ValueError(f"unknown weight {name!r}; valid: {', '.join(WEIGHT_FIELDS)}")
        if value is None:
            continue
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value < 0):  # fmt: skip
            raise ValueError(f"weight {name} must be a finite number >= 0, got {value!r}")
        changes[name] = float(value)
    return base.replace(**changes) if changes else base


@functools.lru_cache(maxsize=2)
def _filters() -> WeightingFilters:
    return WeightingFilters(tsim.COMFORT_AXES)


@dataclass(frozen=True, eq=False)
class TandemLQRDesign:
    """One discrete LQR design of the tandem truck, in design coordinates
    ``s = [z / scale (38), x_f (20), (delta / 0.1 rad, delta' / 0.5 rad/s)]`` (the scaled
    observed plant coordinates, the weighting filters' states, the feedforward design's scaled
    steering), actions the env's normalised ones; ``a = -K s``.

    :param speed: design speed (m/s).
    :param A: discrete state matrix of ``s``.
    :param B: its input matrix (per unit of normalised action).
    :param Q: state weight.
    :param R: input weight.
    :param K: the gain.
    :param P: the stabilising Riccati solution.
    :param closed_loop_poles: eigenvalues of ``A - B K``.
    :param predictor: ``(A_f, B_f, b_f)``: the filter states' rows of the exact step on
        ``[z / scale, x_f]``, the normalised action and the steering angle (rad).
    :param reduction: ``(T, T^+)``: the observed coordinates on the plant's 60 states and back.
    """

    speed: float
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    K: NDArray[np.float64]
    P: NDArray[np.float64]
    closed_loop_poles: NDArray[np.complex128]
    predictor: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
    reduction: tuple[NDArray[np.float64], NDArray[np.float64]]


def design_system(
    config: tsim.TandemConfig,
    speed: float,
    weights: TandemRewardWeights,
    oscillator: SteeringOscillator | None = None,
) -> tuple[NDArray, NDArray, NDArray, NDArray, dict[str, Any]]:
    """The scaled discrete design problem ``(A, B, Q, R)`` at one speed, and its pieces.

    :param config: the env's configuration (actuated: the LQR needs actuators).
    :param speed: forward speed (m/s).
    :param weights: the cost weights (:class:`TandemRewardWeights`; the violation charge unused).
    :param oscillator: the steering model of the feedforward design, or None (state feedback).
    :return: ``A, B, Q, R`` and a dict with ``predictor``, ``reduction`` and ``invariance`` (the
        largest entry of ``T A (I - T^+ T)`` relative to ``T A``'s: round-off when the reduction
        is exact).
    """
    if not config.actuated:
        raise ValueError("actuated must be True for an LQR (the passive truck has no input)")
    env_plant = tsim.build_tandem_plant(speed, config.truck, config.actuators, config.bars,
                                        config.actuated, config.dt)  # fmt: skip
    model = env_plant.model
    filters = _filters()
    disc = DiscreteTandem(model.plant, config.dt, filters=filters)
    n_p, n_f = model.n_plant, filters.n_states
    observed = tsim.observed_states(config)
    T = scipy.linalg.block_diag(model.state_map(observed), np.eye(n_f))  # (58, 60)
    T_inv = np.linalg.pinv(T)
    Az = T @ disc.Ad @ T_inv
    kernel = np.eye(n_p + n_f) - T_inv @ T
    invariance = np.abs(T @ disc.Ad @ kernel).max() / np.abs(T @ disc.Ad).max()
    G = tsim.action_expansion(config)  # currents (A) per normalised action
    Bz = T @ disc.B_current @ G
    bz = T @ disc.B_delta
    obs_scales = tsim.observation_scales(config)[: len(observed)]
    scales = np.concatenate([obs_scales, np.ones(n_f)])
    A = Az / scales[:, None] * scales[None, :]
    B = Bz / scales[:, None]
    b_delta = bz / scales  # per rad
    # the cost's outputs (after a step, on the 60 states; none has a current feedthrough)
    R_names = list(tsim.LOAD_TRANSFERS)
    aw_names = list(tsim.WEIGHTED_OUTPUTS)
    travel_names = list(tsim.TRAVEL_OUTPUTS)
    omap = disc.output_map([*R_names, *aw_names, *travel_names])
    limits = model.plant.travel_limits()
    w_out = np.concatenate([
        np.full(len(R_names), weights.load_transfer / len(R_names)),
        weights.comfort * filters.factors**2,
        weights.suspension / len(WHEEL_PATHS) / limits**2,
    ])  # fmt: skip
    C = omap.C @ T_inv * scales[None, :]
    D_delta = omap.D_delta
    Q = C.T @ (w_out[:, None] * C)
    n_act = G.shape[1]
    R = np.eye(n_act) * weights.current / n_act
    n = A.shape[0]
    predictor = (A[len(observed):].copy(), B[len(observed):].copy(), b_delta[len(observed):].copy())
    if oscillator is not None:
        d_scales = np.array([sim.SCALE_STEERING, sim.SCALE_STEERING_RATE])
        Adist = scipy.linalg.expm(oscillator.continuous() * config.dt)
        Adist = Adist / d_scales[:, None] * d_scales[None, :]
        A_aug = np.zeros((n + 2, n + 2))
        A_aug[:n, :n] = A
        A_aug[:n, n] = b_delta * sim.SCALE_STEERING
        A_aug[n:, n:] = Adist
        A = A_aug
        B = np.vstack([B, np.zeros((2, n_act))])
        C_aug = np.hstack([C, np.zeros((C.shape[0], 2))])
        C_aug[:, n] = D_delta * sim.SCALE_STEERING
        Q = C_aug.T @ (w_out[:, None] * C_aug)
    Q = (Q + Q.T) / 2  # exactly symmetric for the Riccati solver
    return A, B, Q, R, {"predictor": predictor, "reduction": (T, T_inv), "invariance": invariance}


def design_tandem_lqr(
    config: tsim.TandemConfig,
    speed: float,
    weights: TandemRewardWeights,
    oscillator: SteeringOscillator | None = None,
) -> TandemLQRDesign:
    """Solve the discrete LQR of :func:`design_system` with :func:`control.dlqr`.

    :raises ValueError: if the current weight is zero (the input weight must be positive
        definite) or the closed loop is not stable.
    """
    if weights.current <= 0:
        raise ValueError(f"weight current must be > 0 for an LQR (a positive definite input "
                         f"weight), got {weights.current!r}")  # fmt: skip
    A, B, Q, R, extra = design_system(config, speed, weights, oscillator)
    K, P, poles = control.dlqr(A, B, Q, R)
    K, P, poles = np.asarray(K), np.asarray(P), np.asarray(poles)
    if not np.all(np.abs(poles) < 1.0):
        raise ValueError(f"tandem LQR closed loop unstable at {speed:.3f} m/s: |poles| max "
                         f"{np.abs(poles).max():.6f}")  # fmt: skip
    return TandemLQRDesign(float(speed), A, B, Q, R, K, P, poles, extra["predictor"],
                           extra["reduction"])  # fmt: skip


class TandemLQRPolicy(BasePolicy):
    """Gain-scheduled discrete LQR state feedback for ``TruckRollTandem-v0`` on its observation.

    :param env: a TruckRollTandem env with actuators (single, wrapped or batched); its ``dt``,
        truck, actuators, bars, action mode and reward weights define the design.
    :param weights: base cost weights (default: the env's ``reward_weights`` with the current
        weight :data:`DEFAULT_CURRENT_WEIGHT`).
    :param load_transfer: the rollover weight ``w_R`` (-), replacing the base's if given.
    :param comfort: the comfort weight ``w_c`` (s^4/m^2), replacing the base's if given.
    :param suspension: the travel weight ``w_s`` (-), if given.
    :param current: the current weight ``w_i`` (-, > 0), if given.
    :raises ValueError: on an env without actuators or a bad weight (named).
    """

    name = "lqr"
    _oscillator: SteeringOscillator | None = None

    def __init__(
        self,
        env: Any,
        weights: TandemRewardWeights | None = None,
        *,
        load_transfer: float | None = None,
        comfort: float | None = None,
        suspension: float | None = None,
        current: float | None = None,
    ) -> None:
        config = tandem_config(env)
        if not config.actuated:
            raise ValueError(f"{self.name}: actuated must be True (the passive truck has no "
                             f"currents to set)")  # fmt: skip
        names = tsim.observation_names(config)
        super().__init__(len(names), config.n_actions)
        self.config = config
        base = weights
        if weights is None:
            base = config.reward_weights.replace(current=DEFAULT_CURRENT_WEIGHT)
        self.weights = design_weights(base, load_transfer=load_transfer, comfort=comfort,
                                      suspension=suspension, current=current)  # fmt: skip
        if self.weights.current <= 0:
            raise ValueError(f"weight current must be > 0 for an LQR, got {self.weights.current!r}")
        self.scales = tsim.observation_scales(config)
        self.n_observed = len(tsim.observed_states(config))
        self._speed = names.index("speed")
        self._steer = [names.index("delta_f"), names.index("delta_f_rate")]
        self._aw = [names.index(n) for n in tsim.WEIGHTED_OUTPUTS]
        filters = _filters()
        self._C_f = filters.C
        self._C_f_pinv = np.linalg.pinv(filters.C)
        self._designs = GainSchedule(
            lambda v: design_tandem_lqr(self.config, v, self.weights, self._oscillator), self.name
        )
        self._memory: dict[str, NDArray] | None = None

    def design(self, speed: float) -> TandemLQRDesign:
        """The cached design at the grid point nearest ``speed`` (m/s)."""
        return self._designs.at(speed)

    def reset(self) -> None:
        """Forget the filter states' estimate (the filters at rest)."""
        self._memory = None

    def prepare(self, observation: np.ndarray) -> None:
        """The design at the episode's speed, built before its first step."""
        obs = np.asarray(observation, dtype=float).reshape(-1)
        self.design(float(obs[self._speed] * self.scales[self._speed]))

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:  # fmt: skip
        """SB3's interface; rows with ``episode_start`` true restart their filter estimate."""
        if episode_start is not None and self._memory is not None:
            starts = np.asarray(episode_start, bool).reshape(-1)
            if starts.size == self._memory["x_f"].shape[0]:
                self._memory["x_f"][starts] = 0.0
                self._memory["fresh"][starts] = True
        return super().predict(observation, state, episode_start, deterministic)

    def _filter_estimate(self, obs: NDArray, speeds: NDArray) -> NDArray:
        """The filter states at this step: the last step's prediction, corrected to the observed
        weighted outputs (rows at an episode's start: from rest, corrected)."""
        n = obs.shape[0]
        n_f = self._C_f.shape[1]
        mem = self._memory
        if mem is None or mem["x_f"].shape[0] != n:
            mem = self._memory = {"x_f": np.zeros((n, n_f)), "fresh": np.ones(n, bool),
                                  "prev": np.zeros((n, self.n_observed + n_f)),
                                  "u": np.zeros((n, self.action_dim)), "delta": np.zeros(n),
                                  "speed": speeds.copy()}  # fmt: skip
        x_f = np.zeros((n, n_f))
        old = ~mem["fresh"]
        if old.any():
            keys = speed_key(mem["speed"])
            for key in np.unique(keys[old]):
                rows = old & (keys == key)
                A_f, B_f, b_f = self.design(float(mem["speed"][rows][0])).predictor
                x_f[rows] = (mem["prev"][rows] @ A_f.T + mem["u"][rows] @ B_f.T
                             + np.outer(mem["delta"][rows], b_f))  # fmt: skip
        aw = obs[:, self._aw] * self.scales[self._aw]
        return x_f + (aw - x_f @ self._C_f.T) @ self._C_f_pinv.T

    def _design_states(self, obs: NDArray, x_f: NDArray) -> NDArray:
        return np.hstack([obs[:, : self.n_observed], x_f])

    def act(self, observations: np.ndarray) -> np.ndarray:
        speeds = observations[:, self._speed] * self.scales[self._speed]
        x_f = self._filter_estimate(observations, speeds)
        s = self._design_states(observations, x_f)
        keys = speed_key(speeds)
        u = np.zeros((observations.shape[0], self.action_dim))
        for key in np.unique(keys):
            rows = keys == key
            u[rows] = -s[rows] @ self.design(float(speeds[rows][0])).K.T
        u = np.clip(u, -1.0, 1.0)  # the current limit |i| <= i_max (the env clips alike)
        mem = self._memory
        assert mem is not None
        mem["prev"] = s[:, : self.n_observed + x_f.shape[1]].copy()
        mem["x_f"] = x_f
        mem["u"] = u.copy()
        mem["delta"] = observations[:, self._steer[0]] * self.scales[self._steer[0]]
        mem["speed"] = speeds.copy()
        mem["fresh"] = np.zeros(observations.shape[0], bool)
        return u


class TandemLQRFeedforwardPolicy(TandemLQRPolicy):
    """LQR on the tandem plant augmented by a steering oscillator: state feedback plus steering
    feedforward, for ``TruckRollTandem-v0``.

    :param env: a TruckRollTandem env with actuators, as for :class:`TandemLQRPolicy`.
    :param weights: base cost weights (default: the env's ``reward_weights`` with the current
        weight :data:`DEFAULT_CURRENT_WEIGHT`).
    :param oscillator: the steering disturbance model (default: 0.6 Hz, damping 0.1, the two-axle
        design's).
    :param load_transfer: the rollover weight ``w_R`` (-), if given.
    :param comfort: the comfort weight ``w_c`` (s^4/m^2), if given.
    :param suspension: the travel weight ``w_s`` (-), if given.
    :param current: the current weight ``w_i`` (-, > 0), if given.
    """

    name = "lqr_ff"

    def __init__(
        self,
        env: Any,
        weights: TandemRewardWeights | None = None,
        oscillator: SteeringOscillator | None = None,
        **overrides: float | None,
    ) -> None:
        self._oscillator = SteeringOscillator() if oscillator is None else oscillator
        if not isinstance(self._oscillator, SteeringOscillator):
            raise ValueError(f"oscillator must be a SteeringOscillator, got {oscillator!r}")
        super().__init__(env, weights, **overrides)

    @property
    def oscillator(self) -> SteeringOscillator:
        assert self._oscillator is not None
        return self._oscillator

    def _design_states(self, obs: NDArray, x_f: NDArray) -> NDArray:
        return np.hstack([obs[:, : self.n_observed], x_f, obs[:, self._steer]])


# ---- the mirror -------------------------------------------------------------------------------

_ODD = ("phi", "y_", "psi", "v_lat", "delta_f", "aw_y", "aw_roll", "Wd_y", "We_roll")


def mirror_signs_and_order(names: tuple[str, ...]) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """The left-right mirror of named signals: ``mirrored = signs * x[order]``.

    Roll, lateral, yaw and steering signals change sign; a left actuator's signal is its right
    twin's (``dP_1l <-> dP_1r``); bounce, pitch and speed stay.

    :param names: observation, state or filter names.
    """
    order = np.arange(len(names))
    signs = np.ones(len(names))
    index = {n: k for k, n in enumerate(names)}
    for k, name in enumerate(names):
        if name[-1] in "lr" and name[:-1] + ("r" if name[-1] == "l" else "l") in index:
            order[k] = index[name[:-1] + ("r" if name[-1] == "l" else "l")]
        elif name.startswith(_ODD):
            signs[k] = -1.0
    return signs, order


def mirror_action(actions: NDArray[np.float64]) -> NDArray[np.float64]:
    """The mirrored normalised actions ``(n, 6)`` (left and right of each axle swapped) or
    ``(n, 3)`` (antisymmetric: the sign changes)."""
    a = np.asarray(actions, float)
    if a.shape[-1] == 6:
        return a[..., [1, 0, 3, 2, 5, 4]]
    if a.shape[-1] == 3:
        return -a
    raise ValueError(f"actions must have 6 or 3 entries, got shape {a.shape}")


__all__ = [
    "DEFAULT_CURRENT_WEIGHT",
    "TandemLQRDesign",
    "TandemLQRFeedforwardPolicy",
    "TandemLQRPolicy",
    "WEIGHT_FIELDS",
    "design_system",
    "design_tandem_lqr",
    "design_weights",
    "mirror_action",
    "mirror_signs_and_order",
    "tandem_config",
]
