"""LQG baseline for the ``"sensors"`` observation: a steady-state Kalman filter feeding LQR-FF.

The LQRs need the full state; a truck measures less (side slip is not measured). This policy
estimates the design state of :class:`agents.controllers.lqr.LQRFeedforwardPolicy` (10 antisymmetric plant
states and the steering oscillator's two states, scaled) from the sensors observation and applies
LQR-FF's gain to the estimate (certainty equivalence). Design (see ``docs/lqr.md``):

* Model: :func:`agents.controllers.lqr.design_lqr`'s augmented discrete model ``z' = A z + B u`` at the
  episode's speed (gain scheduling on the 0.5 km/h grid, one filter per grid point, cached).
* Measurement: the sensors observation's lateral acceleration, yaw rate, roll rate, the two
  suspension rolls, the four pressures and the steering angle, in the observation's scaled units:
  ``y = C z + v``. The pressures are the lift of the axle pressures (``dP_fl = -dP_f``); ``a_y``
  reads the steering state through its feedthrough. Side slip, the spool travels, the axle rolls
  and the steering rate are not measured.
* Measurement noise: ``cov(v) = sigma^2 I`` in scaled units, ``sigma`` the env's
  ``sensor_noise`` (physically ``(sigma s_j)^2`` for an observation of scale ``s_j``), floored at
  :data:`MIN_MEASUREMENT_STD`: the filter exists without noise, and does not trust the linear
  model's sensors past what its unmodelled relief valves allow.
* Process noise (assumed, not measured on a truck): white noise on every scaled state, standard
  deviation :data:`PLANT_PROCESS_STD` per step on the plant states (what the linear model leaves
  out: relief valves, bump stop, parameter spread) and :data:`STEERING_PROCESS_STD` on the
  steering rate (the driver is not an oscillator: this noise is the steering's innovation).
* Filter: steady-state gain from :func:`control.dlqe` (the predictor form
  ``L = A P C' (C P C' + R)^-1``, ``P`` the dual Riccati solution); the policy runs the
  filtered ("current") form: ``z_k|k = z_k|k-1 + M (y_k - C z_k|k-1)`` with
  ``M = P C' (C P C' + R)^-1``, ``u_k = -K z_k|k``, ``z_k+1|k = A z_k|k + B u_k``.
* Speed: the observation's speed is noisy too; it is constant in an episode, so the policy
  schedules on the running mean of the measured speeds of the episode.

The estimate is the policy's memory: one per batch row, zeroed by :meth:`LQGFeedforwardPolicy.reset`
(and per row by ``episode_start``). A truck starts at rest in its equilibrium, so zero is exact.

>>> import gymnasium as gym
>>> import truckroll_env
>>> env = gym.make("TruckRoll-v0", observation="sensors")
>>> obs, _ = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 85})
>>> policy = LQGFeedforwardPolicy(env)
>>> action, state = policy.predict(obs)
>>> action.shape, policy.estimate.shape
((4,), (1, 12))
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from agents.controllers.lqr import DEFAULT_FF_MULTIPLIERS as _FF_MULTIPLIERS
from agents.controllers.lqr import (
    GainSchedule,
    LQRDesign,
    LQRMultipliers,
    SteeringOscillator,
    _env_config,
    design_lqr,
    feedforward_design_args,
    speed_key,
)
from agents.controllers.policy import BasePolicy
from truckroll_env import simulation as sim
from truckroll_env.model import AXLE_MAP, AXLE_STATE_NAMES, STATE_NAMES, TruckModel
from truckroll_env.reward import RewardWeights
from truckroll_env.units import KMH

# Process noise (assumed): chosen by `python -m agents.evaluation.baselines lqg --sweep` (training episodes, seeds 0-15
# and the four training DLCs, sensor_noise 0.01; table in docs/lqr.md). The mean peak is flat
# (0.739-0.749) over plant 3e-5..3e-4 x steering 0.007..0.02; this pair has the fewest rollovers.
#: process noise std per step on each scaled plant state (-, assumed)
PLANT_PROCESS_STD = 1e-4
#: process noise std per step on the scaled steering rate (-, assumed)
STEERING_PROCESS_STD = 0.01
#: floor of the measurement noise std (scaled units, assumed). R must be positive definite, and the
#: linear model is not exact (the relief valves clip the pressures): measured with sensor_noise 0,
#: a floor of 1e-4 trusts it so far that the nominal 85 km/h DLC of target 0.9 rolls over (peak
#: 1.035), 1e-3 gives 0.884, 3e-3 gives 0.679 (LQR-FF on the full state: 0.715).
MIN_MEASUREMENT_STD = 3e-3

SPEED_GRID_KMH = sim.SPEED_GRID_KMH
SENSOR_SPEED_INDEX = sim.SENSOR_OBS_NAMES.index("speed")
#: the sensors observation's entries the filter uses (all but the speed)
MEASURED_NAMES: tuple[str, ...] = tuple(n for n in sim.SENSOR_OBS_NAMES if n != "speed")
MEASURED_INDEX = np.array([sim.SENSOR_OBS_NAMES.index(n) for n in MEASURED_NAMES])
N_DESIGN = len(AXLE_STATE_NAMES) + 2  # plant states, steering angle and rate


@dataclass(frozen=True, eq=False)
class LQGDesign:
    """One LQG design at one speed, in scaled coordinates (those of :class:`LQRDesign`).

    :param lqr: the LQR-FF design (``A``, ``B``, gain ``K``).
    :param C: measurement matrix, scaled observation per scaled design state.
    :param process_cov: process noise covariance (``G = I``, scaled units squared).
    :param measurement_cov: measurement noise covariance (scaled units squared).
    :param L: predictor Kalman gain of :func:`control.dlqe`.
    :param M: filtered Kalman gain ``P C' (C P C' + R)^-1``.
    :param P: the a-priori error covariance (dual Riccati solution).
    :param estimator_poles: eigenvalues of ``A - L C``.
    """

    lqr: LQRDesign
    C: np.ndarray
    process_cov: np.ndarray
    measurement_cov: np.ndarray
    L: np.ndarray
    M: np.ndarray
    P: np.ndarray
    estimator_poles: np.ndarray


def measurement_matrix(config: sim.EnvConfig, speed: float) -> np.ndarray:
    """``(10, 12)``: the scaled sensors (:data:`MEASURED_NAMES`) per scaled design state.

    :param config: the env's configuration (vehicle, actuator, variant).
    :param speed: forward speed (m/s).
    """
    model = TruckModel(
        speed, vehicle=config.vehicle, actuator=config.actuator, variant=config.variant
    ).antisymmetric()
    by_name = sim.state_scales(config)
    scales = np.append([by_name[n] for n in AXLE_STATE_NAMES],
                       [sim.SCALE_STEERING, sim.SCALE_STEERING_RATE])  # fmt: skip
    lift = AXLE_MAP.lift_matrix
    rows = []
    for name in MEASURED_NAMES:
        row = np.zeros(N_DESIGN)
        if name == "delta_f":
            row[len(AXLE_STATE_NAMES)] = 1.0
        elif name.startswith("dP_"):
            row[: len(AXLE_STATE_NAMES)] = lift[STATE_NAMES.index(name)]
        else:
            c, d1, d2 = model.output_matrix([name])
            if np.any(d2 != 0):  # the currents would need their own term
                raise ValueError(f"sensor {name!r} has a current feedthrough; not modelled")
            row[: len(AXLE_STATE_NAMES)] = c[0]
            row[len(AXLE_STATE_NAMES)] = d1[0, 0]
        rows.append(row)
    sensor_scales = sim.observation_scales(dataclasses.replace(config, observation="sensors"))
    sensor_scales = sensor_scales[MEASURED_INDEX]
    return np.array(rows) * scales[None, :] / sensor_scales[:, None]


def design_lqg(
    config: sim.EnvConfig,
    speed: float,
    multipliers: LQRMultipliers,
    weights: RewardWeights | None = None,
    oscillator: SteeringOscillator | None = None,
    plant_process_std: float = PLANT_PROCESS_STD,
    steering_process_std: float = STEERING_PROCESS_STD,
) -> LQGDesign:
    """LQR-FF's gain and the steady-state Kalman filter at one speed.

    :param config: the env's configuration; ``sensor_noise`` sets the measurement noise.
    :param speed: forward speed (m/s).
    :param multipliers: LQR tuning multipliers.
    :param weights: base cost weights (default: ``config.reward_weights``).
    :param oscillator: the steering model (default: :class:`SteeringOscillator`).
    :param plant_process_std: process noise std per step on the scaled plant states, > 0.
    :param steering_process_std: process noise std per step on the scaled steering rate, > 0.
    :raises ValueError: if the estimator is not stable.
    """
    oscillator = SteeringOscillator() if oscillator is None else oscillator
    lqr = design_lqr(config, speed, multipliers, weights, oscillator)
    C = measurement_matrix(config, speed)
    n_plant = len(AXLE_STATE_NAMES)
    q = np.append(np.full(n_plant, plant_process_std**2), [0.0, steering_process_std**2])
    Qn = np.diag(q)
    sigma = max(float(config.sensor_noise), MIN_MEASUREMENT_STD)
    Rn = sigma**2 * np.eye(C.shape[0])
    L, P, poles = control.dlqe(lqr.A, np.eye(N_DESIGN), C, Qn, Rn)
    L, P, poles = np.asarray(L), np.asarray(P), np.asarray(poles)
    if not np.all(np.abs(poles) < 1.0):
        raise ValueError(f"Kalman filter unstable at {speed / KMH:.1f} km/h: |poles| max "
                         f"{np.abs(poles).max():.6f}")  # fmt: skip
    M = np.linalg.solve(C @ P @ C.T + Rn, C @ P).T
    return LQGDesign(lqr, C, Qn, Rn, L, M, P, poles)


def _positive(name: str, value: Any) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


class LQGFeedforwardPolicy(BasePolicy):
    """LQR-FF on a steady-state Kalman estimate from the ``"sensors"`` observation.

    :param env: a TruckRoll env made with ``observation="sensors"`` (single, wrapped, batched or
        the SB3 adapter); its ``dt``, vehicle, actuator, variant, action mode, reward weights and
        ``sensor_noise`` define the design.
    :param weights: base cost weights (default: the env's ``reward_weights``).
    :param multipliers: LQR tuning multipliers (default: LQR-FF's swept ones).
    :param oscillator: the steering disturbance model (default: LQR-FF's).
    :param plant_process_std: assumed process noise std per step on the scaled plant states (-).
    :param steering_process_std: assumed process noise std per step on the scaled steering rate.
    :raises ValueError: if the env observes ``"state"`` (use ``lqr_ff`` there), or on bad arguments.
    """

    name = "lqg_ff"

    def __init__(
        self,
        env: Any,
        weights: RewardWeights | None = None,
        multipliers: LQRMultipliers | None = None,
        oscillator: SteeringOscillator | None = None,
        plant_process_std: float = PLANT_PROCESS_STD,
        steering_process_std: float = STEERING_PROCESS_STD,
    ) -> None:
        config = _env_config(env)
        if config.observation != "sensors":
            raise ValueError(
                f"{self.name}: observation={config.observation!r} is not supported; the LQG "
                "needs observation='sensors' (with the full state, use lqr_ff)"
            )
        super().__init__(len(sim.observation_names(config)), config.n_actions)
        self.config = config
        self.weights, self.multipliers, self.oscillator = feedforward_design_args(
            config, weights, multipliers, oscillator, _FF_MULTIPLIERS
        )
        self.plant_process_std = _positive("plant_process_std", plant_process_std)
        self.steering_process_std = _positive("steering_process_std", steering_process_std)
        self.scales = sim.observation_scales(config)
        self._designs = GainSchedule(
            lambda v: design_lqg(self.config, v, self.multipliers, self.weights, self.oscillator,
                                 self.plant_process_std, self.steering_process_std),
            self.name,
        )  # fmt: skip
        self.reset()

    speed_key = staticmethod(speed_key)

    def design(self, speed: float) -> LQGDesign:
        """The cached design at the grid point nearest ``speed`` (m/s)."""
        return self._designs.at(speed)

    def prepare(self, observation: np.ndarray) -> None:
        """The design at the episode's first measured speed, built before its first step (the
        running mean of the measured speed may still reach another grid point later)."""
        obs = np.asarray(observation, dtype=float).reshape(-1)
        self.design(float(obs[SENSOR_SPEED_INDEX] * self.scales[SENSOR_SPEED_INDEX]))

    # ---- memory ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget every row's estimate (the next batch may have any number of rows)."""
        self._prior: np.ndarray | None = None  # z_k|k-1 per row
        self.estimate: np.ndarray | None = None  # z_k|k per row, after the last act
        self._speed_sum = np.zeros(0)  # m/s, the episode's measured speeds summed per row
        self._speed_count = np.zeros(0)

    def _reset_rows(self, rows: np.ndarray) -> None:
        if self._prior is not None:
            self._prior[rows] = 0.0
            self._speed_sum[rows] = 0.0
            self._speed_count[rows] = 0.0

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's interface; rows with ``episode_start`` True start from a zero estimate.

        :raises ValueError: on a wrongly shaped or non-finite observation, or a batch whose size
            differs from the one the estimates were started with (call :meth:`reset` first).
        """
        if episode_start is not None and self._prior is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.size == self._prior.shape[0]:
                self._reset_rows(starts)
        return super().predict(observation, state, episode_start, deterministic)

    # ---- one step ----------------------------------------------------------------------------

    def act(self, observations: np.ndarray) -> np.ndarray:
        n = observations.shape[0]
        if self._prior is None:
            self._prior = np.zeros((n, N_DESIGN))
            self.estimate = np.zeros((n, N_DESIGN))
            self._speed_sum, self._speed_count = np.zeros(n), np.zeros(n)
        elif self._prior.shape[0] != n:
            raise ValueError(
                f"{self.name}: batch of {n} observations, but the estimates hold "
                f"{self._prior.shape[0]} rows; call reset() before changing the batch size"
            )
        assert self.estimate is not None
        self._speed_sum += observations[:, SENSOR_SPEED_INDEX] * self.scales[SENSOR_SPEED_INDEX]
        self._speed_count += 1.0
        speeds = self._speed_sum / self._speed_count
        keys = self.speed_key(speeds)
        y = observations[:, MEASURED_INDEX]
        u = np.zeros((n, 2))
        for key in np.unique(keys):
            rows = keys == key
            d = self.design(float(speeds[rows][0]))
            prior = self._prior[rows]
            post = prior + (y[rows] - prior @ d.C.T) @ d.M.T
            u_rows = np.clip(-post @ d.lqr.K.T, -1.0, 1.0)  # the current limit |i| <= i_max
            self.estimate[rows] = post
            self._prior[rows] = post @ d.lqr.A.T + u_rows @ d.lqr.B.T
            u[rows] = u_rows
        if self.action_dim == 2:
            return u
        return AXLE_MAP.expand(u)

