"""A run folder and every file in it: the one place that knows their names.

A run folder ``logs/<algo>/<env_id>_<n>/`` (:class:`RunFolder`) holds

* ``config.yml``: everything that defines the run (enough to rerun it), in safe YAML;
* models ``X.zip``: the final one ``<env_id>.zip``, ``best_model.zip`` (the best evaluation during
  training) and ``checkpoints/step_<n>.zip`` (``--save-freq``); beside each, its normalisation
  statistics ``X_vecnormalize.npz`` and (off-policy algorithms, the final model and the newest
  checkpoint) its replay buffer ``X_replay_buffer.npz``, numbers only;
* ``evaluations.npz`` (SB3's evaluation log), ``tb/`` (TensorBoard), ``evaluation/`` (the closing
  comparison), ``sweep_trial.json`` (a sweep's trial);
* what rl_zoo3 reads: ``<env_id>/config.yml`` (the residual as its ``env_wrapper`` entry),
  ``<env_id>/args.yml``, ``<env_id>/vecnormalize.pkl`` (SB3's pickle, which our own tools never
  read) and ``0.monitor.csv`` (the batched env's training episodes, for ``plot_train``).

Every save goes to a temporary file renamed over the old one (:mod:`agents.learning.formats`). The
pickles older runs wrote (``X_vecnormalize.pkl``, ``X_replay_buffer.pkl``) and an rl_zoo3 run's
statistics are read only when the caller says it trusts them (``trusted=True``,
``--trust-checkpoint``), with a warning. :func:`resolve` finds the model to evaluate (best or
final), :func:`latest_save` the one to resume from (the newest readable save; a save cut short is
skipped with a warning naming it), both for our run folders and rl_zoo3's.

No other module names a file inside a run folder (a test checks it); this one imports none of
the modules that train, load or evaluate a policy.
"""

from __future__ import annotations

import json
import os
import pickle
import re
import warnings
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from agents.learning.formats import (
    TRUST_FLAG,
    NormalizationStats,
    check_readable,
    load_legacy_stats,
    load_replay_buffer,
    load_stats,
    model_timesteps,
    read_config,
    read_zoo_yaml,
    save_model_zip,
    save_npz,
    save_replay_buffer,
    save_stats,
    untrusted_pickle_error,
    warn_trusted_pickle,
    write_atomically,
    write_yaml,
)
from agents.learning.hyperparams import (
    env_wrapper_from_residual,
    normalises,
    residual_from_env_wrapper,
)
from truckroll_env import TRACKS

#: ``config.yml``: the run's settings; also the name of rl_zoo3's, in ``<env_id>/``
CONFIG = "config.yml"
#: rl_zoo3's command line, in ``<env_id>/``
ZOO_ARGS = "args.yml"
#: rl_zoo3's statistics (SB3's pickle), in ``<env_id>/``
ZOO_STATS = "vecnormalize.pkl"
#: the model of the best evaluation during training
BEST_MODEL = "best_model.zip"
#: SB3's evaluation log (a learner that evaluates itself writes it in that layout too)
EVALUATIONS = "evaluations.npz"
#: the periodic checkpoints' folder (``--save-freq``)
CHECKPOINTS = "checkpoints"
#: SB3's monitor file of the training episodes, which rl_zoo3's ``plot_train`` reads
MONITOR = "0.monitor.csv"
#: TensorBoard's folder, and the name SB3 gives its runs inside (``tb/tb_1``, ...)
TENSORBOARD = "tb"
#: the closing comparison's folder (``python -m agents.evaluation``'s outputs)
EVALUATION = "evaluation"
#: a sweep's record of which study and trial the run is, and how it ended
SWEEP_TRIAL = "sweep_trial.json"
VECNORM_SUFFIX = "_vecnormalize.npz"
LEGACY_VECNORM_SUFFIX = "_vecnormalize.pkl"
BUFFER_SUFFIX = "_replay_buffer.npz"
LEGACY_BUFFER_SUFFIX = "_replay_buffer.pkl"
#: which model of a run folder to load: its best evaluation's, or its final one
MODEL_CHOICES = ("best", "final")


def model_label(name: str) -> str:
    """A model file's name without its ``.zip``: ``best_model``, ``TruckRoll-v0``, ``step_<n>``."""
    return name.removesuffix(".zip")


