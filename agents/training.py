"""Stable-Baselines3 training of valve-current policies, in rl_zoo3's conventions.

``train.py`` is the command line; this module does the work: hyperparameters from
``hyperparams/<algo>.yml`` (env-id keys and ``default``), the env stack (batched, dummy or
subprocess vec env, optional residual on a baseline, ``VecNormalize``), the run folder
``logs/<algo>/TruckRoll-v0_<n>/``, callbacks (evaluation, checkpoints, rollover metrics in
TensorBoard) and a clean save on Ctrl-C or SIGTERM.

Every saved model ``X.zip`` has its normalisation statistics beside it as ``X_vecnormalize.npz``
(numbers only), the final model and the newest checkpoint their replay buffer as
``X_replay_buffer.npz``, and the run folder's ``config.yml`` holds all that is needed to rebuild
the env and rerun. The sub-folder ``TruckRoll-v0/`` holds what rl_zoo3's ``enjoy`` and
``record_video`` read: ``config.yml`` (the residual as its ``env_wrapper`` entry), ``args.yml``
(with the env arguments) and the final model's statistics as SB3 pickles them
(``vecnormalize.pkl``, which our own tools never read); ``0.monitor.csv`` logs the training
episodes of the batched env (SB3's monitor format, for rl_zoo3's ``plot_train``). Everything that can fail (hyperparameters, env arguments, the model to resume)
is checked before the run folder is made: a start that fails leaves no folder behind.
"""

from __future__ import annotations

import os
import pickle
import re
import shutil
import signal
import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    EvalCallback,
    ProgressBarCallback,
)
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecMonitor,
    VecNormalize,
)

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.baselines import make_baseline
from agents.checkpoint import load_for_training, plant_kwargs
from agents.evaluate import QUICK_BASELINES, evaluate_paths, progress_wanted
from agents.residual import ResidualVecEnv
from agents.runs import (  # noqa: F401  (re-exported: the training API names them)
    ALGOS,
    BUFFER_SUFFIX,
    RUN_KEYS,
    VECNORM_SUFFIX,
    algo_kwargs_from,
    env_wrapper_from_residual,
    parse_key_values,
    parse_value,
    policy_kwargs_from,
    replay_buffer_path,
    residual_from_env_wrapper,
    save_replay_buffer,
    save_model_zip,
    save_stats,
    vecnormalize_path,
    write_atomically,
)
from truckroll_env import TRACKS

VEC_ENVS = ("dummy", "subproc", "batched")
HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
TRAIN_SEED_OFFSET = 0  # training envs: seed + i; evaluation envs during training: + 5_000
EVAL_SEED_OFFSET = 5_000  # < 10_000: never the evaluation suite's seeds
_policy_kwargs = policy_kwargs_from  # the old private name


