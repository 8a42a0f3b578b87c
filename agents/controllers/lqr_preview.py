"""The optimal preview LQR (``lqr_preview``): state feedback plus feedforward on the previewed steering.

The classic finite-preview controller (M. Tomizuka, "Optimal continuous finite preview problem",
1975; R. S. Sharp and V. Valtetsiotis, "Optimal preview car steering control", 2001): the LQR of
the plant augmented with a delay line of the known disturbance. Here the disturbance is the
steering angle, which an env made with ``steering_preview=T`` shows ``T`` seconds ahead.

Design model (see ``docs/lqr.md``, "Preview LQR"):

* Plant, coordinates and cost are LQR-FF's (:func:`agents.controllers.lqr.design_system`: the 10-state
  antisymmetric model at the env's ``dt``, scaled observation coordinates, the env's quadratic
  stage cost times :data:`agents.controllers.lqr.DEFAULT_FF_MULTIPLIERS`).
* The augmented state is ``[z, w_0, ..., w_{Np-1}, tail]``: ``w_i`` the steering held over control
  step ``i`` from now (``w_0`` the current angle), ``Np = T / dt``, and ``tail`` the steering
  beyond the preview. The register shifts by one each step (``w_i <- w_{i+1}``,
  ``w_{Np-1} <- tail[0]``) and ``w_0`` drives the plant through the env's ``B1`` exactly as the
  env does. The steering states are uncontrollable and stable (the shift is nilpotent; the tail
  decays), so the augmented pair is stabilisable and the DARE has its stabilising solution.
* Beyond the preview (``tail``): ``"oscillator"`` (default) continues the steering with LQR-FF's
  :class:`agents.controllers.lqr.SteeringOscillator`, started from the last sample and the slope of the last
  two (as ``mpc_preview`` does); ``"decay"`` lets the last sample decay to zero with a time
  constant (:data:`TAIL_DECAY_S`). Holding it would put an undamped mode in the uncontrollable
  part: no stabilising Riccati solution (and an infinite cost), so "held" is not offered.
* The observed samples are 0.1 s apart: the register is filled by linear interpolation between
  them with the current angle at ``t = 0`` (``mpc_preview``'s reading, tested equal). The map from
  the observation to the register is linear, so the whole policy is one matrix product per step:
  ``u = -(K_z z + G v)`` with ``v`` the current angle and the preview samples.
* One design per 0.5 km/h grid point (:class:`agents.controllers.lqr.GainSchedule`), the action clipped to
  ``|i| <= i_max`` like LQR-FF's.

>>> import gymnasium as gym
>>> import truckroll_env
>>> env = gym.make("TruckRollPreview-v0")
>>> obs, _ = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 85})
>>> policy = LQRPreviewPolicy(env)
>>> action, state = policy.predict(obs)
>>> action.shape, state is None
((4,), True)
>>> design = policy.design(85 / 3.6)
>>> design.K.shape, bool(np.abs(design.closed_loop_poles).max() < 1)
((2, 62), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg

from agents.controllers.lqr import (
    DEFAULT_FF_MULTIPLIERS,
    PROJECTION_10,
    SPEED_OBS_INDEX,
    STEERING_OBS_INDEX,
    GainSchedule,
    LQRDesign,
    LQRMultipliers,
    SteeringOscillator,
    _env_config,
    design_system,
    feedforward_design_args,
    speed_key,
)
from agents.controllers.policy import BasePolicy
from truckroll_env import simulation as sim
from truckroll_env.model import AXLE_MAP, STATE_NAMES
from truckroll_env.reward import RewardWeights
from truckroll_env.units import KMH

#: the steering models beyond the preview horizon
PREVIEW_TAILS = ("oscillator", "decay")
DEFAULT_TAIL = "oscillator"  # measured against "decay": docs/lqr.md, "Preview LQR"
TAIL_DECAY_S = 0.5  # s, time constant of the "decay" tail (assumed: about a lane change's half period)
_NZ = 10  # design plant states


@dataclass(frozen=True, eq=False)
class PreviewDesign:
    """One preview-LQR design at one speed (scaled coordinates).

    :param lqr: the augmented LQR design; state ``[z (10), w_0 .. w_{Np-1}, tail]``.
    :param preview_steps: ``Np``, control steps of previewed steering.
    :param tail: the steering model beyond the preview (one of :data:`PREVIEW_TAILS`).
    :param K_z: the state-feedback gain ``(2, 10)``.
    :param K_w: the feedforward gains on the register ``(2, Np)``.
    :param K_tail: the gains on the tail states ``(2, 2)`` (oscillator) or ``(2, 1)`` (decay).
    :param G: the feedforward gain on the observed steering ``(2, 1 + n_samples)``: the current
        angle, then the preview samples (all scaled by ``SCALE_STEERING``).
    """

    lqr: LQRDesign
    preview_steps: int
    tail: str
    K_z: np.ndarray
    K_w: np.ndarray
    K_tail: np.ndarray
    G: np.ndarray

    @property
    def K(self) -> np.ndarray:
        """The full augmented gain ``[K_z, K_w, K_tail]``."""
        return self.lqr.K

    @property
    def closed_loop_poles(self) -> np.ndarray:
        return self.lqr.closed_loop_poles


def _check_tail(tail: Any, decay_s: Any) -> None:
    if tail not in PREVIEW_TAILS:
        raise ValueError(f"tail must be one of {', '.join(PREVIEW_TAILS)}, got {tail!r}")
    ok = isinstance(decay_s, (int, float)) and not isinstance(decay_s, bool)
    if not (ok and math.isfinite(decay_s) and decay_s > 0):
        raise ValueError(f"decay_s must be a finite time constant > 0 (s), got {decay_s!r}")


def design_preview_system(
    config: sim.EnvConfig,
    speed: float,
    preview_steps: int,
    multipliers: LQRMultipliers = DEFAULT_FF_MULTIPLIERS,
    weights: RewardWeights | None = None,
    tail: str = DEFAULT_TAIL,
    oscillator: SteeringOscillator | None = None,
    decay_s: float = TAIL_DECAY_S,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The scaled discrete preview problem ``(A, B, Q, R)`` at one speed.

    State ``[z, w_0 .. w_{Np-1}, tail]``: the plant of :func:`agents.controllers.lqr.design_system`, the
    steering held over each of the next ``Np`` steps (scaled by ``SCALE_STEERING``), and the tail,
    ``(delta, delta')`` at the horizon (scaled) for ``"oscillator"``, ``delta`` for ``"decay"``.

    :param config: the env's configuration.
    :param speed: forward speed (m/s).
    :param preview_steps: ``Np`` >= 1, control steps of known steering.
    :param multipliers: tuning multipliers on the cost weights (default: LQR-FF's).
    :param weights: base cost weights (default: ``config.reward_weights``).
    :param tail: the steering model beyond the preview, one of :data:`PREVIEW_TAILS`.
    :param oscillator: the ``"oscillator"`` tail's model (default: LQR-FF's).
    :param decay_s: the ``"decay"`` tail's time constant (s).
    """
    if isinstance(preview_steps, bool) or not isinstance(preview_steps, (int, np.integer)) \
            or preview_steps < 1:  # fmt: skip
        raise ValueError(f"preview_steps must be an integer >= 1, got {preview_steps!r}")
    _check_tail(tail, decay_s)
    oscillator = SteeringOscillator() if oscillator is None else oscillator
    # LQR-FF's system carries the plant, its cost and the steering column; its oscillator block
    # (scaled, exact) is the "oscillator" tail
    A_ff, B_ff, Q_ff, R = design_system(config, speed, multipliers, weights, oscillator)
    A, B, Q, e = A_ff[:_NZ, :_NZ], B_ff[:_NZ], Q_ff[:_NZ, :_NZ], A_ff[:_NZ, _NZ]
    if tail == "oscillator":
        A_tail = A_ff[_NZ:, _NZ:]
    else:
        A_tail = np.array([[math.exp(-config.dt / decay_s)]])
    n_tail = A_tail.shape[0]
    Np = int(preview_steps)
    n = _NZ + Np + n_tail
    A_aug = np.zeros((n, n))
    A_aug[:_NZ, :_NZ] = A
    A_aug[:_NZ, _NZ] = e  # w_0, held over this step, drives the plant
    A_aug[_NZ : _NZ + Np, _NZ + 1 : _NZ + Np + 1] = np.eye(Np)  # w_i <- w_{i+1}, w_{Np-1} <- tail[0]
    A_aug[_NZ + Np :, _NZ + Np :] = A_tail
    B_aug = np.vstack([B, np.zeros((Np + n_tail, B.shape[1]))])
    Q_aug = scipy.linalg.block_diag(Q, np.zeros((Np + n_tail, Np + n_tail)))
    return A_aug, B_aug, Q_aug, R


