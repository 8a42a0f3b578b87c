"""Reference policies and the passive truck: what every learned policy is compared with.

* :class:`ZeroCurrentPolicy`: valves closed (action 0). The actuators then act as a stiff,
  leaking hydraulic anti-roll bar (``docs/model.md``): this is *not* the truck without actuators.
* :func:`simulate_passive`: the truck without actuators (6 states,
  :meth:`truckroll_env.model.TruckModel.passive`) driven by the env's steering samples, so that the
  evaluation can put "passive" beside the policies. It has no policy because it has no input.
* :func:`make_baseline`: the baselines by name (``"zero"``, ``"lqr"``, ``"lqr_ff"``).
* :func:`rollout`: one episode of a policy in a single env, with its summary metrics.

>>> from truckroll_env.manoeuvres import make_manoeuvre
>>> run = simulate_passive(make_manoeuvre("dlc", 0.02, 80 / 3.6), dt=0.02, steps=500)
>>> sorted(run)[:4], run["t"].shape
(['R_f', 'R_r', 'a_y', 'delta_f'], (501,))
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from agents.policy import BasePolicy
from truckroll_env.manoeuvres import Manoeuvre
from truckroll_env.model import TruckModel, simulate
from truckroll_env.params import VehicleParams

#: outputs of :func:`simulate_passive`, besides ``t`` and ``delta_f``
PASSIVE_OUTPUTS: tuple[str, ...] = ("R_f", "R_r", "phi", "a_y", "susp_roll_f", "susp_roll_r")


def _space_dims(env_or_spaces: Any) -> tuple[int, int]:
    """Observation and action lengths of an env (single or batched) or of a pair of spaces."""
    if isinstance(env_or_spaces, tuple) and len(env_or_spaces) == 2:
        obs_space, act_space = env_or_spaces
    else:
        # a batched env's single_* spaces first: its plain spaces carry the batch dimension
        obs_space = getattr(env_or_spaces, "single_observation_space", None)
        if obs_space is None:
            obs_space = getattr(env_or_spaces, "observation_space", None)
        act_space = getattr(env_or_spaces, "single_action_space", None)
        if act_space is None:
            act_space = getattr(env_or_spaces, "action_space", None)
    shapes = [getattr(space, "shape", None) for space in (obs_space, act_space)]
    if any(shape is None or len(shape) != 1 for shape in shapes):
        raise ValueError(
            "expected an env or an (observation_space, action_space) pair of 1-D Boxes, got "
            f"{type(env_or_spaces).__name__}"
        )
    return int(shapes[0][0]), int(shapes[1][0])  # type: ignore[index]


class ZeroCurrentPolicy(BasePolicy):
    """Valves closed: the action is always 0 (no current).

    :param env_or_spaces: the env (its observation and action spaces give the shapes), or an
        ``(observation_space, action_space)`` pair.
    """

    name = "zero"

    def __init__(self, env_or_spaces: Any) -> None:
        super().__init__(*_space_dims(env_or_spaces))

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.zeros((observations.shape[0], self.action_dim))


def simulate_passive(
    manoeuvre: Manoeuvre,
    dt: float,
    steps: int,
    vehicle: VehicleParams | None = None,
    variant: str = "consistent",
) -> dict[str, Any]:
    """The truck without actuators driven by the env's steering, stopped at lift-off like the env.

    The steering is sampled at ``t_k = k dt`` and held over step k (zero-order hold), as the env
    does; the outputs at ``t_k`` use the steering sample ``delta_f(t_k)`` (``a_y`` has a direct
    feedthrough from it), as the env's ``info`` does. The run stops after the first sample with
    ``max(|R_f|, |R_r|) >= 1`` (the env terminates there: the linear model is invalid past it).

    :param manoeuvre: the steering manoeuvre (its speed is the truck's speed, m/s).
    :param dt: sample time (s).
    :param steps: number of steps (the episode length; 500 at the default 10 s and 0.02 s).
    :param vehicle: truck parameters (default :class:`VehicleParams`).
    :param variant: model variant, ``"consistent"`` or ``"published"``.
    :return: time histories ``t`` (s), ``delta_f`` (rad), ``R_f``, ``R_r`` (-), ``phi`` (rad),
        ``a_y`` (m/s^2), ``susp_roll_f``, ``susp_roll_r`` (rad), each of length ``n + 1`` for
        the ``n <= steps`` steps run; ``lift_off`` (bool), ``lift_off_time`` (s, or None),
        ``peak_load_transfer`` (peak ``max(|R_f|, |R_r|)``, -) and ``steps`` (``n``).
    :raises ValueError: on a non-positive ``steps`` or ``dt``, or a bad vehicle or variant.
    """
    if not isinstance(manoeuvre, Manoeuvre):
        raise ValueError(f"manoeuvre must be a Manoeuvre, got {type(manoeuvre).__name__}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    model = TruckModel.passive(manoeuvre.speed, vehicle=vehicle, variant=variant)
    t = np.arange(steps + 1) * float(dt)  # discretize() validates dt below
    delta = np.asarray(manoeuvre.steering(t), dtype=float)
    x = simulate(model, dt, delta[:steps])
    C, D1, _ = model.output_matrix(PASSIVE_OUTPUTS)
    y = x @ C.T + delta[:, None] * D1[:, 0]
    peak = np.max(np.abs(y[:, :2]), axis=1)
    lifted = np.flatnonzero(peak >= 1.0)
    n = int(lifted[0]) if lifted.size else steps
    result: dict[str, Any] = {"t": t[: n + 1], "delta_f": delta[: n + 1]}
    for k, name in enumerate(PASSIVE_OUTPUTS):
        result[name] = y[: n + 1, k]
    result["lift_off"] = bool(lifted.size)
    result["lift_off_time"] = float(t[n]) if lifted.size else None
    result["peak_load_transfer"] = float(peak[: n + 1].max())
    result["steps"] = n
    return result


def rollout(
    env: Any,
    policy: Any,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one episode of ``policy`` (SB3's ``predict``) in a single TruckRoll env.

    :param env: a single env, normally from ``gymnasium.make`` (its TimeLimit ends the episode).
    :param policy: anything with ``predict(obs, state, episode_start, deterministic)``.
    :param seed: the reset seed.
    :param options: the reset options (manoeuvre, speed_kmh, ...).
    :return: ``peak_load_transfer`` (peak ``max(|R_f|, |R_r|)``), ``lift_off``, ``return``,
        ``steps``, ``travel_violations`` (steps), ``manoeuvre``, ``speed_kmh``.
    """
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed, options=dict(options) if options else None)
    peak, total, steps, violations = 0.0, 0.0, 0, 0
    lift_off = False
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        peak = max(peak, abs(info["R_f"]), abs(info["R_r"]))
        total += float(reward)
        steps += 1
        violations += int(info["travel_violation"])
        lift_off = lift_off or info["lift_off"]
        if terminated or truncated:
            break
    return {
        "peak_load_transfer": peak,
        "lift_off": bool(lift_off),
        "return": total,
        "steps": steps,
        "travel_violations": violations,
        "manoeuvre": info["manoeuvre"],
        "speed_kmh": info["speed_kmh"],
    }


def _lqr(env: Any) -> BasePolicy:
    from agents.lqr import LQRPolicy  # python-control only when an LQR is asked for

    return LQRPolicy(env)


def _lqr_ff(env: Any) -> BasePolicy:
    from agents.lqr import LQRFeedforwardPolicy

    return LQRFeedforwardPolicy(env)


BASELINES: dict[str, Callable[[Any], BasePolicy]] = {
    "zero": ZeroCurrentPolicy,
    "lqr": _lqr,
    "lqr_ff": _lqr_ff,
}


def make_baseline(name: str, env: Any) -> BasePolicy:
    """The baseline policy ``name`` for ``env``, with its default settings.

    :param name: ``"zero"``, ``"lqr"`` or ``"lqr_ff"``.
    :param env: the env it will act in.
    :raises ValueError: on an unknown name, listing the valid ones.
    """
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; valid baselines: {', '.join(BASELINES)}")
    return BASELINES[name](env)
