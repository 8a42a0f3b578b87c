"""Stable-Baselines3 training of valve-current policies, in rl_zoo3's conventions.

``train.py`` is the command line; this module does the work: the hyperparameters
(:mod:`agents.learning.hyperparams`: ``hyperparams/<algo>.yml``, env-id keys and ``default``), the
env stack (batched, dummy or subprocess vec env, optional residual on a baseline,
``VecNormalize``), the run folder (:class:`agents.learning.run_folder.RunFolder`: every file it
writes and what rl_zoo3 reads), the callbacks (:mod:`agents.learning.callbacks`: evaluation,
checkpoints, rollover metrics in TensorBoard) and a clean save on Ctrl-C or SIGTERM. Everything
that can fail (hyperparameters, env arguments, the model to resume) is checked before the run
folder is made: a start that fails leaves no folder behind.
"""

from __future__ import annotations

import shutil
import signal
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from gymnasium.envs.registration import load_env_creator as load_entry_point
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ProgressBarCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecMonitor,
    VecNormalize,
)

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.controllers.registry import make_baseline
from agents.evaluation.evaluate import progress_wanted
from agents.learning.callbacks import (
    FreezeActor,
    PeakEvalCallback,
    Reseed,
    RolloverMetrics,
    SaveBest,
    SaveWithStats,
)
from agents.learning.checkpoint import load_for_training
from agents.learning.hyperparams import (
    ALGOS,
    LEARNERS,
    _positive_int,
    algo_kwargs_from,
    load_hyperparams,
    parse_value,
)
from agents.learning.residual import ResidualVecEnv
from agents.learning.run_folder import TENSORBOARD, RunFolder
from agents.learning.runtime import (  # noqa: F401  (re-exported)
    _versions,
    check_env_id,
    closing_comparison,
    on_sigterm,
    save_final,
)
from truckroll_env import BATCHED, TRACKS

VEC_ENVS = ("dummy", "subproc", "batched")
TRAIN_SEED_OFFSET = 0  # training envs: seed + i; evaluation envs during training: + 5_000
EVAL_SEED_OFFSET = 5_000  # < 10_000: never the evaluation suite's seeds


