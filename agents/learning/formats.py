"""The safe formats of a run's files: what is written atomically, and what is read without running code.

* :func:`write_atomically`: every save goes to a temporary file beside its target and is renamed
  over it, so a kill never leaves half a file (models, statistics, buffers, YAML);
* normalisation statistics and replay buffers as ``.npz`` of numbers only, read with
  ``np.load(allow_pickle=False)`` (:func:`save_stats`, :func:`load_stats`,
  :func:`save_replay_buffer`, :func:`load_replay_buffer`); the pickles of older runs are read
  only when the caller trusts them (:func:`load_legacy_stats`, with a warning);
* YAML through the safe loader (:func:`read_config`, :func:`write_yaml`), and rl_zoo3's YAML with
  its two Python tags built as plain values (:func:`read_zoo_yaml`);
* an SB3 model zip's ``data`` as JSON only, and its members' CRCs (:func:`read_model_data`,
  :func:`check_readable`).

Every function here takes the path it reads or writes: which file is where in a run folder is
:mod:`agents.learning.run_folder`'s to say.
"""

from __future__ import annotations

import json
import os
import pickle
import warnings
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

TRUST_FLAG = "--trust-checkpoint"

_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def warn_trusted_pickle(path: Path) -> None:
    """Say, every time, that a pickle is about to be read and why that is dangerous."""
    warnings.warn(
        f"reading the pickle {path} because the checkpoint is trusted ({TRUST_FLAG}): a pickle "
        "can run arbitrary code when loaded, so only do this for files from a source you trust",
        UserWarning,
        stacklevel=3,
    )


def untrusted_pickle_error(path: Path, what: str) -> ValueError:
    """The refusal to unpickle ``path`` without the opt-in."""
    return ValueError(
        f"{path} holds the {what} as a pickle, which can run arbitrary code when loaded; it is "
        f"not read by default. Pass {TRUST_FLAG} (trusted=True in the API) only if you trust "
        "its source, or re-save it with this version (numbers only, no pickle)"
    )


def _load_npz(path: Path, what: str) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]) for k in data.files}
    except (ValueError, OSError, EOFError) as exc:  # object arrays need pickle: refused too
        raise ValueError(f"cannot read the {what} {str(path)!r}: {exc}") from None