def _beside(model_path: str | os.PathLike[str], suffix: str) -> Path:
    p = Path(model_path)
    return p.with_name(p.name.removesuffix(".zip") + suffix)


def vecnormalize_path(model_path: str | os.PathLike[str]) -> Path:
    """Where the statistics of ``X.zip`` live: ``X_vecnormalize.npz``."""
    return _beside(model_path, VECNORM_SUFFIX)


def legacy_vecnormalize_path(model_path: str | os.PathLike[str]) -> Path:
    """Where older runs kept the statistics of ``X.zip``: the pickle ``X_vecnormalize.pkl``."""
    return _beside(model_path, LEGACY_VECNORM_SUFFIX)


def replay_buffer_path(model_path: str | os.PathLike[str]) -> Path:
    """Where the replay buffer of ``X.zip`` lives (off-policy algorithms): ``X_replay_buffer.npz``."""
    return _beside(model_path, BUFFER_SUFFIX)


def legacy_replay_buffer_path(model_path: str | os.PathLike[str]) -> Path:
    """Where older runs kept the replay buffer of ``X.zip``: the pickle ``X_replay_buffer.pkl``."""
    return _beside(model_path, LEGACY_BUFFER_SUFFIX)



def find_stats(
    model_path: str | os.PathLike[str], trusted: bool = False
) -> NormalizationStats | None:
    """The statistics beside ``X.zip``: ``X_vecnormalize.npz``; else, trusted only, the old
    ``X_vecnormalize.pkl``; ``None`` when there are none.

    :raises ValueError: only a ``.pkl`` is there and the checkpoint is not trusted.
    """
    safe, legacy = vecnormalize_path(model_path), legacy_vecnormalize_path(model_path)
    if safe.is_file():
        return load_stats(safe)
    if legacy.is_file():
        if not trusted:
            raise untrusted_pickle_error(legacy, "normalisation statistics")
        return load_legacy_stats(legacy)
    return None




def find_replay_buffer(model: BaseAlgorithm, model_path: str | os.PathLike[str],
                       trusted: bool = False) -> tuple[Path | None, int]:  # fmt: skip
    """Load the replay buffer beside ``X.zip`` into ``model`` (off-policy): ``.npz``; else,
    trusted only, the old ``.pkl``. Return the file (``None`` if none) and the transitions held.

    :raises ValueError: only a ``.pkl`` is there and the checkpoint is not trusted.
    """
    if getattr(model, "replay_buffer", None) is None:
        return None, 0
    safe, legacy = replay_buffer_path(model_path), legacy_replay_buffer_path(model_path)
    if safe.is_file():
        return safe, load_replay_buffer(model.replay_buffer, safe)
    if legacy.is_file():
        if not trusted:
            raise untrusted_pickle_error(legacy, "replay buffer")
        warn_trusted_pickle(legacy)
        model.load_replay_buffer(legacy)
        return legacy, model.replay_buffer.size() * model.replay_buffer.n_envs
    return None, 0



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




def drop_replay_buffer(model_path: str | os.PathLike[str]) -> None:
    """Delete the replay buffer beside ``X.zip`` (an older checkpoint's: one buffer on disk)."""
    replay_buffer_path(model_path).unlink(missing_ok=True)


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




def zoo_settings(run: str | os.PathLike[str]) -> Path | None:
    """An rl_zoo3 run's settings folder ``<run>/<env_id>/`` (the one sub-folder with an
    ``args.yml``, as rl_zoo3 finds it), else ``None``."""
    found = sorted(Path(run).glob(f"*/{ZOO_ARGS}"))
    return found[0].parent if len(found) == 1 and (found[0].parent / CONFIG).is_file() else None


def config_from_zoo(settings: Path) -> dict[str, Any]:
    """An rl_zoo3 run's settings as our ``config.yml`` holds them: ``args`` (algo, env),
    ``hyperparams`` (its ``env_wrapper`` read back as ``residual``) and ``env_kwargs`` (the
    config's, then the command line's, as rl_zoo3's enjoy merges them)."""
    hyperparams = read_zoo_yaml(settings / CONFIG)
    args = read_zoo_yaml(settings / ZOO_ARGS)
    env_kwargs = hyperparams.pop("env_kwargs", None) or {}
    if not isinstance(env_kwargs, dict) or not isinstance(args.get("env_kwargs") or {}, dict):
        raise ValueError(f"{settings}: env_kwargs must be a mapping")
    env_kwargs = {**env_kwargs, **(args.get("env_kwargs") or {})}
    return {"args": {"algo": args.get("algo"), "env_id": args.get("env", settings.name)},
            "hyperparams": residual_from_env_wrapper(hyperparams), "env_kwargs": env_kwargs}  # fmt: skip