def register_map(config: sim.EnvConfig, tail: str = DEFAULT_TAIL) -> np.ndarray:
    """The linear map ``M`` from the observed steering ``v`` to the register and tail.

    ``v = [delta_f, preview samples]`` (scaled by ``SCALE_STEERING``; samples ``j * interval``
    ahead, ``j = 1..n``); ``M v = [w_0 .. w_{Np-1}, tail]``: linear interpolation at ``i dt``, and
    the tail at ``T`` (the last sample, with the slope of the last two for ``"oscillator"``, in the
    rate's scale).

    :param config: the env's configuration (``dt``, ``steering_preview`` > 0).
    :param tail: one of :data:`PREVIEW_TAILS`.
    """
    _check_tail(tail, TAIL_DECAY_S)
    n, stride = config.n_preview, config.preview_stride
    if n < 1:
        raise ValueError(f"lqr_preview needs steering_preview > 0 (s), got {config.steering_preview!r}")
    Np = n * stride
    M = np.zeros((Np + (2 if tail == "oscillator" else 1), n + 1))
    for i in range(Np):
        j, r = divmod(i, stride)  # step i lies in sample interval j, r steps in
        M[i, j] += 1 - r / stride
        M[i, j + 1] += r / stride
    M[Np, n] = 1.0
    if tail == "oscillator":
        interval = stride * config.dt
        rate = sim.SCALE_STEERING / sim.SCALE_STEERING_RATE / interval
        M[Np + 1, n], M[Np + 1, n - 1] = rate, -rate
    return M


