"""LQR baselines for TruckRoll-v0: state feedback, and state feedback plus steering feedforward.

Both policies read the env's ``"state"`` observation (the full 14-state plant, the steering angle,
its rate and the speed), unscale it with the env's observation scales, and apply ``u = -K z`` with
a gain designed by :func:`control.dlqr` at the episode's speed (gain scheduling: one design per
0.5 km/h grid point, cached).

Design model (see ``docs/lqr.md``):

* The 10-state antisymmetric model :meth:`truckroll_env.model.TruckModel.antisymmetric` with one
  current per axle, discretised by the exact zero-order hold at the env's ``dt``: the common-mode
  current moves no vehicle state (``docs/model.md``), so the 14-state design would only add four
  states that the cost never sees and that a gain must leave alone. The axle currents are expanded
  to ``i_fl = -i_f, i_fr = i_f`` (rear alike), or sent as is with ``action_mode="antisymmetric"``.
* Design coordinates are the env's scaled observation (each state divided by its observation
  scale) and the normalised current ``i / i_max``: the physical states span ten orders of magnitude
  (pressures ~1e7 Pa, spool travels ~1e-3 m), the scaled ones are of order one. The optimal
  policy is the same in any coordinates; the Riccati solution is just better conditioned.
* Cost: the env's quadratic stage cost (:func:`truckroll_env.reward.quadratic_cost_matrices` with
  the env's reward weights) with the load-transfer, suspension and current terms each times a
  tuning multiplier (:class:`LQRMultipliers`). The violation charge has no quadratic form.
* Feedforward (:class:`LQRFeedforwardPolicy`): the steering angle is modelled as the output of a
  lightly damped oscillator ``delta'' + 2 zeta w delta' + w^2 delta = 0`` with states
  ``(delta_f, delta_f')``, which drives the plant through ``B1`` exactly as the env does (steering
  held over each step). The disturbance modes are uncontrollable; their discrete eigenvalues have
  modulus ``exp(-zeta w dt) < 1``, so the augmented pair is stabilisable and the Riccati equation
  has its stabilising solution. The gain ``K = [K_x, K_d]`` feeds back the state and feeds forward
  the measured steering angle and rate.

>>> import gymnasium as gym
>>> import truckroll_env
>>> env = gym.make("TruckRoll-v0")
>>> obs, _ = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 85})
>>> policy = LQRFeedforwardPolicy(env)
>>> action, state = policy.predict(obs)
>>> action.shape, state is None
((4,), True)
>>> design = policy.design(85 / 3.6)
>>> bool(np.abs(design.closed_loop_poles).max() < 1)
True
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg

from agents.controllers.policy import BasePolicy
from truckroll_env import simulation as sim
from truckroll_env.model import AXLE_MAP, AXLE_STATE_NAMES, STATE_NAMES, TruckModel
from truckroll_env.reward import RewardWeights, quadratic_cost_matrices
from truckroll_env.units import KMH

# ---- defaults chosen by the sweep --------------------------------------------------------------
# `OPENBLAS_NUM_THREADS=1 python -m agents.evaluation.baselines lqr sweep` (40 default-distribution episodes, seeds 0-39,
# plus DLCs at 65/75/85/95 km/h; table in docs/lqr.md). Rule: least mean peak max(|R_f|, |R_r|)
# among the settings with no more rollovers than zero current (0.8811, 13 of 44 rollovers).
# State feedback: best 0.8800 (-0.1 %, 13 rollovers) at (1, 30, 1e5), a nearly vanishing gain;
# the env's own weights (1, 1, 1) give 0.9265 (+5.1 %, 19 rollovers).
LQR_LOAD_TRANSFER_MULT = 1.0
LQR_SUSPENSION_MULT = 30.0
LQR_CURRENT_MULT = 1e5
# Feedforward: the rule adds "and never past the suspension-travel limit", because the bound and
# the env hold that limit as physical (a bump stop): the best setting that ignores it, 0.6498
# (-26.2 %, 4 rollovers) at (1, 1, 1) and 0.4 Hz, crosses it on 1605 steps of the 44 episodes.
# Within the limit: 0.7563 (-14.2 %, 8 rollovers) at (1, 3, 0.1) and 0.6 Hz.
FF_LOAD_TRANSFER_MULT = 1.0
FF_SUSPENSION_MULT = 3.0
FF_CURRENT_MULT = 0.1
FF_FREQUENCY_HZ = 0.6  # oscillator natural frequency, Hz: the lane-change band is 0.2-0.7 Hz
FF_DAMPING = 0.1  # oscillator damping ratio: lightly damped, and > 0 so the mode is stable

SPEED_GRID_KMH = sim.SPEED_GRID_KMH  # gains are designed and cached on this grid (km/h)
SPEED_OBS_INDEX = sim.STATE_OBS_NAMES.index("speed")
STEERING_OBS_INDEX = sim.STATE_OBS_NAMES.index("delta_f")
STEERING_RATE_OBS_INDEX = sim.STATE_OBS_NAMES.index("delta_f_rate")


def speed_key(speed: float | np.ndarray) -> np.ndarray:
    """The grid index of a speed (m/s): ``round(speed_kmh / 0.5)`` (the env's speed grid)."""
    return np.rint(np.asarray(speed, float) / KMH / SPEED_GRID_KMH).astype(np.int64)


class GainSchedule(dict):
    """Designs built on demand and cached per point of the 0.5 km/h speed grid: the gain
    scheduling of every model-based baseline (LQR, LQR-FF, LQG, MPC).

    :param build: the design at a grid speed (m/s).
    :param name: the policy's name, for errors.
    """

    def __init__(self, build: Any, name: str) -> None:
        super().__init__()
        self.build, self.name = build, name

    def at(self, speed: float) -> Any:
        """The design at the grid point nearest ``speed`` (m/s)."""
        key = int(speed_key(speed))
        if key not in self:
            grid_speed = key * SPEED_GRID_KMH * KMH
            if grid_speed < 1.0:
                raise ValueError(f"{self.name}: speed {speed!r} m/s is below the model's 1 m/s")
            self[key] = self.build(grid_speed)
        return self[key]


@dataclass(frozen=True)
class LQRMultipliers:
    """Tuning multipliers on the env's cost weights (dimensionless, > 0 except suspension >= 0).

    :param load_transfer: times ``w_R`` (the ``R_f^2 + R_r^2`` term).
    :param suspension: times ``w_s`` (the suspension-roll term).
    :param current: times ``w_i`` (the current term); smaller means more aggressive.
    """

    load_transfer: float = 1.0
    suspension: float = 1.0
    current: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            ok = ok and (value >= 0 if f.name == "suspension" else value > 0)
            if not ok:
                bound = ">= 0" if f.name == "suspension" else "> 0"
                raise ValueError(
                    f"LQRMultipliers.{f.name} must be finite and {bound}, got {value!r}"
                )

    def apply(self, weights: RewardWeights) -> RewardWeights:
        """The reward weights with the multipliers applied."""
        return weights.replace(
            load_transfer=weights.load_transfer * self.load_transfer,
            suspension=weights.suspension * self.suspension,
            current=weights.current * self.current,
        )


DEFAULT_LQR_MULTIPLIERS = LQRMultipliers(
    LQR_LOAD_TRANSFER_MULT, LQR_SUSPENSION_MULT, LQR_CURRENT_MULT
)
DEFAULT_FF_MULTIPLIERS = LQRMultipliers(FF_LOAD_TRANSFER_MULT, FF_SUSPENSION_MULT, FF_CURRENT_MULT)


@dataclass(frozen=True)
class SteeringOscillator:
    """The steering disturbance model: ``delta'' + 2 zeta w delta' + w^2 delta = 0``.

    :param frequency_hz: natural frequency ``w / 2 pi`` (Hz), > 0.
    :param damping: damping ratio ``zeta``, > 0 (an undamped mode would make the discrete pair
        unstabilisable: the disturbance is uncontrollable and must decay on its own).
    """

    frequency_hz: float = FF_FREQUENCY_HZ
    damping: float = FF_DAMPING

    def __post_init__(self) -> None:
        for name in ("frequency_hz", "damping"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"SteeringOscillator.{name} must be finite and > 0, got {value!r}")

    def continuous(self) -> np.ndarray:
        """The 2x2 state matrix of ``(delta_f, delta_f')`` (1/s)."""
        w = 2 * np.pi * self.frequency_hz
        return np.array([[0.0, 1.0], [-(w**2), -2 * self.damping * w]])


@dataclass(frozen=True, eq=False)
class LQRDesign:
    """One discrete LQR design, in scaled coordinates (state / observation scale, ``i / i_max``).

    ``u = -K z`` with ``z`` the scaled design state (10 plant states, then the two steering states
    in the feedforward design) and ``u = (i_f, i_r) / i_max``.

    :param speed: design speed (m/s).
    :param A: discrete state matrix.
    :param B: discrete input matrix (normalised axle currents).
    :param Q: state weight.
    :param R: input weight.
    :param K: the gain.
    :param P: the stabilising Riccati solution.
    :param closed_loop_poles: eigenvalues of ``A - B K``.
    """

    speed: float
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    P: np.ndarray
    closed_loop_poles: np.ndarray


#: ``(10, 14)``: the 10 antisymmetric states from the 14 (``dP_f = (dP_fr - dP_fl) / 2``)
PROJECTION_10 = AXLE_MAP.projection


def design_system(
    config: sim.EnvConfig,
    speed: float,
    multipliers: LQRMultipliers,
    weights: RewardWeights | None = None,
    oscillator: SteeringOscillator | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The scaled discrete design problem ``(A, B, Q, R)`` at one speed.

    :param config: the env's configuration (``dt``, vehicle, actuator, variant, reward weights).
    :param speed: forward speed (m/s).
    :param multipliers: tuning multipliers on the cost weights.
    :param weights: base cost weights (default: ``config.reward_weights``).
    :param oscillator: the steering model of the feedforward design, or None (state feedback).
    """
    weights = config.reward_weights if weights is None else weights
    model = TruckModel(
        speed, vehicle=config.vehicle, actuator=config.actuator, variant=config.variant
    ).antisymmetric()
    Ad, Bd1, Bd2 = model.discretize(config.dt)
    C_R, _, _ = model.output_matrix(["R_f", "R_r"])
    C_s, _, _ = model.output_matrix(["susp_roll_f", "susp_roll_r"])
    Q, R = quadratic_cost_matrices(
        C_R, C_s, 2, config.actuator.i_max, config.vehicle.susp_roll_max, multipliers.apply(weights)
    )
    by_name = sim.state_scales(config)
    scales = np.array([by_name[name] for name in AXLE_STATE_NAMES])
    S = np.diag(scales)  # x = S z
    i_max = config.actuator.i_max
    A = Ad / scales[:, None] * scales[None, :]
    B = Bd2 / scales[:, None] * i_max
    Qz = S @ Q @ S
    Rz = R * i_max**2
    if oscillator is not None:
        d_scales = np.array([sim.SCALE_STEERING, sim.SCALE_STEERING_RATE])
        Ac = oscillator.continuous()
        Adist = scipy.linalg.expm(Ac * config.dt)
        Adist = Adist / d_scales[:, None] * d_scales[None, :]
        n = A.shape[0]
        A_aug = np.zeros((n + 2, n + 2))
        A_aug[:n, :n] = A
        # the steering angle (first disturbance state) drives the plant as the env's held input
        A_aug[:n, n] = Bd1[:, 0] / scales * sim.SCALE_STEERING
        A_aug[n:, n:] = Adist
        A = A_aug
        B = np.vstack([B, np.zeros((2, B.shape[1]))])
        Qz = scipy.linalg.block_diag(Qz, np.zeros((2, 2)))
    Qz = (Qz + Qz.T) / 2  # exactly symmetric for the Riccati solver
    return A, B, Qz, Rz


def design_lqr(
    config: sim.EnvConfig,
    speed: float,
    multipliers: LQRMultipliers,
    weights: RewardWeights | None = None,
    oscillator: SteeringOscillator | None = None,
) -> LQRDesign:
    """Solve the discrete LQR of :func:`design_system` with :func:`control.dlqr`.

    :raises ValueError: if the closed loop is not stable (it always is for a stabilisable pair).
    """
    A, B, Q, R = design_system(config, speed, multipliers, weights, oscillator)
    K, P, poles = control.dlqr(A, B, Q, R)
    K, P, poles = np.asarray(K), np.asarray(P), np.asarray(poles)
    if not np.all(np.abs(poles) < 1.0):
        raise ValueError(f"LQR closed loop unstable at {speed / KMH:.1f} km/h: |poles| max "
                         f"{np.abs(poles).max():.6f}")  # fmt: skip
    return LQRDesign(float(speed), A, B, Q, R, K, P, poles)


def _env_config(env: Any) -> sim.EnvConfig:
    """The :class:`EnvConfig` of a (wrapped) single env, a batched env or the SB3 adapter."""
    for candidate in (env, getattr(env, "unwrapped", None)):
        config = getattr(candidate, "config", None)
        if isinstance(config, sim.EnvConfig):
            return config
    raise ValueError(
        f"expected a TruckRoll env (with a .config EnvConfig), got {type(env).__name__}"
    )


def feedforward_design_args(
    config: sim.EnvConfig,
    weights: RewardWeights | None,
    multipliers: LQRMultipliers | None,
    oscillator: SteeringOscillator | None,
    default_multipliers: LQRMultipliers,
) -> tuple[RewardWeights, LQRMultipliers, SteeringOscillator]:
    """The checked cost weights (default: the env's), multipliers and steering oscillator of a
    design with steering feedforward (LQG, preview LQR).

    :raises ValueError: an argument of the wrong type, named.
    """
    weights = config.reward_weights if weights is None else weights
    multipliers = default_multipliers if multipliers is None else multipliers
    oscillator = SteeringOscillator() if oscillator is None else oscillator
    for name, value, cls in (("weights", weights, RewardWeights),
                             ("multipliers", multipliers, LQRMultipliers),
                             ("oscillator", oscillator, SteeringOscillator)):  # fmt: skip
        if not isinstance(value, cls):
            article = "an" if cls is LQRMultipliers else "a"
            raise ValueError(f"{name} must be {article} {cls.__name__}, got {value!r}")
    return weights, multipliers, oscillator


class LQRPolicy(BasePolicy):
    """Gain-scheduled discrete LQR state feedback on the env's ``"state"`` observation.

    :param env: a TruckRoll env (single, wrapped, batched or the SB3 adapter); its ``dt``, vehicle,
        actuator, variant, action mode and reward weights define the design.
    :param weights: base cost weights (default: the env's ``reward_weights``).
    :param multipliers: tuning multipliers on them (default: the swept :data:`DEFAULT_LQR_MULTIPLIERS`).
    :raises ValueError: if the env observes ``"sensors"`` (this policy needs the full state: there
        is no observer).

    The speed is read from the observation and rounded to the 0.5 km/h grid on which the env draws
    its speeds; one design per grid point is cached. With ``randomize=True`` the design still uses
    the nominal vehicle (the policy cannot see the drawn parameters).
    """

    name = "lqr"
    _oscillator: SteeringOscillator | None = None

    def __init__(
        self,
        env: Any,
        weights: RewardWeights | None = None,
        multipliers: LQRMultipliers | None = None,
    ) -> None:
        config = _env_config(env)
        if config.observation != "state":
            raise ValueError(
                f"{self.name}: observation={config.observation!r} is not supported; the LQR needs "
                "observation='state' (the full plant state: there is no observer)"
            )
        # a steering preview, if any, follows the 17 state entries: the LQR reads only those
        super().__init__(len(sim.observation_names(config)), config.n_actions)
        self.config = config
        self.weights = config.reward_weights if weights is None else weights
        if not isinstance(self.weights, RewardWeights):
            raise ValueError(f"weights must be a RewardWeights, got {weights!r}")
        self.multipliers = self._default_multipliers() if multipliers is None else multipliers
        if not isinstance(self.multipliers, LQRMultipliers):
            raise ValueError(f"multipliers must be an LQRMultipliers, got {multipliers!r}")
        self.scales = sim.observation_scales(config)
        self._designs = GainSchedule(
            lambda v: design_lqr(self.config, v, self.multipliers, self.weights, self._oscillator),
            self.name,
        )

    def _default_multipliers(self) -> LQRMultipliers:
        return DEFAULT_LQR_MULTIPLIERS

    speed_key = staticmethod(speed_key)

    def design(self, speed: float) -> LQRDesign:
        """The cached design at the grid point nearest ``speed`` (m/s)."""
        return self._designs.at(speed)

    def prepare(self, observation: np.ndarray) -> None:
        """The design at the episode's speed, built before its first step."""
        obs = np.asarray(observation, dtype=float).reshape(-1)
        self.design(float(obs[SPEED_OBS_INDEX] * self.scales[SPEED_OBS_INDEX]))

    def _design_states(self, observations: np.ndarray) -> np.ndarray:
        """Scaled design states ``z`` (n, 10) from scaled observations (n, 17)."""
        # the 10 antisymmetric states share the 14 states' scales, so the projection commutes
        return observations[:, : len(STATE_NAMES)] @ PROJECTION_10.T

    def act(self, observations: np.ndarray) -> np.ndarray:
        speeds = observations[:, SPEED_OBS_INDEX] * self.scales[SPEED_OBS_INDEX]
        keys = self.speed_key(speeds)
        z = self._design_states(observations)
        u = np.zeros((observations.shape[0], 2))
        for key in np.unique(keys):
            rows = keys == key
            design = self.design(float(speeds[rows][0]))
            u[rows] = -z[rows] @ design.K.T
        u = np.clip(u, -1.0, 1.0)  # the current limit |i| <= i_max
        if self.action_dim == 2:
            return u
        return AXLE_MAP.expand(u)


class LQRFeedforwardPolicy(LQRPolicy):
    """LQR on the plant augmented by a steering oscillator: state feedback plus steering feedforward.

    :param env: a TruckRoll env, as for :class:`LQRPolicy`.
    :param weights: base cost weights (default: the env's ``reward_weights``).
    :param multipliers: tuning multipliers (default: the swept :data:`DEFAULT_FF_MULTIPLIERS`).
    :param oscillator: the steering disturbance model (default: :data:`FF_FREQUENCY_HZ`,
        :data:`FF_DAMPING`).
    """

    name = "lqr_ff"

    def __init__(
        self,
        env: Any,
        weights: RewardWeights | None = None,
        multipliers: LQRMultipliers | None = None,
        oscillator: SteeringOscillator | None = None,
    ) -> None:
        self._oscillator = SteeringOscillator() if oscillator is None else oscillator
        if not isinstance(self._oscillator, SteeringOscillator):
            raise ValueError(f"oscillator must be a SteeringOscillator, got {oscillator!r}")
        super().__init__(env, weights, multipliers)

    @property
    def oscillator(self) -> SteeringOscillator:
        assert self._oscillator is not None
        return self._oscillator

    def _default_multipliers(self) -> LQRMultipliers:
        return DEFAULT_FF_MULTIPLIERS

    def _design_states(self, observations: np.ndarray) -> np.ndarray:
        steering = observations[:, [STEERING_OBS_INDEX, STEERING_RATE_OBS_INDEX]]
        return np.hstack([super()._design_states(observations), steering])

