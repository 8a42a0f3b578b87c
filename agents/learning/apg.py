"""Analytic policy gradients: valve-current policies trained by backpropagation through the truck.

The plant is piecewise linear and its step is differentiable (:mod:`truckroll_env.differentiable`:
the env's own step, run by torch), so the gradient of a whole episode's peak load transfer with
respect to a policy's weights is available exactly. This learner uses it.

**The policy** is a residual on a base controller, by the residual agents' own rule
(:func:`agents.learning.residual.combine`): ``a = clip(base(obs) + scale clip(net(obs)))``, with
LQR-FF as the base (its speed-scheduled gains, :class:`TorchLQRFeedforward`, equal to
:class:`agents.controllers.lqr.LQRFeedforwardPolicy`). ``net`` is the actor of a
Stable-Baselines3 PPO ``MlpPolicy`` (tanh, no biases: they are held at zero, and the speed input
is cut), so that it is odd in the state and steering: the policy is mirror-symmetric, gives zero
current at rest and cannot lean the body before a manoeuvre. The run is saved as that PPO model
with the residual in its ``config.yml``: ``python -m agents.evaluation``, ``agents.evaluation.watch``,
rl_zoo3's ``enjoy`` and ``train.py --algo ppo -i RUN`` take it as any run.

**The loss** of a batch of episodes drawn from the env's own distribution (from the run's seed:
never the suite's seeds, nor the sweep's validation seeds) is the batch mean of

* the episode's smooth peak ``tau logsumexp_(t, axle) |R| / tau`` (``tau`` annealed from
  ``tau_start`` to ``tau_end``: early on every step near the peak gets a gradient, at the end the
  peak itself);
* a barrier on the pressures, ``w_p sum_t sum_j relu(|dP_j| / P_s - p_barrier)^2``: inside the
  physics a relief valve never opens (the MPC keeps ``0.98 P_s``);
* a barrier on the suspension travel, ``w_s sum_t relu(|s| / s_max - 0.95)^2``: no bump stop;
* a charge on the current's rate, ``w_rate sum_t |a_t - a_(t-1)|^2``: no chatter.

Adam on the full backpropagation through time, the learning rate annealed geometrically, the
gradient norm clipped. Every ``eval_freq`` environment steps the policy runs on ``eval_episodes``
validation episodes (the torch rollout, without gradients); ``best_model.zip`` is the model of the
lowest validation peak among the evaluations with no relief step and no stop contact in the
episodes the truck survives (:func:`inside_the_physics`; else the lowest peak), the final one the
last. TensorBoard logs the loss, its terms, the training and
validation peaks, relief and contact; ``evaluations.npz`` the validation peaks.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.controllers.lqr import (
    SPEED_OBS_INDEX,
    STEERING_OBS_INDEX,
    STEERING_RATE_OBS_INDEX,
    LQRFeedforwardPolicy,
    speed_key,
)
from agents.learning.hyperparams import _positive_int, load_hyperparams
from agents.learning.residual import check_scale
from agents.learning.run_folder import RunFolder, save_model
from truckroll_env import TRACKS
from truckroll_env.differentiable import DifferentiableBatch
from truckroll_env.dynamics import StepTables
from truckroll_env.model import AXLE_MAP, STATE_NAMES
from truckroll_env.simulation import EnvConfig, config_from_kwargs, draw_episode

#: the training envs' seed offset and the validation episodes' (< 9 000: not the sweep's
#: validation seeds, < 10 000: never the suite's)
TRAIN_SEED_OFFSET, VALIDATION_SEED_OFFSET = 0, 5_000
#: the bases the torch policy knows
BASES = ("lqr_ff",)


@dataclass(frozen=True)
class APGSettings:
    """The learner's hyperparameters (``hyperparams/apg.yml``; every one a ``--hyperparams`` key).

    :param batch_episodes: episodes per gradient step (-).
    :param learning_rate: Adam's initial step; ``learning_rate_final`` the last (annealed
        geometrically over the run).
    :param tau_start: the smooth peak's temperature at the start (-, in units of ``|R|``);
        ``tau_end`` at the end (geometric).
    :param pressure_barrier: the fraction of ``P_s`` past which the pressure is charged (-).
    :param pressure_weight: ``w_p`` (-); ``stop_weight`` ``w_s``; ``rate_weight`` ``w_rate``.
    :param max_grad_norm: the gradient's norm is clipped to this.
    :param net_arch: the hidden layers of the residual network.
    """

    batch_episodes: int = 32
    learning_rate: float = 2e-3
    learning_rate_final: float = 2e-4
    tau_start: float = 0.03
    tau_end: float = 0.005
    pressure_barrier: float = 0.95
    pressure_weight: float = 30.0
    stop_weight: float = 10.0
    rate_weight: float = 1e-3
    max_grad_norm: float = 1.0
    net_arch: tuple[int, ...] = (64, 64)
    #: the saved PPO model's action noise (std, in normalised current): what a PPO fine-tuning
    #: (``train.py --algo ppo -i RUN``) starts exploring with; no effect on the deterministic policy
    exploration_std: float = 0.05

    def __post_init__(self) -> None:
        _positive_int(self.batch_episodes, "batch_episodes")
        for name in ("learning_rate", "learning_rate_final", "tau_start", "tau_end",
                     "max_grad_norm", "exploration_std"):  # fmt: skip
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        for name in ("pressure_weight", "stop_weight", "rate_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        if not (isinstance(self.pressure_barrier, (int, float)) and 0 < self.pressure_barrier < 1):
            raise ValueError(f"pressure_barrier must be in (0, 1), got {self.pressure_barrier!r}")
        arch = tuple(self.net_arch)
        if not arch or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in arch):
            raise ValueError(f"net_arch must be a list of positive layer widths, got {self.net_arch!r}")
        object.__setattr__(self, "net_arch", arch)

    @classmethod
    def from_hyperparams(cls, params: Mapping[str, Any]) -> APGSettings:
        """The settings in a hyperparameter block (its other keys are the run's)."""
        names = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in params.items() if k in names})