@dataclass
class RunSpec:
    """Everything that defines a training run (what ``config.yml`` stores).

    :param n_timesteps: the budget in env steps (``None``: the yml's); resuming adds it.
    :param n_envs: parallel training envs (``None``: the yml's).
    :param progress: ``True`` forces a progress bar (SB3's, on stdout, during training; one on
        stderr during the final evaluation), ``False`` none; ``None`` shows each only when its
        stream is a terminal.
    :param trust_checkpoint: resuming may read pickles (older runs' statistics and buffers, zip
        fields SB3 pickled): only for a checkpoint from a trusted source, since a pickle can run
        code.
    """

    algo: str = "sac"
    env_id: str = "TruckRoll-v0"
    n_timesteps: int | None = None
    seed: int = 0
    log_folder: str = "logs"
    eval_freq: int = 10_000
    eval_episodes: int = 10
    save_freq: int = -1
    tensorboard_log: str | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    conf_file: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    n_envs: int | None = None
    vec_env: str = "batched"
    trained_agent: str | None = None
    device: str = "cpu"
    progress: bool | None = None
    threads: int = 1
    final_evaluation: bool = True
    verbose: int = 1
    trust_checkpoint: bool = False

    def __post_init__(self) -> None:
        if self.algo not in ALGOS and self.algo not in LEARNERS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {', '.join([*ALGOS, *LEARNERS])}")
        if self.progress is not None and not isinstance(self.progress, bool):
            raise ValueError(f"progress must be True, False or None, got {self.progress!r}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"unknown vec env {self.vec_env!r}; valid: {', '.join(VEC_ENVS)}")
        for name in ("eval_freq", "eval_episodes"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("n_timesteps", "n_envs"):
            if getattr(self, name) is not None:
                _positive_int(getattr(self, name), name)
        if self.trained_agent is not None and not Path(self.trained_agent).exists():
            raise ValueError(f"checkpoint {self.trained_agent!r} not found (-i)")



def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: Mapping[str, Any],
    vec_env: str,
    residual: Mapping[str, Any] | None,
) -> VecEnv:
    """The training or evaluation env stack, without normalisation.

    :raises ValueError: an unknown env id or env arguments the env refuses.
    """
    check_env_id(env_id)
    env_kwargs = dict(env_kwargs)
    try:  # the env's own checks, in this process (a subprocess worker would only die)
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bad --env-kwargs {env_kwargs}: {exc}") from None
    if vec_env == "batched":
        if env_id not in BATCHED:
            raise ValueError(
                f"--vec-env batched needs a TruckRoll env ({', '.join(BATCHED)}), got {env_id!r}"
            )
        adapter = load_entry_point(BATCHED[env_id][1])
        max_steps = gym.spec(env_id).max_episode_steps
        venv: VecEnv = adapter(n_envs, max_episode_steps=max_steps, **env_kwargs)
        venv = VecMonitor(venv)
    else:

        def factory(rank: int) -> Any:
            def _make() -> gym.Env:
                return Monitor(gym.make(env_id, **env_kwargs))

            return _make

        cls = DummyVecEnv if vec_env == "dummy" else SubprocVecEnv
        venv = cls([factory(i) for i in range(n_envs)])
    venv.seed(seed)
    if residual:
        try:
            base = make_residual_base(residual, env_id, env_kwargs)
            venv = ResidualVecEnv(venv, base, residual.get("scale", 0.3))
        except Exception:
            venv.close()
            raise
    return venv


def make_residual_base(
    residual: Mapping[str, Any], env_id: str, env_kwargs: Mapping[str, Any]
) -> Any:
    """The baseline policy under a residual agent (``residual: {base: lqr_ff, scale: 0.3}``)."""
    if not isinstance(residual, Mapping):
        raise ValueError(f"residual must be a mapping (base, scale), got {residual!r}")
    unknown = sorted(set(residual) - {"base", "scale"})
    if unknown:
        raise ValueError(f"unknown residual key {', '.join(unknown)}; valid: base, scale")
    env = gym.make(env_id, **dict(env_kwargs)).unwrapped
    return make_baseline(residual.get("base", "lqr_ff"), env)


def normalise(venv: VecEnv, normalize: Any, gamma: float, training: bool) -> VecEnv:
    """Wrap in ``VecNormalize`` as rl_zoo3's ``normalize`` key asks (bool or kwargs dict)."""
    if not normalize:
        return venv
    kwargs = {"norm_obs": True, "norm_reward": False}
    if isinstance(normalize, str):
        normalize = parse_value(normalize)
    if isinstance(normalize, Mapping):
        kwargs.update(normalize)
    if not training:
        kwargs["norm_reward"] = False
    try:
        return VecNormalize(venv, training=training, gamma=gamma, **kwargs)
    except TypeError as exc:
        raise ValueError(f"bad normalize {normalize!r}: {exc}") from None



def build_model(
    spec: RunSpec, params: dict[str, Any], venv: VecEnv, tb_dir: str | None
) -> BaseAlgorithm:
    algo_kwargs = algo_kwargs_from(params, venv.action_space.shape[0])
    cls = ALGOS[spec.algo]
    try:
        return cls(
            params.get("policy", "MlpPolicy"), venv, seed=spec.seed, device=spec.device,
            tensorboard_log=tb_dir, verbose=spec.verbose, **algo_kwargs,
        )  # fmt: skip
    except (TypeError, AssertionError) as exc:
        raise ValueError(f"bad hyperparameter for {spec.algo}: {exc}") from None


def _close(*envs: VecEnv | None) -> None:
    for env in envs:
        try:
            if env is not None:
                env.close()
        except (EOFError, BrokenPipeError, ConnectionResetError):
            pass  # Ctrl-C also reached the subprocess workers


def train(spec: RunSpec, after_eval: Sequence[BaseCallback] = ()) -> Path:
    """Run one training; return the run folder.

    Everything is built and checked (hyperparameters, envs, the model or the checkpoint to
    resume) before the run folder is claimed, so that a failed start leaves none behind.

    :param after_eval: callbacks run after every evaluation (none without one: ``eval_freq`` or
        ``eval_episodes`` 0); each one's ``parent`` is the :class:`PeakEvalCallback`
        (``last_mean_reward``, ``last_mean_peak_R``, ``num_timesteps``). One returning ``False``
        ends the training there (as SB3's ``StopTrainingOnNoModelImprovement`` does), and the run is
        saved as after a full budget.
    """
    if spec.algo == "apg":  # the learners of this project: analytic policy gradients
        from agents.learning.apg import train_apg

        return train_apg(spec)
    if spec.algo in LEARNERS:  # imitation of the MPC: behaviour cloning, DAgger
        from agents.learning.imitation import train_imitation

        return train_imitation(spec)
    torch.set_num_threads(max(spec.threads, 1))
    params = load_hyperparams(spec.algo, spec.env_id, spec.conf_file, spec.hyperparams)
    if spec.trained_agent:
        params = inherit_policy_stack(params, spec)
    n_timesteps = _positive_int(spec.n_timesteps or params.get("n_timesteps", 100_000),
                                "n_timesteps")  # fmt: skip
    n_envs = _positive_int(spec.n_envs or params.get("n_envs", 1), "n_envs")
    yml_env_kwargs = params.get("env_kwargs") or {}
    if not isinstance(yml_env_kwargs, Mapping):
        raise ValueError(f"env_kwargs must be a mapping, got {yml_env_kwargs!r}")
    check_env_id(spec.env_id)
    # a track's own arguments (TruckRollPreview-v0: the steering preview) are part of the run's
    track_kwargs = dict(gym.spec(spec.env_id).kwargs) if spec.env_id in TRACKS else {}
    env_kwargs = {**track_kwargs, **dict(yml_env_kwargs), **spec.env_kwargs}
    residual = params.get("residual")
    gamma = float(params.get("gamma", 0.99))
    venv: VecEnv | None = None
    eval_env: VecEnv | None = None
    try:
        venv = make_vec_env(
            spec.env_id, n_envs, spec.seed + TRAIN_SEED_OFFSET, env_kwargs, spec.vec_env, residual
        )
        venv = normalise(venv, params.get("normalize", False), gamma, training=True)
        if spec.eval_freq > 0 and spec.eval_episodes > 0:
            # the same wrapper chain as training (sync_envs_normalization walks both in step)
            eval_kind = "dummy" if spec.vec_env == "subproc" else spec.vec_env
            eval_seed = spec.seed + EVAL_SEED_OFFSET
            eval_env = make_vec_env(spec.env_id, 1, eval_seed, env_kwargs, eval_kind, residual)
            eval_env = normalise(eval_env, params.get("normalize", False), gamma, training=False)
        if spec.trained_agent:
            resumed = load_for_training(spec.trained_agent, spec.algo, venv, spec.device, None,
                                        seed=spec.seed, hyperparams=params,
                                        trusted=spec.trust_checkpoint)  # fmt: skip
            model = resumed.model
            print(resumed.summary())
        else:
            model = build_model(spec, params, venv, None)
        run = RunFolder.create(spec.log_folder, spec.algo, spec.env_id)
    except BaseException:
        _close(venv, eval_env)
        raise
    try:
        config = {
            "args": {k: v for k, v in vars(spec).items() if k != "hyperparams"},
            "hyperparams": params,
            "env_kwargs": env_kwargs,
            "n_timesteps": n_timesteps,
            "n_envs": n_envs,
            "command": " ".join(sys.argv),
            "versions": _versions(),
        }
        run.write_config(config)
        run.write_zoo_config(spec, params, env_kwargs, n_envs, n_timesteps)
        run.log_episodes(venv, spec.env_id)
        model.tensorboard_log = spec.tensorboard_log or str(run.tensorboard)
        callbacks: list[BaseCallback] = [RolloverMetrics()]
        if eval_env is not None:
            eval_seed = spec.seed + EVAL_SEED_OFFSET
            evaluation = PeakEvalCallback(
                eval_env,
                callback_on_new_best=SaveBest(run.best_model),
                callback_after_eval=CallbackList([Reseed(eval_env, eval_seed), *after_eval]),
                n_eval_episodes=spec.eval_episodes,
                eval_freq=max(spec.eval_freq // n_envs, 1),
                log_path=str(run.evaluation_log),
                best_model_save_path=None,  # SaveBest writes it, atomically
                deterministic=True,
                verbose=spec.verbose,
            )
            for callback in after_eval:  # SB3 sets the parent of the list, not of its members
                callback.parent = evaluation
            callbacks.append(evaluation)
        if spec.save_freq > 0:
            callbacks.append(SaveWithStats(spec.save_freq, run.checkpoint))
        warmup = params.get("actor_warmup_steps")
        if warmup:  # fine-tuning a trained policy: its critic learns first, the policy held
            callbacks.append(FreezeActor(_positive_int(warmup, "actor_warmup_steps")))
    except BaseException:
        _close(venv, eval_env)
        shutil.rmtree(run.path, ignore_errors=True)
        raise

    interrupted = False
    # SB3's bar, held here: an interrupt skips its close, and rich would redraw it below the
    # messages that follow
    progress = ProgressBarCallback() if progress_wanted(spec.progress, sys.stdout) else None
    try:
        with on_sigterm():
            model.learn(
                total_timesteps=n_timesteps,
                callback=CallbackList([*callbacks, *([progress] if progress else [])]),
                reset_num_timesteps=not spec.trained_agent,
                tb_log_name=TENSORBOARD,
            )
    except KeyboardInterrupt:
        interrupted = True
        if progress is not None and getattr(progress, "pbar", None) is not None:
            progress.pbar.close()
        print("\ninterrupted: saving the model", file=sys.stderr)
    with on_sigterm(signal.SIG_IGN):  # a second SIGTERM must not cut the save short
        final = save_final(run, model, spec.env_id, replay_buffer=True)
        run.write_zoo_stats(spec.env_id, model)
        print(f"saved {final} after {model.num_timesteps} steps")
    _close(venv, eval_env)
    if spec.final_evaluation and not interrupted:
        closing_comparison(run, spec.env_id, env_kwargs, spec.progress)
    return run.path


def inherit_policy_stack(params: dict[str, Any], spec: RunSpec) -> dict[str, Any]:
    """Fine-tuning (``-i``) the run of one of this project's learners (``apg``): its policy was
    trained on its own stack, so the residual (base and scale), the normalisation and the
    network's shape come from that run, and its env arguments under the new run's; the yml's
    would feed the network other inputs and mean another action. Other runs: ``params`` as given."""
    from agents.learning.run_folder import latest_save

    config = latest_save(spec.trained_agent).config
    if (config.get("args") or {}).get("algo") not in LEARNERS:
        return params
    saved = config.get("hyperparams") or {}
    inherited = {**params, "residual": saved.get("residual"),
                 "normalize": saved.get("normalize", False)}  # fmt: skip
    if "policy_kwargs" in saved:  # the network is the run's
        inherited["policy_kwargs"] = saved["policy_kwargs"]
    inherited["env_kwargs"] = {**dict(config.get("env_kwargs") or {}),
                               **dict(params.get("env_kwargs") or {})}  # fmt: skip
    return inherited