def write_atomically(path: str | os.PathLike[str], write: Callable[[BinaryIO], Any]) -> None:
    """Write ``path`` through ``write(file)`` into a temporary file beside it, then rename it over
    ``path``: a save interrupted midway (Ctrl-C, a kill, a full disk) leaves the old file whole,
    and a reader never sees half a file. The temporary name (``.X.zip.<pid>.tmp``) matches no
    pattern a reader looks for."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save_model_zip(model: BaseAlgorithm, path: str | os.PathLike[str]) -> None:
    """``model.save`` to ``path`` (a ``.zip``), atomically (:func:`write_atomically`)."""
    write_atomically(path, model.save)


def save_npz(path: Path, arrays: Mapping[str, Any]) -> None:
    """Write ``path`` atomically: a save interrupted midway leaves the old file whole."""
    write_atomically(path, lambda f: np.savez(f, **arrays))


@dataclass(frozen=True)
class NormalizationStats:
    """``VecNormalize``'s running statistics and settings, as plain numbers.

    :param obs_mean: running mean of the observations (observation units).
    :param obs_var: their running variance (observation units squared).
    :param obs_count: the (pseudo-)count of observations behind them.
    :param ret_mean: running mean of the discounted return (reward units).
    :param ret_var: its running variance.
    :param ret_count: its count.
    :param clip_obs: normalised observations are clipped to ``[-clip_obs, clip_obs]``.
    :param clip_reward: normalised rewards are clipped to ``[-clip_reward, clip_reward]``.
    :param epsilon: added to the variance before the square root.
    :param gamma: discount of the return statistics.
    :param norm_obs: whether observations are normalised.
    :param norm_reward: whether rewards are normalised (training only).
    """

    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float
    ret_mean: np.ndarray
    ret_var: np.ndarray
    ret_count: float
    clip_obs: float
    clip_reward: float
    epsilon: float
    gamma: float
    norm_obs: bool
    norm_reward: bool

    @classmethod
    def from_vecnormalize(cls, venv: VecNormalize) -> NormalizationStats:
        if not isinstance(venv.obs_rms, RunningMeanStd):
            raise ValueError("only Box observations are supported (obs_rms is a dict)")
        return cls(
            obs_mean=np.asarray(venv.obs_rms.mean, np.float64),
            obs_var=np.asarray(venv.obs_rms.var, np.float64),
            obs_count=float(venv.obs_rms.count),
            ret_mean=np.asarray(venv.ret_rms.mean, np.float64),
            ret_var=np.asarray(venv.ret_rms.var, np.float64),
            ret_count=float(venv.ret_rms.count),
            clip_obs=float(venv.clip_obs),
            clip_reward=float(venv.clip_reward),
            epsilon=float(venv.epsilon),
            gamma=float(venv.gamma),
            norm_obs=bool(venv.norm_obs),
            norm_reward=bool(venv.norm_reward),
        )

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """As ``VecNormalize.normalize_obs``: ``clip((obs - mean) / sqrt(var + eps))``, float32."""
        if not self.norm_obs:
            return np.asarray(obs)
        scaled = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)

    def apply(self, venv: VecNormalize) -> None:
        """Put these statistics and settings into ``venv`` (as ``VecNormalize.load`` would)."""
        if (
            not isinstance(venv.obs_rms, RunningMeanStd)
            or venv.obs_rms.mean.shape != self.obs_mean.shape
        ):
            shape = getattr(venv.obs_rms, "mean", np.zeros(0)).shape
            raise ValueError(
                f"the statistics are of observations of shape {self.obs_mean.shape}, the env's "
                f"are {shape}"
            )
        venv.obs_rms = _rms(self.obs_mean, self.obs_var, self.obs_count)
        venv.ret_rms = _rms(self.ret_mean, self.ret_var, self.ret_count)
        venv.clip_obs, venv.clip_reward = self.clip_obs, self.clip_reward
        venv.epsilon, venv.gamma = self.epsilon, self.gamma
        venv.norm_obs, venv.norm_reward = self.norm_obs, self.norm_reward


def _rms(mean: np.ndarray, var: np.ndarray, count: float) -> RunningMeanStd:
    rms = RunningMeanStd(shape=mean.shape)
    rms.mean, rms.var, rms.count = mean.copy(), var.copy(), count
    return rms


def save_stats(venv: VecNormalize, path: str | os.PathLike[str]) -> None:
    """Write ``venv``'s statistics to ``path`` (``X_vecnormalize.npz``), numbers only."""
    s = NormalizationStats.from_vecnormalize(venv)
    save_npz(Path(path), {
        "obs_rms_mean": s.obs_mean, "obs_rms_var": s.obs_var, "obs_rms_count": s.obs_count,
        "ret_rms_mean": s.ret_mean, "ret_rms_var": s.ret_var, "ret_rms_count": s.ret_count,
        "clip_obs": s.clip_obs, "clip_reward": s.clip_reward, "epsilon": s.epsilon,
        "gamma": s.gamma, "norm_obs": s.norm_obs, "norm_reward": s.norm_reward,
    })  # fmt: skip


def _scalar(data: Mapping[str, np.ndarray], key: str, path: Path, low: float, high: float) -> float:
    value = data[key]
    if value.shape != () or not np.issubdtype(value.dtype, np.number):
        raise ValueError(f"{path}: {key} must be a number, got {value!r}")
    number = float(value)
    if not (np.isfinite(number) and low <= number <= high):
        raise ValueError(f"{path}: {key} = {number!r} is outside [{low}, {high}]")
    return number