class TorchLQRFeedforward:
    """LQR-FF's speed-scheduled gains as a torch function of the env's ``"state"`` observation:
    the same actions as :class:`agents.controllers.lqr.LQRFeedforwardPolicy` (antisymmetric
    currents, clipped to the current limit), differentiable in the observation.

    :param env: a TruckRoll env (unwrapped), ``observation="state"``.
    :param speeds_kmh: the speeds (km/h) to tabulate: the designs at their 0.5 km/h grid points.
    """

    def __init__(self, env: Any, speeds_kmh: tuple[float, float]) -> None:
        self.numpy_policy = LQRFeedforwardPolicy(env)
        low, high = (int(speed_key(v / 3.6)) for v in speeds_kmh)
        self.first_key = low
        self.scales = self.numpy_policy.scales
        gains = np.stack([self.numpy_policy.design(k * 0.5 / 3.6).K for k in range(low, high + 1)])
        self._gains = torch.as_tensor(gains)
        self._projection = torch.as_tensor(AXLE_MAP.projection.T.copy())

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        """``(N, 2)``: the normalised axle currents of the observations ``(N, 17)``."""
        speeds = (obs[:, SPEED_OBS_INDEX] * float(self.scales[SPEED_OBS_INDEX])).detach().cpu().numpy()
        keys = speed_key(speeds) - self.first_key
        if keys.min() < 0 or keys.max() >= self._gains.shape[0]:
            raise ValueError(f"speeds {speeds.min() * 3.6:.1f}-{speeds.max() * 3.6:.1f} km/h lie "
                             "outside the tabulated designs")  # fmt: skip
        z = torch.cat([obs[:, : len(STATE_NAMES)] @ self._projection.to(obs),
                       obs[:, [STEERING_OBS_INDEX, STEERING_RATE_OBS_INDEX]]], 1)  # fmt: skip
        K = self._gains.to(obs)[torch.as_tensor(keys, device=obs.device)]
        return torch.clamp(-(K @ z[:, :, None])[:, :, 0], -1.0, 1.0)


class ResidualActor:
    """The residual network: a PPO ``MlpPolicy``'s actor, with its biases held at zero and the
    speed input cut (so odd in the rest of the observation), and the combination rule.

    :param model: the PPO model whose actor is trained (and saved).
    :param base: the base controller (:class:`TorchLQRFeedforward`).
    :param scale: the residual's authority (:func:`agents.learning.residual.check_scale`).
    """

    def __init__(self, model: PPO, base: TorchLQRFeedforward, scale: float) -> None:
        self.model, self.base, self.scale = model, base, check_scale(scale)
        policy = model.policy
        self.parameters: list[torch.nn.Parameter] = []
        for module in (*policy.mlp_extractor.policy_net, policy.action_net):
            if isinstance(module, torch.nn.Linear):
                if module.bias is not None:
                    with torch.no_grad():
                        module.bias.zero_()
                    module.bias.requires_grad_(False)
                self.parameters.append(module.weight)
        first = next(m for m in policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear))
        with torch.no_grad():
            first.weight[:, SPEED_OBS_INDEX] = 0.0
        mask = torch.ones_like(first.weight)
        mask[:, SPEED_OBS_INDEX] = 0.0
        first.weight.register_hook(lambda grad: grad * mask)
        with torch.no_grad():  # start at the base: a residual of (almost) nothing
            policy.action_net.weight.mul_(0.01)

    def residual(self, obs: torch.Tensor) -> torch.Tensor:
        policy = self.model.policy
        features = obs.to(torch.float32)
        latent = policy.mlp_extractor.forward_actor(features)
        return torch.clamp(policy.action_net(latent).to(obs.dtype), -1.0, 1.0)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        """The env's action: ``clip(base + scale clip(residual))``, as the residual agents'."""
        return torch.clamp(self.base(obs) + self.scale * self.residual(obs), -1.0, 1.0)