@dataclass(frozen=True)
class CheckpointFiles:
    """The files of one checkpoint."""

    model: Path
    vecnormalize: Path | None
    config: dict[str, Any]
    label: str



def _run_of(model: Path) -> Path:
    if (model.parent / CONFIG).exists() or zoo_settings(model.parent) is not None:
        return model.parent
    return model.parent.parent


def _zoo_config(settings: Path) -> dict[str, Any]:
    config = config_from_zoo(settings)
    env_id = config["args"]["env_id"]
    if env_id in TRACKS:  # a track's own arguments (the steering preview) are the run's too
        config["env_kwargs"] = {**gym.spec(env_id).kwargs, **config["env_kwargs"]}
    return config


def _files(model: Path, run: Path) -> CheckpointFiles:
    if not zipfile.is_zipfile(model):
        raise ValueError(f"checkpoint {str(model)!r} is not a readable SB3 model (corrupt zip)")
    config_path = run / CONFIG
    settings = None if config_path.is_file() else zoo_settings(run)
    if settings is not None:  # an rl_zoo3 run: its statistics are a pickle in <run>/<env_id>/
        zoo_stats = settings / ZOO_STATS
        label = f"{run.parent.name}/{run.name}/{model.stem}" if model.parent == run else str(model)
        return CheckpointFiles(model, zoo_stats if zoo_stats.is_file() else None,
                               _zoo_config(settings), label)  # fmt: skip
    config = read_config(config_path) if config_path.is_file() else {}
    stats = next((p for p in (vecnormalize_path(model), legacy_vecnormalize_path(model))
                  if p.is_file()), None)  # fmt: skip
    # the algorithm's folder too: runs of two algorithms share their numbering (ppo/..._1, sac/..._1)
    label = f"{run.parent.name}/{run.name}/{model.stem}" if model.parent == run else str(model)
    return CheckpointFiles(model, stats, config, label)


#: which model of a run folder to load: its best evaluation's, or its final one
MODEL_CHOICES = ("best", "final")


def resolve(path: str | os.PathLike[str], model: str = "best") -> CheckpointFiles:
    """Find the model to evaluate, its statistics and its run's config for a folder or a
    ``.zip``. In a run folder, ``model="best"`` takes ``best_model.zip`` (the best evaluation
    during training), else the first model; ``model="final"`` the model saved at the end of the
    training, ``<env_id>.zip``. A ``.zip`` is taken as it is.

    :raises ValueError: a missing path or model, an unknown ``model``.
    """
    if model not in MODEL_CHOICES:
        raise ValueError(f"unknown model {model!r}; valid: {', '.join(MODEL_CHOICES)}")
    p = Path(path)
    if not p.exists():
        raise ValueError(f"checkpoint {str(p)!r} not found")
    if p.is_dir():
        candidates = [p / BEST_MODEL, *sorted(p.glob("*.zip"))]
        settings = None if (p / CONFIG).is_file() else zoo_settings(p)
        if model == "final":
            env_id = (settings.name if settings is not None else
                      ((read_config(p / CONFIG) if (p / CONFIG).is_file() else {})
                       .get("args") or {}).get("env_id"))  # fmt: skip
            final = p / f"{env_id}.zip"
            if not env_id or not final.is_file():
                raise ValueError(f"checkpoint folder {str(p)!r} holds no final model "
                                 f"({env_id or '<env id>'}.zip): the run did not end")  # fmt: skip
            return _files(final, p)
        if settings is not None:  # rl_zoo3 saves the statistics of its final model only
            candidates.insert(0, p / f"{settings.name}.zip")
        model = next((c for c in candidates if c.is_file()), None)
        if model is None:
            raise ValueError(f"checkpoint folder {str(p)!r} holds no model (.zip)")
        return _files(model, p)
    if p.suffix != ".zip":
        raise ValueError(f"checkpoint {str(p)!r} is not a model file (.zip) or a run folder")
    return _files(p, _run_of(p))


