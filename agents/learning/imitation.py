"""Imitation of the MPC: behaviour cloning, then DAgger, of a network of valve currents.

The causal MPC (:mod:`agents.controllers.mpc`) solves a quadratic program every step, about a
millisecond; a network is a few matrix products. This learner fits such a network to the MPC's
actions.

**The expert's labels.** Episodes are drawn from the env's own distribution (from the run's seed:
never the suite's seeds, nor the validation seeds) and rolled out by torch
(:class:`truckroll_env.differentiable.DifferentiableBatch`, the env's own step, ``batch_episodes``
trucks at once); the expert (``mpc``, or ``mpc_preview`` on ``TruckRollPreview-v0``) labels every
observation visited until the episode ends (the env's termination, a lift-off, or its last
step). Each truck is a row of the expert's episode memory (:meth:`agents.controllers.mpc.MPCPolicy.solve`): its warm start, its last plan and
the peak so far are those of the trajectory it labels.

**Behaviour cloning** (round 0) rolls out the expert itself and fits the network to its labels by
the mean squared error of the normalised currents (:func:`imitation_loss`: after the current
limit, so that a label at the limit is met by any action past it). **DAgger** (Ross, Gordon,
Bagnell, "A reduction of imitation learning and structured prediction to no-regret online
learning", AISTATS 2011) then runs ``dagger_iterations`` rounds: the truck is driven by the
mixture ``beta_i expert + (1 - beta_i) learner`` (each step's action the expert's with probability
``beta_i = beta beta_decay^(i-1)``), the expert labels the states the mixture visits (it runs in the
shadow: it sees the learner's trajectory, its action is applied only where the draw says so), the
labels join the data set and the network is refitted on all of it. The budget (``n_timesteps``,
labelled environment steps) is split evenly over the ``1 + dagger_iterations`` rounds.

**The policy** is the actor of a Stable-Baselines3 PPO ``MlpPolicy`` (tanh), as apg's
(:mod:`agents.learning.apg`), either

* a residual on LQR-FF (``residual: {base: lqr_ff, scale: 2.0}``, the ymls' default),
  ``a = clip(base + scale clip(net))``, apg's :class:`~agents.learning.apg.ResidualActor` (biases
  held at zero, the speed input cut: odd in the state and steering, so mirror-symmetric and zero
  at rest), or
* plain (``--hyperparams residual:None``): ``a = clip(net)``, the whole actor with its biases and
  the speed input (neither symmetric nor zero at rest by construction: only as far as the data
  teach it).

The run is saved as that PPO model: ``python -m agents.evaluation RUN``, ``agents.evaluation.watch``
and ``train.py --algo ppo -i RUN`` take it as any run. After a round's fit, once ``eval_freq``
labelled steps have passed since the last evaluation, and after the last round, the policy runs
on ``eval_episodes`` validation episodes (torch, as apg's); ``best_model.zip`` is the model of the
lowest validation peak among the evaluations with no relief step and no stop contact (else the
lowest peak). TensorBoard logs the fits' losses, the data set, the rollouts' peaks and the
validation; ``evaluations.npz`` the validation peaks and the imitation error on the expert's own
validation states.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.controllers.mpc import MPCPolicy
from agents.controllers.policy import BasePolicy
from agents.controllers.registry import PREVIEW_BASELINES, make_baseline
from agents.learning.apg import ResidualActor, TorchLQRFeedforward, run_episodes
from agents.learning.hyperparams import _positive_int, load_hyperparams
from agents.learning.residual import check_scale
from agents.learning.run_folder import RunFolder, save_model
from truckroll_env import TRACKS
from truckroll_env.differentiable import DifferentiableBatch
from truckroll_env.dynamics import StepTables
from truckroll_env.simulation import EnvConfig, Episode, config_from_kwargs, draw_episode

#: the training episodes' seed offset, the validation episodes' (apg's: < 9 000, so not the sweep's
#: validation seeds; < 10 000, so never the suite's) and the mixture draws' stream
TRAIN_SEED_OFFSET, VALIDATION_SEED_OFFSET, MIXTURE_STREAM = 0, 5_000, 1
#: the experts this learner imitates (the baselines of that name)
EXPERTS = ("mpc", "mpc_preview", "lqr_ff")
#: the learners that are this module, and the rounds each allows
ALGOS = ("bc", "dagger")


def _number(value: Any, name: str, low: float, high: float = math.inf,
            low_open: bool = True, high_open: bool = False) -> float:  # fmt: skip
    """A finite number in the interval, else a ValueError naming ``name`` and the value."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (
            value < high if high_open else value <= high)  # fmt: skip
    if not ok:
        lo, hi = "(" if low_open else "[", ")" if high_open or high == math.inf else "]"
        raise ValueError(f"{name} must be a number in {lo}{low:g}, {high:g}{hi}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ImitationSettings:
    """The learner's hyperparameters (``hyperparams/bc.yml``, ``hyperparams/dagger.yml``; every one
    a ``--hyperparams`` key).

    :param expert: the baseline imitated (``mpc``; ``mpc_preview`` on an env with the steering
        preview; ``lqr_ff`` for tests).
    :param dagger_iterations: DAgger rounds after behaviour cloning (0: behaviour cloning only).
    :param beta: the expert's share of the actions in the first DAgger round (-, in [0, 1]);
        round ``i`` uses ``beta beta_decay^(i-1)``.
    :param beta_decay: its factor per round (-, in [0, 1]).
    :param batch_episodes: episodes rolled out together (-).
    :param epochs: passes over the whole data set per fit (-).
    :param minibatch_size: samples per gradient step (-).
    :param learning_rate: Adam's step at the start of each fit; ``learning_rate_final`` at its end
        (annealed geometrically over the fit's epochs).
    :param weight_decay: Adam's L2 weight decay (-, >= 0).
    :param warm_start: each refit starts from the last round's weights (else from the
        initialisation again, as Ross et al.'s "train a new policy on the aggregate").
    :param net_arch: the hidden layers of the network.
    :param exploration_std: the saved PPO model's action noise (std, normalised current): what a
        PPO fine-tuning starts exploring with; no effect on the deterministic policy.
    """

    expert: str = "mpc"
    dagger_iterations: int = 0
    beta: float = 0.5
    beta_decay: float = 0.5
    batch_episodes: int = 16
    epochs: int = 20
    minibatch_size: int = 256
    learning_rate: float = 1e-3
    learning_rate_final: float = 1e-4
    weight_decay: float = 0.0
    warm_start: bool = True
    net_arch: tuple[int, ...] = (64, 64)
    exploration_std: float = 0.05

    def __post_init__(self) -> None:
        if self.expert not in EXPERTS:
            raise ValueError(f"expert must be one of {', '.join(EXPERTS)}, got {self.expert!r}")
        if isinstance(self.dagger_iterations, bool) or not isinstance(self.dagger_iterations, int) \
                or self.dagger_iterations < 0:  # fmt: skip
            raise ValueError(f"dagger_iterations must be an integer >= 0, got {self.dagger_iterations!r}")
        for name in ("batch_episodes", "epochs", "minibatch_size"):
            _positive_int(getattr(self, name), name)
        for name in ("beta", "beta_decay"):
            _number(getattr(self, name), name, 0.0, 1.0, low_open=False)
        for name in ("learning_rate", "learning_rate_final", "exploration_std"):
            _number(getattr(self, name), name, 0.0)
        _number(self.weight_decay, "weight_decay", 0.0, low_open=False)
        if not isinstance(self.warm_start, bool):
            raise ValueError(f"warm_start must be true or false, got {self.warm_start!r}")
        arch = tuple(self.net_arch) if isinstance(self.net_arch, (list, tuple)) else None
        if not arch or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in arch):
            raise ValueError(f"net_arch must be a list of positive layer widths, got {self.net_arch!r}")
        object.__setattr__(self, "net_arch", arch)

    @classmethod
    def from_hyperparams(cls, params: Mapping[str, Any]) -> ImitationSettings:
        """The settings in a hyperparameter block (its other keys are the run's)."""
        names = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in params.items() if k in names})

    def beta_of(self, round_: int) -> float:
        """The expert's share of the actions in round ``round_`` (0: behaviour cloning, all)."""
        return 1.0 if round_ == 0 else self.beta * self.beta_decay ** (round_ - 1)