def design_lqr_preview(
    config: sim.EnvConfig,
    speed: float,
    multipliers: LQRMultipliers = DEFAULT_FF_MULTIPLIERS,
    weights: RewardWeights | None = None,
    tail: str = DEFAULT_TAIL,
    oscillator: SteeringOscillator | None = None,
    decay_s: float = TAIL_DECAY_S,
) -> PreviewDesign:
    """Solve the preview LQR of :func:`design_preview_system` with :func:`control.dlqr`, with
    ``Np`` from the env's preview (``n_preview * preview_stride`` steps).

    :raises ValueError: without a preview, or if the closed loop is not stable.
    """
    M = register_map(config, tail)
    Np = config.n_preview * config.preview_stride
    A, B, Q, R = design_preview_system(config, speed, Np, multipliers, weights, tail, oscillator,
                                       decay_s)  # fmt: skip
    K, P, poles = control.dlqr(A, B, Q, R)
    K, P, poles = np.asarray(K), np.asarray(P), np.asarray(poles)
    if not np.all(np.abs(poles) < 1.0):
        raise ValueError(f"preview LQR closed loop unstable at {speed / KMH:.1f} km/h: |poles| "
                         f"max {np.abs(poles).max():.6f}")  # fmt: skip
    lqr = LQRDesign(float(speed), A, B, Q, R, K, P, poles)
    K_z, K_w, K_tail = K[:, :_NZ], K[:, _NZ : _NZ + Np], K[:, _NZ + Np :]
    return PreviewDesign(lqr, Np, tail, K_z, K_w, K_tail, K[:, _NZ:] @ M)