def episode_loss(terms: dict[str, torch.Tensor], config: EnvConfig, settings: APGSettings,
                 tau: float) -> tuple[torch.Tensor, dict[str, float]]:  # fmt: skip
    """The loss of a batch of episodes (:func:`truckroll_env.differentiable.rollout_terms`'s
    histories, ``(steps, N)``) and its terms, batch means."""
    R = torch.cat([terms["R_f"].abs(), terms["R_r"].abs()], 0)
    peak = tau * torch.logsumexp(R / tau, 0)
    pressure = (torch.relu(terms["pressures"].abs() / config.actuator.P_s
                           - settings.pressure_barrier) ** 2).sum((0, 2))  # fmt: skip
    travel = torch.stack([terms["susp_roll_f"], terms["susp_roll_r"]], 2).abs()
    stop = (torch.relu(travel / config.vehicle.susp_roll_max - 0.95) ** 2).sum((0, 2))
    actions = terms["actions"]
    rate = ((actions[1:] - actions[:-1]) ** 2).sum((0, 2))
    parts = {"peak": peak.mean(), "pressure": settings.pressure_weight * pressure.mean(),
             "stop": settings.stop_weight * stop.mean(), "rate": settings.rate_weight * rate.mean()}  # fmt: skip
    loss = parts["peak"] + parts["pressure"] + parts["stop"] + parts["rate"]
    return loss, {k: float(v.detach()) for k, v in parts.items()}


def inside_the_physics(result: Mapping[str, torch.Tensor]) -> bool:
    """Whether validation episodes (:func:`run_episodes`' result) stayed inside the physics: no
    relief valve opened and no bump stop touched in any episode the truck survived. An episode
    that lifts a wheel has failed by its peak already (``|R| >= 1``); the relief steps of its
    last moments, where every policy tried loses the truck, would otherwise disqualify every
    model of a run and keep its first evaluation's as the best."""
    survived = result["episode_peak"] < 1.0
    return not bool(((result["relief_steps"] + result["contact_steps"]) * survived).any())


def run_episodes(policy: Any, config: EnvConfig, episodes: list, tables: StepTables,
                 grad: bool, steps: int | None = None) -> dict[str, torch.Tensor]:  # fmt: skip
    """Roll ``policy`` through ``episodes`` (torch); the histories ``(steps, N)`` with the
    actions, and each episode's peak ``max |R|`` until its lift-off, relief and contact steps.

    :param steps: the steps to run (default: the whole episode, ``config.episode_steps``)."""
    batch = DifferentiableBatch(config, episodes, tables=tables)
    with torch.set_grad_enabled(grad):
        obs = batch.reset()
        history: dict[str, list[torch.Tensor]] = {}
        alive = torch.ones(len(episodes), dtype=torch.bool)
        peak = torch.zeros(len(episodes), dtype=torch.float64)
        relief = torch.zeros(len(episodes), dtype=torch.long)
        contact = torch.zeros(len(episodes), dtype=torch.long)
        for _ in range(config.episode_steps if steps is None else steps):
            action = policy(obs)
            info = batch.step(action, terms=False)  # the loss is its own: no reward terms
            obs = info["obs"]
            for key in ("R_f", "R_r", "pressures", "susp_roll_f", "susp_roll_r"):
                history.setdefault(key, []).append(info[key])
            history.setdefault("actions", []).append(action)
            R = torch.maximum(info["R_f"].abs(), info["R_r"].abs()).detach()
            peak = torch.where(alive, torch.maximum(peak, R), peak)
            relief += (info["relief_active"] & alive).long()
            contact += (info["travel_violation"] & alive).long()
            alive = alive & ~info["lift_off"]
    out = {k: torch.stack(v) for k, v in history.items()}
    out.update(episode_peak=peak, relief_steps=relief, contact_steps=contact)
    return out