class PlainActor:
    """The whole actor of a PPO ``MlpPolicy`` as the policy: ``a = clip(net(obs))``.

    :param model: the PPO model whose actor is trained (and saved).
    """

    def __init__(self, model: PPO) -> None:
        self.model = model
        policy = model.policy
        self.parameters: list[torch.nn.Parameter] = [
            *policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]

    def raw(self, obs: torch.Tensor, base: torch.Tensor | None = None) -> torch.Tensor:
        """The action before the current limit, ``(N, 2)``."""
        policy = self.model.policy
        latent = policy.mlp_extractor.forward_actor(obs.to(torch.float32))
        return policy.action_net(latent).to(obs.dtype)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.clamp(self.raw(obs), -1.0, 1.0)


def residual_raw(actor: ResidualActor, obs: torch.Tensor, base: torch.Tensor | None = None
                 ) -> torch.Tensor:  # fmt: skip
    """A residual actor's action before the current limit, ``base + scale clip(net)``
    (``base``: the base's actions of ``obs``, if already known)."""
    base = actor.base(obs) if base is None else base
    return base + actor.scale * actor.residual(obs)


def imitation_loss(raw: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
    """The mean squared error of the normalised currents after the current limit,
    ``mean (clip(raw) - label)^2``, with the clip's flat part replaced by the distance to the
    label: where the label lies inside the limit, an action past the limit is pulled back by its
    full distance (the clip would give it no gradient); where the label is at the limit, any
    action at or past it costs nothing. Zero exactly where ``clip(raw) == label``.

    :param raw: the policy's actions before the limit ``(N, 2)`` (normalised current).
    :param label: the expert's actions ``(N, 2)``, in [-1, 1].
    """
    error = raw - label
    beyond = ((label >= 1.0) & (raw >= 1.0)) | ((label <= -1.0) & (raw <= -1.0))
    return torch.where(beyond, torch.zeros_like(error), error).pow(2).mean()


@dataclass
class Rollouts:
    """The labelled steps of a batch of episodes.

    :param obs: the visited observations ``(M, obs_dim)`` (scaled, the env's).
    :param labels: the expert's actions there ``(M, 2)`` (normalised current).
    :param episode: the episode (row of the batch) of each step ``(M,)``.
    :param step: the step of each ``(M,)``.
    :param peak: each episode's peak ``max |R|`` until its lift-off, as driven ``(N,)``.
    :param relief_steps: each episode's steps with a relief valve open; ``contact_steps`` with a
        bump stop in contact.
    :param expert_share: the fraction of the steps the expert's action drove (-).
    """

    obs: np.ndarray
    labels: np.ndarray
    episode: np.ndarray
    step: np.ndarray
    peak: np.ndarray
    relief_steps: np.ndarray
    contact_steps: np.ndarray
    expert_share: float = 1.0

    @property
    def steps(self) -> int:
        return int(self.obs.shape[0])


def label_batch(expert: BasePolicy, obs: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """The expert's actions ``(N, 2)`` of a batch of observations, one per episode (row).

    An MPC solves the live rows only, each with its own row's episode memory; any other expert
    is asked for the whole batch (its memory, if any, row by row). Rows no longer live get 0.
    """
    labels = np.zeros((obs.shape[0], 2))
    if isinstance(expert, MPCPolicy):
        for row in np.flatnonzero(alive):
            labels[row] = expert.solve(obs[row], int(row)).u[0]
    else:
        labels[alive] = np.asarray(expert.predict(obs)[0], dtype=float)[alive]
    return np.clip(labels, -1.0, 1.0)


def collect(expert: BasePolicy, learner: Callable[[torch.Tensor], torch.Tensor] | None,
            config: EnvConfig, episodes: list[Episode], tables: StepTables, beta: float = 1.0,
            rng: np.random.Generator | None = None, steps: int | None = None) -> Rollouts:  # fmt: skip
    """Roll out a batch of episodes, the expert labelling every step; the labelled steps.

    :param expert: the labelling policy (an :class:`MPCPolicy`: one row of memory per episode).
    :param learner: the learner (a torch function of the observations ``(N, obs_dim)``), or
        ``None``: the expert drives.
    :param beta: each step's action is the expert's with this probability, else the learner's
        (-, in [0, 1]; ignored without a learner).
    :param rng: the generator of those draws (needed when ``0 < beta < 1``).
    :param steps: the steps to run (default: the whole episode).
    """
    _number(beta, "beta", 0.0, 1.0, low_open=False)
    if learner is not None and 0 < beta < 1 and rng is None:
        raise ValueError("rng: a generator is needed to mix the expert and the learner")
    batch = DifferentiableBatch(config, episodes, tables=tables)
    n = len(episodes)
    obs_t = batch.reset()
    expert.reset()
    first = obs_t.numpy()
    if isinstance(expert, MPCPolicy):
        for row in range(n):
            expert.prepare(first[row], row)
    else:
        expert.prepare(first[0])
    alive = np.ones(n, dtype=bool)
    peak, relief, contact = np.zeros(n), np.zeros(n, dtype=int), np.zeros(n, dtype=int)
    rows: dict[str, list[np.ndarray]] = {"obs": [], "labels": [], "episode": [], "step": []}
    driven = expert_driven = 0
    with torch.no_grad():
        for t in range(config.episode_steps if steps is None else steps):
            if not alive.any():
                break
            obs = obs_t.numpy().copy()
            labels = label_batch(expert, obs, alive)
            rows["obs"].append(obs[alive])
            rows["labels"].append(labels[alive])
            rows["episode"].append(np.flatnonzero(alive))
            rows["step"].append(np.full(int(alive.sum()), t))
            if learner is None or beta >= 1.0:
                action, by_expert = labels, np.ones(n, dtype=bool)
            else:
                action = learner(obs_t).numpy().astype(float)
                by_expert = (rng.random(n) < beta) if beta > 0 else np.zeros(n, dtype=bool)
                action = np.where(by_expert[:, None], labels, action)
            driven += int(alive.sum())
            expert_driven += int((by_expert & alive).sum())
            info = batch.step(torch.as_tensor(action, dtype=obs_t.dtype), terms=False)
            obs_t = info["obs"]
            R = np.maximum(info["R_f"].abs().numpy(), info["R_r"].abs().numpy())
            peak = np.where(alive, np.maximum(peak, R), peak)
            relief += (info["relief_active"].numpy() & alive).astype(int)
            contact += (info["travel_violation"].numpy() & alive).astype(int)
            ended = info["lift_off"].numpy()  # the env's termination
            if config.terminate_on_travel_limit:
                ended = ended | info["travel_violation"].numpy()
            alive &= ~ended
    stacked = {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in rows.items()}
    return Rollouts(stacked["obs"], stacked["labels"], stacked["episode"].astype(int),
                    stacked["step"].astype(int), peak, relief, contact,
                    expert_driven / max(driven, 1))  # fmt: skip


@dataclass
class Dataset:
    """The aggregated labelled steps: observations, labels, the base's actions there (residual
    policies) and the round each step was collected in."""

    obs: list[torch.Tensor] = field(default_factory=list)
    labels: list[torch.Tensor] = field(default_factory=list)
    base: list[torch.Tensor] = field(default_factory=list)
    rounds: list[np.ndarray] = field(default_factory=list)

    def add(self, rollouts: Rollouts, round_: int, base: Callable[[torch.Tensor], torch.Tensor] | None
            ) -> None:  # fmt: skip
        obs = torch.as_tensor(rollouts.obs, dtype=torch.float64)
        self.obs.append(obs)
        self.labels.append(torch.as_tensor(rollouts.labels, dtype=torch.float64))
        if base is not None:
            with torch.no_grad():
                self.base.append(base(obs))
        self.rounds.append(np.full(rollouts.steps, round_))

    def tensors(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        base = torch.cat(self.base) if self.base else None
        return torch.cat(self.obs), torch.cat(self.labels), base

    def __len__(self) -> int:
        return sum(int(o.shape[0]) for o in self.obs)


def fit(actor: Any, data: Dataset, settings: ImitationSettings, generator: torch.Generator,
        parameters: list[torch.nn.Parameter],
        log: Callable[[int, float], None] | None = None) -> float:  # fmt: skip
    """Fit the actor to the data set by Adam on :func:`imitation_loss`: ``epochs`` passes of
    shuffled minibatches (``generator``), the step annealed geometrically from ``learning_rate``
    to ``learning_rate_final``; the last epoch's mean loss.

    :param actor: a :class:`PlainActor` or a :class:`~agents.learning.apg.ResidualActor`.
    :param parameters: the parameters trained.
    :param log: called with (epoch, its mean loss).
    """
    obs, labels, base = data.tensors()
    raw = actor.raw if isinstance(actor, PlainActor) else (
        lambda o, b: residual_raw(actor, o, b))  # fmt: skip
    optimiser = torch.optim.Adam(parameters, lr=settings.learning_rate,
                                 weight_decay=settings.weight_decay)  # fmt: skip
    m, size = obs.shape[0], settings.minibatch_size
    mean = math.nan
    for epoch in range(settings.epochs):
        fraction = epoch / max(settings.epochs - 1, 1)
        for group in optimiser.param_groups:
            group["lr"] = settings.learning_rate * (settings.learning_rate_final
                                                    / settings.learning_rate) ** fraction  # fmt: skip
        order = torch.randperm(m, generator=generator)
        total = 0.0
        for start in range(0, m, size):
            index = order[start:start + size]
            loss = imitation_loss(raw(obs[index], None if base is None else base[index]),
                                  labels[index])  # fmt: skip
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * index.numel()
        mean = total / m
        if log is not None:
            log(epoch, mean)
    return mean


def imitation_error(actor: Any, rollouts: Rollouts) -> float:
    """The mean squared error of the actor's (limited) currents against the expert's labels of
    ``rollouts`` (normalised current squared)."""
    with torch.no_grad():
        action = actor(torch.as_tensor(rollouts.obs, dtype=torch.float64)).numpy()
    return float(np.mean((action - rollouts.labels) ** 2))


def make_actor(model: PPO, env: Any, config: EnvConfig, scale: float | None
               ) -> tuple[Any, list[torch.nn.Parameter]]:  # fmt: skip
    """The policy on ``model``'s actor and the parameters it trains: a residual of ``scale`` on
    LQR-FF, or (``scale`` None) the plain actor."""
    if scale is None:
        actor = PlainActor(model)
        return actor, actor.parameters
    actor = ResidualActor(model, TorchLQRFeedforward(env, config.speed_range_kmh), scale)
    return actor, actor.parameters


def round_episodes(n_timesteps: int, episode_steps: int, rounds: int) -> int:
    """The episodes of each round: the budget of labelled steps split evenly over the rounds
    (rounded up to whole episodes, at least one)."""
    return max(1, math.ceil(n_timesteps / episode_steps / rounds))


def train_imitation(spec: Any) -> Any:
    """Behaviour cloning (``algo="bc"``) or DAgger (``algo="dagger"``) of the MPC; return the run
    folder's path.

    :param spec: the run (:class:`agents.learning.training.RunSpec`): its ``n_timesteps``
        (labelled environment steps, split evenly over the rounds), seed, evaluation
        (``eval_episodes`` validation episodes after a round's fit, once ``eval_freq`` labelled
        steps have passed since the last evaluation, and after the last round; never with either
        0), folders, hyperparameters and env arguments.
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
    if spec.algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)} for imitation, got {spec.algo!r}")
    if spec.trained_agent:
        raise ValueError(f"{spec.algo} starts from its initialisation (-i is for ppo|sac: "
                         f"train.py --algo ppo -i RUN fine-tunes a {spec.algo} run)")  # fmt: skip
    params = load_hyperparams(spec.algo, spec.env_id, spec.conf_file, spec.hyperparams)
    settings = ImitationSettings.from_hyperparams(params)
    if spec.algo == "bc" and settings.dagger_iterations != 0:
        raise ValueError(f"dagger_iterations must be 0 for bc (--algo dagger runs DAgger), got "
                         f"{settings.dagger_iterations!r}")  # fmt: skip
    if spec.algo == "dagger" and settings.dagger_iterations < 1:
        raise ValueError(f"dagger_iterations must be >= 1 for dagger (--algo bc is behaviour "
                         f"cloning alone), got {settings.dagger_iterations!r}")  # fmt: skip
    residual = params.get("residual")
    scale: float | None = None  # None: the plain actor
    if residual:
        if not isinstance(residual, Mapping) or set(residual) - {"base", "scale"}:
            raise ValueError(f"residual must be a mapping of base and scale, got {residual!r}")
        if residual.get("base", "lqr_ff") != "lqr_ff":
            raise ValueError(f"the residual's base must be lqr_ff, got {residual.get('base')!r}")
        scale = check_scale(residual.get("scale", 2.0))
    check_env_id(spec.env_id)
    track_kwargs = dict(gym.spec(spec.env_id).kwargs) if spec.env_id in TRACKS else {}
    env_kwargs = {**track_kwargs, **dict(params.get("env_kwargs") or {}), **spec.env_kwargs}
    config = config_from_kwargs(**env_kwargs)
    if config.observation != "state" or config.n_actions != 2:
        raise ValueError(f"{spec.algo} needs observation='state' and action_mode='antisymmetric' "
                         f"(the expert's and the base's layout), got {config.observation!r}, "
                         f"{config.action_mode!r}")  # fmt: skip
    if settings.expert in PREVIEW_BASELINES and config.n_preview == 0:
        raise ValueError(f"expert {settings.expert!r} reads the steering preview: train on "
                         "TruckRollPreview-v0 (or steering_preview > 0)")  # fmt: skip
    n_timesteps = _positive_int(spec.n_timesteps or params.get("n_timesteps", 125_000),
                                "n_timesteps")  # fmt: skip
    rounds = 1 + settings.dagger_iterations
    per_round = round_episodes(n_timesteps, config.episode_steps, rounds)

    env = gym.make(spec.env_id, **env_kwargs)
    expert = make_baseline(settings.expert, env.unwrapped)
    model = PPO("MlpPolicy", DummyVecEnv([lambda: gym.make(spec.env_id, **env_kwargs)]),
                seed=spec.seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": {"pi": list(settings.net_arch), "vf": list(settings.net_arch)},
                               "activation_fn": torch.nn.Tanh})  # fmt: skip
    actor, parameters = make_actor(model, env.unwrapped, config, scale)
    initial = [p.detach().clone() for p in parameters]
    with torch.no_grad():
        model.policy.log_std.fill_(math.log(settings.exploration_std))
    tables = StepTables(config)
    train_rng = np.random.default_rng(spec.seed + TRAIN_SEED_OFFSET)
    mixture_rng = np.random.default_rng([spec.seed, MIXTURE_STREAM])
    generator = torch.Generator().manual_seed(spec.seed)
    validation = [draw_episode(config, np.random.default_rng(spec.seed + VALIDATION_SEED_OFFSET + i),
                               None) for i in range(spec.eval_episodes)]  # fmt: skip
    evaluating = bool(spec.eval_freq) and bool(validation)
    run = RunFolder.create(spec.log_folder, spec.algo, spec.env_id)
    hyperparams: dict[str, Any] = {
        "policy": "MlpPolicy", "normalize": False,
        "policy_kwargs": f"dict(net_arch=dict(pi={list(settings.net_arch)}, "
                         f"vf={list(settings.net_arch)}), activation_fn=nn.Tanh)"}  # fmt: skip
    if scale is not None:
        hyperparams["residual"] = {"base": "lqr_ff", "scale": scale}
    budget = rounds * per_round * config.episode_steps
    run.write_config({
        "args": {k: v for k, v in vars(spec).items() if k != "hyperparams"},
        "hyperparams": hyperparams, "env_kwargs": env_kwargs,
        "n_timesteps": budget, "n_envs": settings.batch_episodes,
        "imitation": {**asdict(settings), "net_arch": list(settings.net_arch),
                      "rounds": rounds, "episodes_per_round": per_round},  # how it was trained
        "command": " ".join(sys.argv), "versions": _versions(),
    })  # fmt: skip
    run.write_zoo_config(spec, hyperparams, env_kwargs, settings.batch_episodes, budget)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(spec.tensorboard_log or run.tensorboard))
    progress = progress_wanted(spec.progress, sys.stdout)
    bar = None
    if progress:
        from tqdm.rich import tqdm

        bar = tqdm(total=rounds * per_round)
    t0 = time.perf_counter()
    best, log, interrupted, labelled, done_rounds = (math.inf, False), [], False, 0, 0
    evaluated_at = 0  # the labelled steps at the last evaluation
    data = Dataset()
    base = actor.base if scale is not None else None
    holdout: Rollouts | None = None

    def evaluate(round_: int) -> None:
        nonlocal best
        result = run_episodes(actor, config, validation, tables, grad=False)
        peak = float(result["episode_peak"].mean())
        relief, contact = int(result["relief_steps"].sum()), int(result["contact_steps"].sum())
        error = imitation_error(actor, holdout) if holdout is not None else math.nan
        log.append((labelled, peak, relief, contact, error))
        for name, value in (("peak", peak), ("relief_steps", relief), ("contact_steps", contact),
                            ("imitation_mse", error)):  # fmt: skip
            writer.add_scalar(f"validation/{name}", value, labelled)
        inside = relief == 0 and contact == 0
        if (not inside, peak) < (not best[1], best[0]) or not math.isfinite(best[0]):
            best = (peak, inside)
            model.num_timesteps = labelled
            save_model(model, run.best_model)
        if spec.verbose:
            print(f"round {round_} ({labelled} labelled steps, {time.perf_counter() - t0:.0f} s): "
                  f"validation peak {peak:.4f} ({len(validation)} episodes), relief steps "
                  f"{relief}, stop-contact steps {contact}, imitation MSE on the expert's "
                  f"validation states {error:.2e}", flush=True)  # fmt: skip

    try:
        with on_sigterm():
            if evaluating:  # the expert's own validation: its peak, and states to measure the fit on
                holdout = collect(expert, None, config, validation, tables)
                writer.add_scalar("validation/expert_peak", float(holdout.peak.mean()), 0)
                if spec.verbose:
                    print(f"expert {settings.expert}: validation peak {holdout.peak.mean():.4f}, "
                          f"relief steps {int(holdout.relief_steps.sum())}, stop-contact steps "
                          f"{int(holdout.contact_steps.sum())}", flush=True)  # fmt: skip
            for round_ in range(rounds):
                beta = settings.beta_of(round_)
                learner = None if round_ == 0 else actor
                peaks, shares = [], []
                for start in range(0, per_round, settings.batch_episodes):
                    count = min(settings.batch_episodes, per_round - start)
                    episodes = [draw_episode(config, train_rng, None) for _ in range(count)]
                    rollouts = collect(expert, learner, config, episodes, tables, beta, mixture_rng)
                    data.add(rollouts, round_, base)
                    labelled += rollouts.steps
                    peaks.append(rollouts.peak)
                    shares.append(rollouts.expert_share)
                    if bar is not None:
                        bar.update(count)
                writer.add_scalar("rollout/episode_peak_R", float(np.concatenate(peaks).mean()), labelled)
                writer.add_scalar("rollout/expert_share", float(np.mean(shares)), labelled)
                writer.add_scalar("rollout/beta", beta, labelled)
                writer.add_scalar("data/samples", len(data), labelled)
                if round_ > 0 and not settings.warm_start:
                    with torch.no_grad():
                        for p, p0 in zip(parameters, initial, strict=True):
                            p.copy_(p0)
                steps_at = labelled

                def log_epoch(epoch: int, loss: float, _r: int = round_, _s: int = steps_at) -> None:
                    writer.add_scalar(f"train/loss_round_{_r}", loss, epoch)
                    writer.add_scalar("train/loss", loss, _s)

                loss = fit(actor, data, settings, generator, parameters, log_epoch)
                writer.add_scalar("train/time_s", time.perf_counter() - t0, labelled)
                done_rounds = round_ + 1
                if spec.verbose:
                    print(f"round {round_}: beta {beta:.3f}, {len(data)} samples, fit loss "
                          f"{loss:.2e}, rollout peak {np.concatenate(peaks).mean():.4f}", flush=True)
                if evaluating and (labelled - evaluated_at >= spec.eval_freq or round_ == rounds - 1):
                    evaluate(round_)
                    evaluated_at = labelled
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
        model.num_timesteps = labelled
        final = save_final(run, model, spec.env_id)
        if log:  # SB3's evaluations.npz layout, the validation peaks as its results
            run.write_evaluations(timesteps=np.array([r[0] for r in log]),
                                  results=np.array([[r[1]] for r in log]),
                                  relief_steps=np.array([r[2] for r in log]),
                                  contact_steps=np.array([r[3] for r in log]),
                                  imitation_mse=np.array([r[4] for r in log]))  # fmt: skip
        writer.close()
        print(f"saved {final} after {done_rounds} of {rounds} rounds, {labelled} labelled steps "
              f"({time.perf_counter() - t0:.0f} s of training)")
    if spec.final_evaluation and not interrupted:
        closing_comparison(run, spec.env_id, env_kwargs, spec.progress)
    return run.path