class LQRPreviewPolicy(BasePolicy):
    """Gain-scheduled preview LQR on the ``"state"`` observation of an env with a steering preview.

    :param env: a TruckRoll env made with ``steering_preview > 0`` (e.g. ``TruckRollPreview-v0``;
        single, wrapped, batched or the SB3 adapter); its ``dt``, vehicle, actuator, variant,
        action mode and reward weights define the design.
    :param weights: base cost weights (default: the env's ``reward_weights``).
    :param multipliers: tuning multipliers (default: LQR-FF's :data:`agents.controllers.lqr.DEFAULT_FF_MULTIPLIERS`).
    :param tail: the steering model beyond the preview, one of :data:`PREVIEW_TAILS`.
    :param oscillator: the ``"oscillator"`` tail's model (default: LQR-FF's).
    :param decay_s: the ``"decay"`` tail's time constant (s).
    :raises ValueError: on an env without a preview or with ``observation="sensors"``, or a bad
        argument.

    With ``reward="peak"`` the running peak (the observation's last entry) is read past and unused.
    """

    name = "lqr_preview"

    def __init__(
        self,
        env: Any,
        weights: RewardWeights | None = None,
        multipliers: LQRMultipliers | None = None,
        tail: str = DEFAULT_TAIL,
        oscillator: SteeringOscillator | None = None,
        decay_s: float = TAIL_DECAY_S,
    ) -> None:
        config = _env_config(env)
        if config.observation != "state":
            raise ValueError(
                f"{self.name}: observation={config.observation!r} is not supported; it needs "
                "observation='state' (the full plant state: there is no observer)"
            )
        if config.n_preview < 1:
            raise ValueError(
                f"{self.name} needs an env made with steering_preview > 0 (s), e.g. "
                f"TruckRollPreview-v0; got steering_preview={config.steering_preview!r}"
            )
        super().__init__(len(sim.observation_scales(config)), config.n_actions)
        self.config = config
        self.weights, self.multipliers, self.oscillator = feedforward_design_args(
            config, weights, multipliers, oscillator, DEFAULT_FF_MULTIPLIERS
        )
        _check_tail(tail, decay_s)
        self.tail, self.decay_s = tail, float(decay_s)
        self.scales = sim.observation_scales(config)
        n0 = len(sim.STATE_OBS_NAMES)
        # the current angle, then the preview samples (a trailing running peak is not read)
        self._steering_columns = np.r_[STEERING_OBS_INDEX, n0 : n0 + config.n_preview]
        self._designs = GainSchedule(
            lambda v: design_lqr_preview(self.config, v, self.multipliers, self.weights,
                                         self.tail, self.oscillator, self.decay_s),
            self.name,
        )  # fmt: skip

    def design(self, speed: float) -> PreviewDesign:
        """The cached design at the grid point nearest ``speed`` (m/s)."""
        return self._designs.at(speed)

    def prepare(self, observation: np.ndarray) -> None:
        """The design at the episode's speed, built before its first step."""
        obs = np.asarray(observation, dtype=float).reshape(-1)
        self.design(float(obs[SPEED_OBS_INDEX] * self.scales[SPEED_OBS_INDEX]))

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's interface (:meth:`agents.controllers.policy.BasePolicy.predict`).

        :raises ValueError: on an observation whose length is not this env's (naming the
            ``steering_preview`` it was built for), or a non-finite one.
        """
        shape = np.shape(observation)
        if len(shape) in (1, 2) and shape[-1] != self.observation_dim:
            raise ValueError(
                f"{self.name}: observation length {shape[-1]} does not match the env it was built "
                f"for ({self.observation_dim}: 17 state entries, {self.config.n_preview} samples "
                f"of steering_preview={self.config.steering_preview:g} s"
                f"{', the running peak' if self.config.reward == 'peak' else ''})"
            )
        return super().predict(observation, state, episode_start, deterministic)

    def act(self, observations: np.ndarray) -> np.ndarray:
        speeds = observations[:, SPEED_OBS_INDEX] * self.scales[SPEED_OBS_INDEX]
        keys = speed_key(speeds)
        z = observations[:, : len(STATE_NAMES)] @ PROJECTION_10.T
        v = observations[:, self._steering_columns]
        u = np.zeros((observations.shape[0], 2))
        for key in np.unique(keys):
            rows = keys == key
            design = self.design(float(speeds[rows][0]))
            u[rows] = -(z[rows] @ design.K_z.T + v[rows] @ design.G.T)
        u = np.clip(u, -1.0, 1.0)  # the current limit |i| <= i_max
        if self.action_dim == 2:
            return u
        return AXLE_MAP.expand(u)