def train_apg(spec: Any) -> Any:
    """Train a residual policy by analytic policy gradients; return the run folder's path.

    :param spec: the run (:class:`agents.learning.training.RunSpec`, ``algo="apg"``): its
        ``n_timesteps`` (environment steps: batches of ``batch_episodes`` episodes until spent),
        seed, evaluation (``eval_freq`` steps, ``eval_episodes`` validation episodes), folders,
        hyperparameters and env arguments.
    """
    from agents.evaluation.evaluate import progress_wanted
    from agents.learning.runtime import (
        _versions,
        check_env_id,
        closing_comparison,
        on_sigterm,
        save_final,
    )

    torch.set_num_threads(max(spec.threads, 1))
    if spec.trained_agent:
        raise ValueError("apg starts from its base (-i is for ppo|sac: train.py --algo ppo -i RUN "
                         "fine-tunes an apg run)")  # fmt: skip
    params = load_hyperparams("apg", spec.env_id, spec.conf_file, spec.hyperparams)
    settings = APGSettings.from_hyperparams(params)
    residual = params.get("residual") or {}
    if residual.get("base", "lqr_ff") not in BASES:
        raise ValueError(f"apg's base must be one of {', '.join(BASES)}, got {residual.get('base')!r}")
    scale = check_scale(residual.get("scale", 2.0))
    check_env_id(spec.env_id)
    track_kwargs = dict(gym.spec(spec.env_id).kwargs) if spec.env_id in TRACKS else {}
    env_kwargs = {**track_kwargs, **dict(params.get("env_kwargs") or {}), **spec.env_kwargs}
    config = config_from_kwargs(**env_kwargs)
    if config.observation != "state" or config.n_actions != 2:
        raise ValueError("apg needs observation='state' and action_mode='antisymmetric' (the "
                         f"base's layout), got {config.observation!r}, {config.action_mode!r}")  # fmt: skip
    steps_per_batch = settings.batch_episodes * config.episode_steps
    n_timesteps = _positive_int(spec.n_timesteps or params.get("n_timesteps", 4_000_000),
                                "n_timesteps")  # fmt: skip
    iterations = max(1, math.ceil(n_timesteps / steps_per_batch))

    env = gym.make(spec.env_id, **env_kwargs)
    base = TorchLQRFeedforward(env.unwrapped, config.speed_range_kmh)
    model = PPO("MlpPolicy", DummyVecEnv([lambda: gym.make(spec.env_id, **env_kwargs)]),
                seed=spec.seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": {"pi": list(settings.net_arch), "vf": list(settings.net_arch)},
                               "activation_fn": torch.nn.Tanh})  # fmt: skip
    actor = ResidualActor(model, base, scale)
    with torch.no_grad():
        model.policy.log_std.fill_(math.log(settings.exploration_std))
    optimiser = torch.optim.Adam(actor.parameters, lr=settings.learning_rate)
    tables = StepTables(config)
    train_rng = np.random.default_rng(spec.seed + TRAIN_SEED_OFFSET)
    validation = [draw_episode(config, np.random.default_rng(spec.seed + VALIDATION_SEED_OFFSET + i),
                               None) for i in range(spec.eval_episodes)]  # fmt: skip
    run = RunFolder.create(spec.log_folder, spec.algo, spec.env_id)
    # what the saved model is: a PPO model with the residual on its base (what every loader reads)
    hyperparams = {"policy": "MlpPolicy", "normalize": False,
                   "residual": {"base": "lqr_ff", "scale": scale},
                   "policy_kwargs": f"dict(net_arch=dict(pi={list(settings.net_arch)}, "
                                    f"vf={list(settings.net_arch)}), activation_fn=nn.Tanh)"}  # fmt: skip
    run.write_config({
        "args": {k: v for k, v in vars(spec).items() if k != "hyperparams"},
        "hyperparams": hyperparams, "env_kwargs": env_kwargs,
        "n_timesteps": iterations * steps_per_batch, "n_envs": settings.batch_episodes,
        "apg": {**asdict(settings), "net_arch": list(settings.net_arch)},  # how it was trained
        "command": " ".join(sys.argv), "versions": _versions(),
    })  # fmt: skip
    run.write_zoo_config(spec, hyperparams, env_kwargs, settings.batch_episodes,
                         iterations * steps_per_batch)  # fmt: skip
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(spec.tensorboard_log or run.tensorboard))
    progress = progress_wanted(spec.progress, sys.stdout)
    bar = None
    if progress:
        from tqdm.rich import tqdm

        bar = tqdm(total=iterations * steps_per_batch)
    eval_every = max(1, round(spec.eval_freq / steps_per_batch)) if spec.eval_freq else 0
    best, log, t0, interrupted = (math.inf, False), [], time.perf_counter(), False
    skipped = 0  # batches whose gradient was not finite

    def evaluate(iteration: int) -> None:
        nonlocal best
        result = run_episodes(actor, config, validation, tables, grad=False)
        peak = float(result["episode_peak"].mean())
        relief, contact = int(result["relief_steps"].sum()), int(result["contact_steps"].sum())
        steps = (iteration + 1) * steps_per_batch
        log.append((steps, peak, relief, contact))
        for name, value in (("peak", peak), ("relief_steps", relief), ("contact_steps", contact)):
            writer.add_scalar(f"validation/{name}", value, steps)
        inside = inside_the_physics(result)
        if (not inside, peak) < (not best[1], best[0]) or not math.isfinite(best[0]):
            best = (peak, inside)
            model.num_timesteps = steps
            save_model(model, run.best_model)
        if spec.verbose:
            print(f"steps {steps}: validation peak {peak:.4f} ({len(validation)} episodes), "
                  f"relief steps {relief}, stop-contact steps {contact}", flush=True)

    try:
        with on_sigterm():
            for iteration in range(iterations):
                fraction = iteration / max(iterations - 1, 1)
                tau = settings.tau_start * (settings.tau_end / settings.tau_start) ** fraction
                lr = settings.learning_rate * (settings.learning_rate_final
                                               / settings.learning_rate) ** fraction  # fmt: skip
                for group in optimiser.param_groups:
                    group["lr"] = lr
                episodes = [draw_episode(config, train_rng, None)
                            for _ in range(settings.batch_episodes)]  # fmt: skip
                terms = run_episodes(actor, config, episodes, tables, grad=True)
                loss, parts = episode_loss(terms, config, settings, tau)
                optimiser.zero_grad()
                loss.backward()
                norm = torch.nn.utils.clip_grad_norm_(actor.parameters, settings.max_grad_norm)
                steps = (iteration + 1) * steps_per_batch
                if torch.isfinite(loss) and torch.isfinite(norm):
                    optimiser.step()
                else:  # a non-finite gradient would make every weight NaN: the batch is dropped
                    skipped += 1
                    writer.add_scalar("train/skipped_batches", skipped, steps)
                    print(f"steps {steps}: the batch's loss or gradient is not finite; "
                          "skipped", file=sys.stderr)  # fmt: skip
                    continue
                writer.add_scalar("train/loss", loss.item(), steps)
                for name, value in parts.items():
                    writer.add_scalar(f"train/{name}", value, steps)
                writer.add_scalar("train/episode_peak_R", float(terms["episode_peak"].mean()), steps)
                writer.add_scalar("train/relief_steps", int(terms["relief_steps"].sum()), steps)
                writer.add_scalar("train/grad_norm", float(norm), steps)
                writer.add_scalar("train/tau", tau, steps)
                writer.add_scalar("train/time_s", time.perf_counter() - t0, steps)
                if bar is not None:
                    bar.update(steps_per_batch)
                if eval_every and (iteration + 1) % eval_every == 0:
                    evaluate(iteration)
    except KeyboardInterrupt:
        interrupted = True
        if bar is not None:
            bar.close()
            bar = None
        print("\ninterrupted: saving the model", file=sys.stderr)
    finally:
        if bar is not None:
            bar.close()
    with on_sigterm(signal.SIG_IGN):
        model.num_timesteps = (iteration + 1) * steps_per_batch if not interrupted else \
            iteration * steps_per_batch  # fmt: skip
        final = save_final(run, model, spec.env_id)
        if log:  # SB3's evaluations.npz layout, the validation peaks as its results
            run.write_evaluations(timesteps=np.array([r[0] for r in log]),
                                  results=np.array([[r[1]] for r in log]),
                                  relief_steps=np.array([r[2] for r in log]),
                                  contact_steps=np.array([r[3] for r in log]))  # fmt: skip
        writer.close()
        print(f"saved {final} after {model.num_timesteps} steps "
              f"({time.perf_counter() - t0:.0f} s of training)")
    if spec.final_evaluation and not interrupted:
        closing_comparison(run, spec.env_id, env_kwargs, spec.progress)
    return run.path
