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
not stabilisable) is gone.

**The filter states are not observed, and the policy does not feed them back.** The design has
the seat's weighting filters in its state, so the cost is the env's frequency-weighted one and
the gain on the plant coordinates is shaped by it; the policy applies that gain's plant (and
steering) columns only, ``K_applied``, and drops the filter columns: nothing feeds back from the
filters, so the loop it closes is the plant's under ``K_applied`` plus the filters' own stable
modes (checked stable at each design, ``applied_poles``). Measured on the tandem suite (six
cases, ``docs/tandem.md`` s.10): feeding the filter columns back on a model prediction of the
filter states (the rows of the exact step, from rest, the road's share in the step left out:
its error is as large as the signal, because the seat's accelerations also feed the road's
elevation through) changes LQR-FF's mean peak ``|R|`` from 0.847 to 0.859 and its mean ``a_v``
from 1.421 to 1.434 m/s^2, and least-norm corrections to the observed ``aw_*`` change that by
less than 0.002: the filter columns buy nothing here. So the policies are stateless, read only
the observation's plant coordinates (and steering), and the road is an unmeasured disturbance.

**The driver's seat is not on the centreline** (0.5 m left, assumed, ``TandemTruckParams.y_seat``):
its vertical acceleration carries ``y_seat phi''``, so the env's comfort cost is not
mirror-symmetric and neither would be its LQR. The design splits the seat's vertical signal
into its mirror-even part and its mirror-odd part (``seat_z = even + odd``), each through its own
``W_k`` filter, and weights ``aw_z,even^2 + aw_z,odd^2``: the seat's ``aw_z^2`` but the cross
term ``2 aw_z,even aw_z,odd``, whose mean vanishes for a mirror-symmetric closed loop on a road
whose two tracks have the same statistics (the env's). The design is then mirror-symmetric.

**Cost**: the env's per-step cost (:mod:`truckroll_env.tandem.reward`) less its violation charge
(no quadratic form): ``w_R mean_i R_i^2 + w_c sum_a (k_a aw_a)^2 + w_s mean_p (e_p / e_max,p)^2
+ w_i mean_j a_j^2`` on the normalised actions ``a`` (the independent six or the antisymmetric
three, as the env's ``action_mode``): ``w_R`` (the rollover weight) and ``w_c`` (the comfort
weight) are the knobs of the trade-off. Defaults: the env's ``reward_weights`` but the current
weight, :data:`DEFAULT_CURRENT_WEIGHT` (tuned on training seeds).

**Feedforward** (:class:`TandemLQRFeedforwardPolicy`): the steering as the output of a lightly
damped oscillator (:class:`agents.controllers.lqr.SteeringOscillator`, the two-axle design's
0.6 Hz, zeta 0.1), driving the plant through the exact step's steering column; the gain feeds
forward the observed steering angle and rate.

Both gains are mirror-symmetric (the truck and the design's cost are; the optimal gain of a
mirror-symmetric problem is unique, so it commutes with the mirror: tested to round-off) and
give zero current at rest (``a = -K s`` with no offset).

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
from truckroll_env.tandem.reward import TandemRewardWeights

#: the current weight w_i of the default designs (-): the env's reward has 0.01, at which the
#: LQRs saturate the valves, open the relief valves, meet the stops and lift a wheel in four of six
#: cases; the rule (as the two-axle LQR's): the largest mean return among the weights that never
#: press a bump stop, on the suite's cases at training seeds (``python -m agents.evaluation.tandem
#: tune``, docs/tandem.md s.10): 3 for both (LQR 439.4, LQR-FF 541.0)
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


#: the design's weighting filters, on the seat signals ``seat_y``, the mirror-even and the
#: mirror-odd part of ``seat_z``, ``seat_roll`` (the env's filters with the vertical one twice)
DESIGN_FILTER_INPUTS: tuple[str, ...] = ("seat_y", "seat_z_even", "seat_z_odd", "seat_roll")


def design_filter_names() -> tuple[str, ...]:
    """The design's filter states: the env's (``Wd_y_*``, ``Wk_z_*`` on the even part of
    ``seat_z``, ``We_roll_*``), then ``Wk_zodd_*`` on its odd part."""
    f = _filters()
    return (*f.state_names, *(n.replace("Wk_z_", "Wk_zodd_") for n in f.state_names
                              if n.startswith("Wk_z_")))  # fmt: skip


def _design_filters() -> tuple[NDArray, NDArray, NDArray]:
    """``(A, B, C)`` of the design's filters: inputs :data:`DESIGN_FILTER_INPUTS`, outputs
    ``aw_y, aw_z_even, aw_z_odd, aw_roll``."""
    f = _filters()
    z = [k for k, n in enumerate(f.state_names) if n.startswith("Wk_z_")]
    n, nz = f.n_states, len(z)
    A = scipy.linalg.block_diag(f.A, f.A[np.ix_(z, z)])
    B = np.zeros((n + nz, 4))
    B[:n, 0], B[:n, 1], B[:n, 3] = f.B[:, 0], f.B[:, 1], f.B[:, 2]
    B[n:, 2] = f.B[z, 1]
    C = np.zeros((4, n + nz))
    C[0, :n], C[1, :n], C[3, :n] = f.C[0], f.C[1], f.C[2]
    C[2, n:] = f.C[1, z]
    return A, B, C


@dataclass(frozen=True, eq=False)
class TandemLQRDesign:
    """One discrete LQR design of the tandem truck, in design coordinates
    ``s = [z / scale (38), x_f (28), (delta / 0.1 rad, delta' / 0.5 rad/s)]`` (the scaled
    observed plant coordinates, the design's weighting filter states
    (:func:`design_filter_names`), the feedforward design's scaled steering), actions the env's
    normalised ones; ``a = -K s``.

    :param speed: design speed (m/s).
    :param A: discrete state matrix of ``s``.
    :param B: its input matrix (per unit of normalised action).
    :param Q: state weight.
    :param R: input weight.
    :param K: the gain.
    :param P: the stabilising Riccati solution.
    :param closed_loop_poles: eigenvalues of ``A - B K``.
    :param K_applied: the gain the policy applies: ``K`` without its filter-state columns, on
        ``[z / scale, (delta / 0.1 rad, delta' / 0.5 rad/s)]``.
    :param applied_poles: eigenvalues of the loop it closes (the filters' own modes among them:
        nothing feeds back from them).
    :param aw_map: ``(3, 28)``: ``aw_y, aw_z, aw_roll`` (the env's, at its seat) from ``x_f``.
    """

    speed: float
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    K: NDArray[np.float64]
    P: NDArray[np.float64]
    closed_loop_poles: NDArray[np.complex128]
    K_applied: NDArray[np.float64]
    applied_poles: NDArray[np.complex128]
    aw_map: NDArray[np.float64]


def design_system(
    config: tsim.TandemConfig,
    speed: float,
    weights: TandemRewardWeights,
    oscillator: SteeringOscillator | None = None,
) -> tuple[NDArray, NDArray, NDArray, NDArray, dict[str, Any]]:
    """The scaled discrete design problem ``(A, B, Q, R)`` at one speed, and its pieces.

    The plant in the observed coordinates ``z = T x`` (exact: the dropped directions are
    invariant), the seat's weighting filters driven by its signals (the vertical one split into
    its mirror-even and mirror-odd parts, each through its own ``W_k``), the steering and the
    currents held over the step: discretised exactly (zero-order hold) at ``dt``. The road is
    left out (an unmeasured disturbance).

    :param config: the env's configuration (actuated: the LQR needs actuators).
    :param speed: forward speed (m/s).
    :param weights: the cost weights (:class:`TandemRewardWeights`; the violation charge unused).
    :param oscillator: the steering model of the feedforward design, or None (state feedback).
    :return: ``A, B, Q, R`` and a dict with ``aw_map``, ``reduction`` (``T``,
        ``T^+`` on the plant's 40 states) and ``invariance`` (the largest entry of
        ``T A (I - T^+ T)`` relative to ``T A``'s: round-off when the reduction is exact).
    """
    if not config.actuated:
        raise ValueError("actuated must be True for an LQR (the passive truck has no input)")
    plant = tsim.build_tandem_plant(speed, config.truck, config.actuators, config.bars,
                                    config.actuated, config.dt).model.plant  # fmt: skip
    observed = tsim.observed_states(config)
    T = tsim.TandemStepModel(plant, _filters()).state_map(observed)
    T_inv = np.linalg.pinv(T)
    n_z = len(observed)
    invariance = (np.abs(T @ plant.A @ (np.eye(plant.n_states) - T_inv @ T)).max()
                  / np.abs(T @ plant.A).max())  # fmt: skip
    G = tsim.action_expansion(config)  # currents (A) per normalised action
    n_act = G.shape[1]
    # the seat signals on (z, delta, a); the vertical one split by the mirror
    Cs, D1s, D2s = plant.output_matrix(_filters().inputs)
    rows = np.hstack([Cs @ T_inv, D1s[:, [0]], D2s @ G])
    signs, order = mirror_signs_and_order(observed)
    M = scipy.linalg.block_diag(np.eye(n_z)[order] * signs[:, None], [[-1.0]],
                                _action_mirror(n_act))  # fmt: skip
    z_row = rows[1]
    seat = np.vstack([rows[0], (z_row + z_row @ M) / 2, (z_row - z_row @ M) / 2, rows[2]])
    A_f, B_f, C_f = _design_filters()
    n_f = A_f.shape[0]
    n = n_z + n_f
    # continuous [z, x_f]' = Ac [z, x_f] + Bc a + bc delta, discretised by one exponential
    block = np.zeros((n + n_act + 1, n + n_act + 1))
    block[:n_z, :n_z] = T @ plant.A @ T_inv
    block[:n_z, n : n + n_act] = T @ plant.B2 @ G
    block[:n_z, -1] = T @ plant.B1[:, 0]
    block[n_z:n, :n_z] = B_f @ seat[:, :n_z]
    block[n_z:n, n_z:n] = A_f
    block[n_z:n, -1] = B_f @ seat[:, n_z]
    block[n_z:n, n : n + n_act] = B_f @ seat[:, n_z + 1 :]
    E = scipy.linalg.expm(block * config.dt)
    scales = np.concatenate([tsim.observation_scales(config)[:n_z], np.ones(n_f)])
    A = E[:n, :n] / scales[:, None] * scales[None, :]
    B = E[:n, n : n + n_act] / scales[:, None]
    b_delta = E[:n, -1] / scales  # per rad
    # the cost's outputs at the sample: load transfers, weighted seat signals, travels
    C_R, D_R, _ = plant.output_matrix(list(tsim.LOAD_TRANSFERS))
    C_e, D_e, _ = plant.output_matrix(list(tsim.TRAVEL_OUTPUTS))
    limits = plant.travel_limits()
    k = _filters().factors  # y, z, roll
    C = np.zeros((3 + 4 + len(WHEEL_PATHS), n))
    C[:3, :n_z], C[7:, :n_z] = C_R @ T_inv, C_e @ T_inv
    C[3:7, n_z:] = C_f
    D = np.concatenate([D_R[:, 0], np.zeros(4), D_e[:, 0]])
    w_out = np.concatenate([
        np.full(3, weights.load_transfer / 3),
        weights.comfort * np.array([k[0], k[1], k[1], k[2]]) ** 2,
        weights.suspension / len(WHEEL_PATHS) / limits**2,
    ])  # fmt: skip
    C = C * scales[None, :]
    Q = C.T @ (w_out[:, None] * C)
    R = np.eye(n_act) * weights.current / n_act
    aw_map = np.vstack([C_f[0], C_f[1] + C_f[2], C_f[3]])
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
        C_aug[:, n] = D * sim.SCALE_STEERING
        Q = C_aug.T @ (w_out[:, None] * C_aug)
    Q = (Q + Q.T) / 2  # exactly symmetric for the Riccati solver
    return A, B, Q, R, {"aw_map": aw_map, "reduction": (T, T_inv),
                        "invariance": invariance}  # fmt: skip


def design_tandem_lqr(
    config: tsim.TandemConfig,
    speed: float,
    weights: TandemRewardWeights,
    oscillator: SteeringOscillator | None = None,
) -> TandemLQRDesign:
    """Solve the discrete LQR of :func:`design_system` with :func:`control.dlqr`.

    :raises ValueError: if the current weight is zero (the input weight must be positive
        definite), or the closed loop, with or without the filter-state columns, is not stable.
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
    n_z = len(tsim.observed_states(config))
    n_f = len(design_filter_names())
    keep = [k for k in range(A.shape[0]) if not n_z <= k < n_z + n_f]
    K_applied = K[:, keep]
    K_embedded = np.zeros_like(K)
    K_embedded[:, keep] = K_applied
    applied = np.linalg.eigvals(A - B @ K_embedded)
    if not np.all(np.abs(applied) < 1.0):
        raise ValueError(f"tandem LQR without its filter columns unstable at {speed:.3f} m/s: "
                         f"|poles| max {np.abs(applied).max():.6f}")  # fmt: skip
    return TandemLQRDesign(float(speed), A, B, Q, R, K, P, poles, K_applied, applied,
                           extra["aw_map"])  # fmt: skip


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
        self._designs = GainSchedule(
            lambda v: design_tandem_lqr(self.config, v, self.weights, self._oscillator), self.name
        )

    def design(self, speed: float) -> TandemLQRDesign:
        """The cached design at the grid point nearest ``speed`` (m/s)."""
        return self._designs.at(speed)

    def prepare(self, observation: np.ndarray) -> None:
        """The design at the episode's speed, built before its first step."""
        obs = np.asarray(observation, dtype=float).reshape(-1)
        self.design(float(obs[self._speed] * self.scales[self._speed]))

    def _design_states(self, obs: NDArray) -> NDArray:
        """The applied gain's coordinates: the scaled observed plant coordinates."""
        return obs[:, : self.n_observed]

    def act(self, observations: np.ndarray) -> np.ndarray:
        speeds = observations[:, self._speed] * self.scales[self._speed]
        s = self._design_states(observations)
        keys = speed_key(speeds)
        u = np.zeros((observations.shape[0], self.action_dim))
        for key in np.unique(keys):
            rows = keys == key
            u[rows] = -s[rows] @ self.design(float(speeds[rows][0])).K_applied.T
        return np.clip(u, -1.0, 1.0)  # the current limit |i| <= i_max (the env clips alike)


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
        *,
        load_transfer: float | None = None,
        comfort: float | None = None,
        suspension: float | None = None,
        current: float | None = None,
    ) -> None:
        self._oscillator = SteeringOscillator() if oscillator is None else oscillator
        if not isinstance(self._oscillator, SteeringOscillator):
            raise ValueError(f"oscillator must be a SteeringOscillator, got {oscillator!r}")
        super().__init__(env, weights, load_transfer=load_transfer, comfort=comfort,
                         suspension=suspension, current=current)  # fmt: skip

    @property
    def oscillator(self) -> SteeringOscillator:
        assert self._oscillator is not None
        return self._oscillator

    def _design_states(self, obs: NDArray) -> NDArray:
        return np.hstack([obs[:, : self.n_observed], obs[:, self._steer]])


# ---- the mirror -------------------------------------------------------------------------------

_ODD = ("phi", "y_", "psi", "v_lat", "delta_f", "aw_y", "aw_roll", "Wd_y", "We_roll", "Wk_zodd")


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


def _action_mirror(n_actions: int) -> NDArray[np.float64]:
    """The mirror on the normalised actions as a matrix."""
    return mirror_action(np.eye(n_actions))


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
    "design_filter_names",
    "design_weights",
    "mirror_action",
    "mirror_signs_and_order",
    "tandem_config",
]