def load_stats(path: str | os.PathLike[str]) -> NormalizationStats:
    """Read ``X_vecnormalize.npz`` (``allow_pickle=False``) and check every field.

    :raises ValueError: a missing field, a non-numeric or non-finite value, a negative variance.
    """
    path = Path(path)
    data = _load_npz(path, "normalisation statistics")
    keys = ("obs_rms_mean", "obs_rms_var", "obs_rms_count", "ret_rms_mean", "ret_rms_var",
            "ret_rms_count", "clip_obs", "clip_reward", "epsilon", "gamma", "norm_obs",
            "norm_reward")  # fmt: skip
    missing = [k for k in keys if k not in data]
    if missing:
        raise ValueError(f"{path} is missing {', '.join(missing)}")
    arrays = {}
    for prefix in ("obs_rms", "ret_rms"):
        mean, var = data[f"{prefix}_mean"], data[f"{prefix}_var"]
        for name, value in (("mean", mean), ("var", var)):
            if not np.issubdtype(value.dtype, np.number) or not np.all(np.isfinite(value)):
                raise ValueError(f"{path}: {prefix}_{name} must hold finite numbers")
        if mean.shape != var.shape or np.any(var < 0):
            raise ValueError(f"{path}: {prefix}_var must be >= 0 and shaped as {prefix}_mean")
        arrays[prefix] = (mean.astype(np.float64), var.astype(np.float64))
    flags = {}
    for key in ("norm_obs", "norm_reward"):
        if data[key].shape != () or data[key].dtype != np.bool_:
            raise ValueError(f"{path}: {key} must be a bool, got {data[key]!r}")
        flags[key] = bool(data[key])
    return NormalizationStats(
        obs_mean=arrays["obs_rms"][0], obs_var=arrays["obs_rms"][1],
        obs_count=_scalar(data, "obs_rms_count", path, 0.0, np.inf),
        ret_mean=arrays["ret_rms"][0], ret_var=arrays["ret_rms"][1],
        ret_count=_scalar(data, "ret_rms_count", path, 0.0, np.inf),
        clip_obs=_scalar(data, "clip_obs", path, 1e-12, np.inf),
        clip_reward=_scalar(data, "clip_reward", path, 1e-12, np.inf),
        epsilon=_scalar(data, "epsilon", path, 0.0, 1.0),
        gamma=_scalar(data, "gamma", path, 0.0, 1.0),
        **flags,
    )  # fmt: skip


def load_legacy_stats(path: str | os.PathLike[str]) -> NormalizationStats:
    """Read an old pickled ``X_vecnormalize.pkl``: only for a trusted checkpoint (it can run
    code), with a warning."""
    path = Path(path)
    warn_trusted_pickle(path)
    try:
        with open(path, "rb") as f:
            stats = pickle.load(f)  # noqa: S301 (the caller trusts this file, and said so)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"cannot read normalisation statistics {str(path)!r}: {exc}") from None
    if not isinstance(stats, VecNormalize):
        raise ValueError(f"{str(path)!r} does not hold VecNormalize statistics")
    return NormalizationStats.from_vecnormalize(stats)


def save_replay_buffer(buffer: ReplayBuffer, path: str | os.PathLike[str]) -> None:
    """Write the filled part of ``buffer`` with its ring position to ``path`` (numbers only)."""
    if type(buffer) is not ReplayBuffer:
        raise ValueError(
            f"only SB3's ReplayBuffer can be saved safely, got {type(buffer).__name__}"
        )
    rows = buffer.buffer_size if buffer.full else buffer.pos
    arrays: dict[str, Any] = {
        name: getattr(buffer, name)[:rows]
        for name in _BUFFER_ARRAYS
        if getattr(buffer, name, None) is not None
    }
    arrays.update(pos=buffer.pos, full=buffer.full, buffer_size=buffer.buffer_size,
                  n_envs=buffer.n_envs)  # fmt: skip
    save_npz(Path(path), arrays)


def load_replay_buffer(buffer: ReplayBuffer, path: str | os.PathLike[str]) -> int:
    """Fill ``buffer`` (freshly allocated, same size and envs) from ``path``; return its size.

    :raises ValueError: the file's buffer has another size, number of envs or array shapes.
    """
    path = Path(path)
    data = _load_npz(path, "replay buffer")
    if type(buffer) is not ReplayBuffer:
        raise ValueError(
            f"only SB3's ReplayBuffer can be loaded safely, got {type(buffer).__name__}"
        )
    for key in ("pos", "full", "buffer_size", "n_envs"):
        if key not in data or data[key].shape != ():
            raise ValueError(f"{path}: {key} is missing or not a scalar")
    size, n_envs = int(data["buffer_size"]), int(data["n_envs"])
    if (size, n_envs) != (buffer.buffer_size, buffer.n_envs):
        raise ValueError(
            f"{path} holds a replay buffer of {size} x {n_envs} envs, the resumed model's is "
            f"{buffer.buffer_size} x {buffer.n_envs} (keep buffer_size and --n-envs of the run)"
        )
    pos, full = int(data["pos"]), bool(data["full"])
    rows = size if full else pos
    if not 0 <= pos < size:
        raise ValueError(f"{path}: pos = {pos} is outside [0, {size - 1}]")
    for name in _BUFFER_ARRAYS:
        target = getattr(buffer, name, None)
        if target is None:
            continue
        if name not in data:
            raise ValueError(f"{path} is missing the array {name}")
        if data[name].shape != (rows, *target.shape[1:]):
            raise ValueError(
                f"{path}: {name} has shape {data[name].shape}, expected {(rows, *target.shape[1:])}"
            )
        target[:rows] = data[name]
    buffer.pos, buffer.full = pos, full
    return buffer.size() * buffer.n_envs