def load_hyperparams(
    algo: str,
    env_id: str,
    conf_file: str | os.PathLike[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id``: the file's ``env_id`` block, else
    ``default``, then ``overrides`` (from ``--hyperparams``). The residual wrapper of an
    ``env_wrapper`` entry comes back as ``residual: {base, scale}``
    (:func:`agents.runs.residual_from_env_wrapper`)."""
    path = Path(conf_file) if conf_file else HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise ValueError(f"hyperparameter file {str(path)!r} not found")
    try:
        table = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    if not isinstance(table, dict):
        raise ValueError(f"{path} must hold a mapping of env ids to blocks")
    if env_id in table:
        block = table[env_id]
    elif "default" in table:
        block = table["default"]
    else:
        raise ValueError(f"{path} has neither a {env_id!r} nor a 'default' block")
    if not isinstance(block, dict):
        raise ValueError(f"{path}: the hyperparameter block must be a mapping, got {block!r}")
    block, overrides = dict(block), dict(overrides or {})
    if "residual" in overrides or "env_wrapper" in overrides:  # an override replaces either form
        block.pop("residual", None)
        block.pop("env_wrapper", None)
    # rl_zoo3's env_wrapper as our residual stack
    return residual_from_env_wrapper({**block, **overrides})


def _positive_int(value: Any, name: str) -> int:
    """An integer >= 1; a whole float too (rl_zoo3's ymls write ``n_timesteps: !!float 1e6``)."""
    whole = isinstance(value, (float, np.floating)) and float(value).is_integer()
    if isinstance(value, bool) or not (isinstance(value, (int, np.integer)) or whole) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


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
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {', '.join(ALGOS)}")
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


def next_run_folder(log_folder: str | os.PathLike[str], algo: str, env_id: str) -> Path:
    """Claim ``<log_folder>/<algo>/<env_id>_<n>``, n one more than the largest existing one.

    The claim is the ``mkdir`` itself: a run started at the same moment that takes the number
    first makes this one try the next, so two runs never share a folder.
    """
    base = Path(log_folder) / algo
    base.mkdir(parents=True, exist_ok=True)
    pattern = re.compile(rf"^{re.escape(env_id)}_(\d+)$")
    taken = [int(m.group(1)) for p in base.iterdir() if (m := pattern.match(p.name))]
    number = max(taken, default=0) + 1
    while True:
        run = base / f"{env_id}_{number}"
        try:
            run.mkdir()
        except FileExistsError:
            number += 1
            continue
        return run


def check_env_id(env_id: str) -> None:
    """A registered Gymnasium id, else a ValueError."""
    try:
        gym.spec(env_id)
    except gym.error.Error as exc:
        raise ValueError(f"unknown env id {env_id!r} (--env): {exc}") from None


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
        if env_id not in TRACKS:
            raise ValueError(
                f"--vec-env batched needs a TruckRoll track ({', '.join(TRACKS)}), got {env_id!r}"
            )
        from truckroll_env.sb3 import TruckRollSB3VecEnv

        max_steps = gym.spec(env_id).max_episode_steps
        venv: VecEnv = TruckRollSB3VecEnv(n_envs, max_episode_steps=max_steps, **env_kwargs)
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


def save_model(model: BaseAlgorithm, path: Path, replay_buffer: bool = False) -> None:
    """Save ``path`` (a ``.zip``) and, where the env is normalised, its statistics beside it
    (``X_vecnormalize.npz``); with ``replay_buffer``, an off-policy algorithm's buffer too
    (``X_replay_buffer.npz``, to resume from it)."""
    save_model_zip(model, path)
    venv = model.get_vec_normalize_env()
    if venv is not None:
        save_stats(venv, vecnormalize_path(path))
    if replay_buffer and getattr(model, "replay_buffer", None) is not None:
        save_replay_buffer(model.replay_buffer, replay_buffer_path(path))


class SaveWithStats(BaseCallback):
    """Checkpoints every ``save_freq`` steps as ``checkpoints/step_<n>.zip`` (+ statistics, and
    the replay buffer of the newest checkpoint only: one buffer on disk, not one per save)."""

    def __init__(self, save_freq: int, folder: Path) -> None:
        super().__init__()
        self.save_freq, self.folder = save_freq, folder
        self.last: Path | None = None

    def _on_step(self) -> bool:
        if (
            self.save_freq > 0
            and self.n_calls % max(self.save_freq // self.training_env.num_envs, 1) == 0
        ):
            self.folder.mkdir(parents=True, exist_ok=True)
            path = self.folder / f"step_{self.num_timesteps}.zip"
            save_model(self.model, path, replay_buffer=True)
            if self.last is not None and self.last != path:
                replay_buffer_path(self.last).unlink(missing_ok=True)
            self.last = path
        return True


class SaveBest(BaseCallback):
    """On a new best evaluation, save ``best_model.zip`` and its statistics beside it, each
    atomically (SB3's own ``best_model_save_path`` writes the zip in place)."""

    def __init__(self, run: Path) -> None:
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        save_model(self.model, self.run / "best_model.zip")
        return True


class Reseed(BaseCallback):
    """After each evaluation, reseed the evaluation env: every evaluation sees the same episodes."""

    def __init__(self, eval_env: VecEnv, seed: int) -> None:
        super().__init__()
        self.eval_env, self.seed = eval_env, seed

    def _on_step(self) -> bool:
        self.eval_env.seed(self.seed)
        return True


class PeakEvalCallback(EvalCallback):
    """SB3's ``EvalCallback`` that also keeps the evaluation episodes' peak ``max|R|``.

    After each evaluation, :attr:`last_mean_peak_R` is the mean peak over its episodes (NaN
    until the first evaluation, or when the env reports no ``episode_peak_R``): what the callbacks
    run after an evaluation (their ``parent``) read, e.g. a sweep's pruning.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._peaks: list[float] = []

    @property
    def last_mean_peak_R(self) -> float:
        return float(np.mean(self._peaks)) if self._peaks else float("nan")

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        if locals_["done"] and "episode_peak_R" in locals_["info"]:
            self._peaks.append(float(locals_["info"]["episode_peak_R"]))

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self._peaks = []  # this evaluation's episodes only
        return super()._on_step()


class RolloverMetrics(BaseCallback):
    """TensorBoard scalars of rollover risk: episode peak ``max|R|`` and the rollover rate."""

    def __init__(self, window: int = 100) -> None:
        super().__init__()
        self.window = window
        self.peaks: list[float] = []
        self.rollovers: list[bool] = []

    def _on_training_start(self) -> None:
        from stable_baselines3.common.logger import TensorBoardOutputFormat

        for fmt in self.logger.output_formats:
            if isinstance(fmt, TensorBoardOutputFormat):
                from torch.utils.tensorboard.summary import custom_scalars

                layout = {"rollover": {
                    "episode peak |R|": ["Multiline", ["rollover/episode_peak_R"]],
                    "rollover rate": ["Multiline", ["rollover/rate"]],
                }}  # fmt: skip
                fmt.writer.file_writer.add_summary(custom_scalars(layout))

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done and "episode_peak_R" in info:
                self.peaks.append(float(info["episode_peak_R"]))
                self.rollovers.append(bool(info.get("rollover", info.get("lift_off", False))))
        if self.peaks:
            self.peaks, self.rollovers = self.peaks[-self.window :], self.rollovers[-self.window :]
            self.logger.record("rollover/episode_peak_R", float(np.mean(self.peaks)))
            self.logger.record("rollover/rate", float(np.mean(self.rollovers)))
        return True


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


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextmanager
def on_sigterm(action: Any = _raise_interrupt) -> Iterator[None]:
    """While inside, SIGTERM (what ``timeout``, schedulers and cluster managers send) does
    ``action``: by default it raises ``KeyboardInterrupt`` as Ctrl-C does, so that the run saves
    and exits cleanly; ``signal.SIG_IGN`` ignores it (while saving)."""
    try:
        previous = signal.signal(signal.SIGTERM, action)
    except ValueError:  # not the main thread: signals cannot be handled here
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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
    torch.set_num_threads(max(spec.threads, 1))
    params = load_hyperparams(spec.algo, spec.env_id, spec.conf_file, spec.hyperparams)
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
        run = next_run_folder(spec.log_folder, spec.algo, spec.env_id)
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
        with open(run / "config.yml", "w") as f:
            yaml.safe_dump(_plain(config), f, sort_keys=False)
        write_zoo_config(run, spec, params, env_kwargs, n_envs, n_timesteps)
        log_episodes(venv, run, spec.env_id)
        model.tensorboard_log = spec.tensorboard_log or str(run / "tb")
        callbacks: list[BaseCallback] = [RolloverMetrics()]
        if eval_env is not None:
            eval_seed = spec.seed + EVAL_SEED_OFFSET
            evaluation = PeakEvalCallback(
                eval_env,
                callback_on_new_best=SaveBest(run),
                callback_after_eval=CallbackList([Reseed(eval_env, eval_seed), *after_eval]),
                n_eval_episodes=spec.eval_episodes,
                eval_freq=max(spec.eval_freq // n_envs, 1),
                log_path=str(run),
                best_model_save_path=None,  # SaveBest writes it, atomically
                deterministic=True,
                verbose=spec.verbose,
            )
            for callback in after_eval:  # SB3 sets the parent of the list, not of its members
                callback.parent = evaluation
            callbacks.append(evaluation)
        if spec.save_freq > 0:
            callbacks.append(SaveWithStats(spec.save_freq, run / "checkpoints"))
    except BaseException:
        _close(venv, eval_env)
        shutil.rmtree(run, ignore_errors=True)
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
                tb_log_name="tb",
            )
    except KeyboardInterrupt:
        interrupted = True
        if progress is not None and getattr(progress, "pbar", None) is not None:
            progress.pbar.close()
        print("\ninterrupted: saving the model", file=sys.stderr)
    with on_sigterm(signal.SIG_IGN):  # a second SIGTERM must not cut the save short
        final = run / f"{spec.env_id}.zip"
        save_model(model, final, replay_buffer=True)
        write_zoo_stats(run, spec.env_id, model)
        print(f"saved {final} after {model.num_timesteps} steps")
        if not (run / "best_model.zip").exists():  # no evaluation ran: the final is the best
            save_model(model, run / "best_model.zip")
    _close(venv, eval_env)
    if spec.final_evaluation and not interrupted:
        # every baseline but the MPCs (minutes of QPs): `python -m agents.evaluate RUN` adds them
        evaluate_paths([str(run)], out=run / "evaluation", plot_cases=["dlc_80"],
                       baselines=QUICK_BASELINES, env_kwargs=plant_kwargs(env_kwargs),
                       progress=progress_wanted(spec.progress, sys.stderr))  # fmt: skip
    return run


def zoo_folder(run: Path, env_id: str) -> Path:
    """Where rl_zoo3 keeps a run's settings and statistics: ``<run>/<env_id>/``."""
    return run / env_id


def write_zoo_config(
    run: Path,
    spec: RunSpec,
    params: Mapping[str, Any],
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    n_timesteps: int,
) -> None:
    """The files rl_zoo3's ``enjoy`` (and ``record_video``) read, in safe YAML: ``config.yml``
    (the hyperparameters, the residual as its ``env_wrapper`` entry, the full env arguments) and
    ``args.yml`` (the command line as rl_zoo3's ``train`` would have stored it)."""
    folder = zoo_folder(run, spec.env_id)
    folder.mkdir(exist_ok=True)
    hyperparams = env_wrapper_from_residual(params)
    hyperparams.update(env_kwargs=dict(env_kwargs), n_envs=n_envs, n_timesteps=n_timesteps)
    args = {"algo": spec.algo, "env": spec.env_id, "env_kwargs": dict(env_kwargs),
            "seed": spec.seed, "n_timesteps": n_timesteps, "log_folder": spec.log_folder,
            "conf_file": spec.conf_file, "gym_packages": ["truckroll_env"],
            "trained_agent": spec.trained_agent or "", "device": spec.device}  # fmt: skip
    for name, content in (("config.yml", hyperparams), ("args.yml", args)):
        with open(folder / name, "w") as f:
            yaml.safe_dump(_plain(dict(sorted(content.items()))), f)


def log_episodes(venv: VecEnv, run: Path, env_id: str) -> None:
    """Log every finished training episode to ``<run>/0.monitor.csv`` (SB3's monitor format,
    which rl_zoo3's ``plot_train`` reads), where the stack's episode statistics come from one
    ``VecMonitor`` (the batched env); per-env ``Monitor`` stacks keep no file."""
    from stable_baselines3.common.monitor import ResultsWriter

    layer: Any = venv
    while layer is not None and not isinstance(layer, VecMonitor):
        layer = getattr(layer, "venv", None)
    if layer is not None and layer.results_writer is None:
        layer.results_writer = ResultsWriter(
            str(run / "0.monitor.csv"), header={"t_start": layer.t_start, "env_id": env_id}
        )


def write_zoo_stats(run: Path, env_id: str, model: BaseAlgorithm) -> None:
    """The final model's statistics where rl_zoo3 looks, as SB3 pickles them
    (``<run>/<env_id>/vecnormalize.pkl``; our own tools read the ``.npz`` beside the model)."""
    venv = model.get_vec_normalize_env()
    if venv is not None:
        zoo_folder(run, env_id).mkdir(exist_ok=True)
        write_atomically(zoo_folder(run, env_id) / "vecnormalize.pkl",
                         lambda f: pickle.dump(venv, f))  # as VecNormalize.save writes it


def _versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    return {
        "truckroll": truckroll_env.__version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def _plain(value: Any) -> Any:
    """YAML-safe copy (tuples to lists, numpy scalars to Python, paths to strings)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, str):
        return str(value)  # str subclasses (torch's version) are not YAML-safe
    if isinstance(value, (int, float, bool)) or value is None:
        return value
    return repr(value)