def latest_save(path: str | os.PathLike[str]) -> CheckpointFiles:
    """What to resume from: a ``.zip`` as given; in a run folder its latest save, the final
    model or the newest checkpoint (the largest ``num_timesteps`` in their JSON; on a tie the
    final model), and ``best_model.zip`` only when there is neither."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"checkpoint {str(p)!r} not found")
    if not p.is_dir():
        return resolve(p)
    saves = [m for m in sorted(p.glob("*.zip")) if m.name != BEST_MODEL]
    saves += sorted((p / CHECKPOINTS).glob("*.zip"))
    steps: dict[Path, int] = {}
    unreadable: list[str] = []
    for save in saves:
        try:
            check_readable(save)
            steps[save] = model_timesteps(save)
        except ValueError as exc:  # a save cut short (a kill while writing, an older version)
            unreadable.append(str(exc))
    if unreadable:
        fallback = "the newest readable save" if steps else BEST_MODEL
        warnings.warn(f"{'; '.join(unreadable)}: skipped, resuming from {fallback}",
                      UserWarning, stacklevel=2)  # fmt: skip
    if not steps:
        return resolve(p)  # best_model.zip, or a clear error
    newest = max(steps, key=lambda m: (steps[m], m.parent == p))
    return _files(newest, p)



def stats_for(files: CheckpointFiles, trusted: bool) -> NormalizationStats | None:
    """The statistics of a resolved checkpoint: rl_zoo3's pickle (trusted only), else those beside
    its model (:func:`find_stats`).

    :raises ValueError: an untrusted pickle, or a run that normalised without its statistics.
    """
    if files.vecnormalize is not None and files.vecnormalize.name == ZOO_STATS:
        if not trusted:  # rl_zoo3 pickles its statistics: no safe copy exists
            raise ValueError(
                f"checkpoint {files.label} is an rl_zoo3 run: its normalisation statistics "
                f"{files.vecnormalize} are a pickle, which can run arbitrary code when loaded; "
                f"pass {TRUST_FLAG} (trusted=True in the API) only if you trust its source"
            )
        return load_legacy_stats(files.vecnormalize)
    stats = find_stats(files.model, trusted)
    if stats is None and normalises(files.config):
        raise ValueError(
            f"checkpoint {files.label} was trained with normalised observations but its "
            f"statistics {vecnormalize_path(files.model).name} are missing"
        )
    return stats


class RunFolder:
    """One run folder: where each of its files lies, and how they are written.

    :param path: the run folder (``logs/<algo>/<env_id>_<n>``).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    @classmethod
    def create(cls, log_folder: str | os.PathLike[str], algo: str, env_id: str) -> RunFolder:
        """A new run folder, claimed under ``log_folder`` (:func:`next_run_folder`)."""
        return cls(next_run_folder(log_folder, algo, env_id))

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    # ---- where each file lies -----------------------------------------------------------------

    @property
    def config_path(self) -> Path:
        """``config.yml``: the run's settings."""
        return self.path / CONFIG

    @property
    def best_model(self) -> Path:
        """The model of the best evaluation during training."""
        return self.path / BEST_MODEL

    def final_model(self, env_id: str) -> Path:
        """The model saved at the end of training, ``<env_id>.zip``."""
        return self.path / f"{env_id}.zip"

    def checkpoint(self, step: int) -> Path:
        """The periodic checkpoint after ``step`` steps, ``checkpoints/step_<n>.zip``."""
        return self.path / CHECKPOINTS / f"step_{step}.zip"

    @property
    def evaluation_log(self) -> Path:
        """The folder SB3's ``EvalCallback`` writes its ``evaluations.npz`` to: the run's."""
        return self.path

    @property
    def tensorboard(self) -> Path:
        """TensorBoard's folder (its runs inside are named :data:`TENSORBOARD` too)."""
        return self.path / TENSORBOARD

    @property
    def evaluation(self) -> Path:
        """The closing comparison's outputs."""
        return self.path / EVALUATION

    def zoo_folder(self, env_id: str) -> Path:
        """Where rl_zoo3 keeps a run's settings and statistics: ``<run>/<env_id>/``."""
        return self.path / env_id

    # ---- reading ------------------------------------------------------------------------------

    def has_config(self) -> bool:
        """Whether this is a run folder of ours on this machine (its ``config.yml`` is here)."""
        return self.config_path.is_file()

    def read_config(self) -> dict[str, Any]:
        """``config.yml`` (safe YAML, :func:`agents.learning.formats.read_config`)."""
        return read_config(self.config_path)

    def resolve(self, model: str = "best") -> CheckpointFiles:
        """The model to evaluate and its files (:func:`resolve`)."""
        return resolve(self.path, model)

    def latest_save(self) -> CheckpointFiles:
        """The save to resume from (:func:`latest_save`)."""
        return latest_save(self.path)

    # ---- writing ------------------------------------------------------------------------------

    def write_config(self, config: Mapping[str, Any]) -> None:
        """``config.yml``, in safe YAML and its keys in their order."""
        write_yaml(self.config_path, config, sort_keys=False)

    def write_zoo_config(
        self,
        spec: Any,
        params: Mapping[str, Any],
        env_kwargs: Mapping[str, Any],
        n_envs: int,
        n_timesteps: int,
    ) -> None:
        """The files rl_zoo3's ``enjoy`` (and ``record_video``) read, in safe YAML: ``config.yml``
        (the hyperparameters, the residual as its ``env_wrapper`` entry, the full env arguments)
        and ``args.yml`` (the command line as rl_zoo3's ``train`` would have stored it).

        :param spec: the run's :class:`agents.learning.training.RunSpec`.
        :param params: its resolved hyperparameters; ``env_kwargs`` its env arguments.
        """
        folder = self.zoo_folder(spec.env_id)
        folder.mkdir(exist_ok=True)
        hyperparams = env_wrapper_from_residual(params)
        hyperparams.update(env_kwargs=dict(env_kwargs), n_envs=n_envs, n_timesteps=n_timesteps)
        args = {"algo": spec.algo, "env": spec.env_id, "env_kwargs": dict(env_kwargs),
                "seed": spec.seed, "n_timesteps": n_timesteps, "log_folder": spec.log_folder,
                "conf_file": spec.conf_file, "gym_packages": ["truckroll_env"],
                "trained_agent": spec.trained_agent or "", "device": spec.device}  # fmt: skip
        for name, content in ((CONFIG, hyperparams), (ZOO_ARGS, args)):
            write_yaml(folder / name, dict(sorted(content.items())))

    def log_episodes(self, venv: VecEnv, env_id: str) -> None:
        """Log every finished training episode to ``<run>/0.monitor.csv`` (SB3's monitor format,
        which rl_zoo3's ``plot_train`` reads), where the stack's episode statistics come from
        one ``VecMonitor`` (the batched env); per-env ``Monitor`` stacks keep no file."""
        from stable_baselines3.common.monitor import ResultsWriter

        layer: Any = venv
        while layer is not None and not isinstance(layer, VecMonitor):
            layer = getattr(layer, "venv", None)
        if layer is not None and layer.results_writer is None:
            layer.results_writer = ResultsWriter(
                str(self.path / MONITOR), header={"t_start": layer.t_start, "env_id": env_id}
            )

    def write_zoo_stats(self, env_id: str, model: BaseAlgorithm) -> None:
        """The final model's statistics where rl_zoo3 looks, as SB3 pickles them
        (``<run>/<env_id>/vecnormalize.pkl``; our own tools read the ``.npz`` beside the
        model)."""
        venv = model.get_vec_normalize_env()
        if venv is not None:
            self.zoo_folder(env_id).mkdir(exist_ok=True)
            write_atomically(self.zoo_folder(env_id) / ZOO_STATS,
                             lambda f: pickle.dump(venv, f))  # as VecNormalize.save writes it

    def write_evaluations(self, **arrays: Any) -> None:
        """``evaluations.npz`` (SB3's evaluation log: ``timesteps``, ``results``, ...), for a
        learner that evaluates itself; numbers only, written atomically."""
        save_npz(self.path / EVALUATIONS, arrays)

    def write_sweep_trial(self, record: Mapping[str, Any]) -> None:
        """``sweep_trial.json``: which study and trial the run is, and how it ended."""
        text = json.dumps(dict(record), indent=2) + "\n"
        write_atomically(self.path / SWEEP_TRIAL, lambda f: f.write(text.encode()))