def read_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A run's ``config.yml`` (safe YAML): a mapping whose ``args``, ``hyperparams`` and
    ``env_kwargs`` entries, where present, are mappings too."""
    path = Path(path)
    try:
        config = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    if config is None:
        return {}
    if not isinstance(config, dict):
        raise ValueError(f"{path} must hold a mapping (key: value), got a {type(config).__name__}")
    for key in ("args", "hyperparams", "env_kwargs"):
        if config.get(key) is not None and not isinstance(config[key], dict):
            raise ValueError(f"{path}: {key!r} must be a mapping, got {config[key]!r}")
    return config


class _ZooLoader(yaml.SafeLoader):
    """Safe YAML plus the two Python tags rl_zoo3's ``yaml.dump`` writes (an ``OrderedDict``, a
    tuple), built as a plain dict and tuple: nothing is imported or called. Any other Python tag
    is refused."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[Any, Any]:
    pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []  # type: ignore[index]
    if not all(isinstance(p, list) and len(p) == 2 for p in pairs):
        raise yaml.constructor.ConstructorError(None, None, "an OrderedDict of key-value pairs "
                                                "expected", node.start_mark)  # fmt: skip
    return {key: value for key, value in pairs}


_ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                           _ordered_dict)  # fmt: skip
_ZooLoader.add_constructor("tag:yaml.org,2002:python/tuple",
                           lambda loader, node: tuple(loader.construct_sequence(node, deep=True)))  # fmt: skip


def read_zoo_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """An rl_zoo3 ``config.yml`` or ``args.yml`` as a dict, read without running code."""
    path = Path(path)
    try:
        content = yaml.load(path.read_text(), Loader=_ZooLoader)  # noqa: S506 (safe subclass)
    except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    if content is None:
        return {}
    if not isinstance(content, dict):
        raise ValueError(f"{path} must hold a mapping (key: value), got a {type(content).__name__}")
    return content



def read_model_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``data`` JSON of an SB3 zip, parsed as JSON only (no field is deserialised)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
    except (zipfile.BadZipFile, KeyError, OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"checkpoint {str(path)!r} is not a readable SB3 model ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"checkpoint {str(path)!r}: its data is not a JSON object")
    return data


def serialized_fields(data: dict[str, Any]) -> list[str]:
    """The fields of a zip's data that SB3 would unpickle (``{":serialized:": ...}``)."""
    return [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]


def model_timesteps(path: str | os.PathLike[str]) -> int:
    """``num_timesteps`` of a saved model, read from its JSON."""
    steps = read_model_data(path).get("num_timesteps")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise ValueError(f"checkpoint {str(path)!r} has no valid num_timesteps ({steps!r})")
    return steps


def check_readable(path: str | os.PathLike[str]) -> None:
    """Check that every member of a model zip is whole (their CRCs): a save cut short by a kill
    (with versions that wrote in place) is refused here, with its name, rather than half-read.

    :raises ValueError: not a zip, or a member that does not read back whole.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"checkpoint {str(path)!r} is not a readable SB3 model ({exc})") from None
    if bad is not None:
        raise ValueError(f"checkpoint {str(path)!r} is not a readable SB3 model (its {bad} is "
                         "corrupt)")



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


def write_yaml(path: str | os.PathLike[str], content: Mapping[str, Any], sort_keys: bool = True) -> None:
    """Write ``content`` (made YAML-safe, :func:`_plain`) to ``path`` in safe YAML, atomically."""
    text = yaml.safe_dump(_plain(dict(content)), sort_keys=sort_keys)
    write_atomically(path, lambda f: f.write(text.encode()))
