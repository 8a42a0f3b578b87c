"""What training, checkpoints and evaluation share: the run folder's files and their safe IO.

A run folder ``logs/<algo>/TruckRoll-v0_<n>/`` holds models ``X.zip`` and, beside each, its
normalisation statistics ``X_vecnormalize.npz`` and (off-policy algorithms, latest save only) its
replay buffer ``X_replay_buffer.npz``, plus ``config.yml``. Both ``.npz`` files hold numbers only
and are read with ``np.load(allow_pickle=False)``: loading them cannot run code. The pickles older
runs wrote (``X_vecnormalize.pkl``, ``X_replay_buffer.pkl``) can: they are read only when the
caller says it trusts them (``trusted=True``, ``--trust-checkpoint``), with a warning.

This module imports none of ``agents.checkpoint``, ``agents.training``, ``agents.evaluate``; they
import it (training -> evaluate -> checkpoint -> runs).
"""

from __future__ import annotations

import argparse
import ast
import os
import pickle
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import torch
import yaml
from sb3_contrib import TQC, CrossQ
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

ALGOS: dict[str, type[BaseAlgorithm]] = {
    "sac": SAC,
    "td3": TD3,
    "ppo": PPO,
    "a2c": A2C,
    "ddpg": DDPG,
    "tqc": TQC,  # sb3-contrib: truncated quantile critics (Kuznetsov et al. 2020)
    "crossq": CrossQ,  # sb3-contrib: batch-normalised critics, no target network (Bhatt et al. 2024)
}
VECNORM_SUFFIX = "_vecnormalize.npz"
LEGACY_VECNORM_SUFFIX = "_vecnormalize.pkl"
BUFFER_SUFFIX = "_replay_buffer.npz"
LEGACY_BUFFER_SUFFIX = "_replay_buffer.pkl"
TRUST_FLAG = "--trust-checkpoint"

# keys of a hyperparameter block that configure the run, not the algorithm
RUN_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "residual", "env_kwargs",
            "noise_type", "noise_std", "vec_env", "env_wrapper")  # fmt: skip

#: the residual wrapper as a yml's ``env_wrapper`` names it (``agents.residual.WRAPPER_PATH``;
#: spelled out here so that reading a config imports no env code)
RESIDUAL_WRAPPER = "agents.residual.ResidualWrapper"

_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def parse_value(text: str) -> Any:
    """A command-line value: a Python literal if it parses as one, else the string itself."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def parse_key_values(items: Sequence[str] | None, flag: str) -> dict[str, Any]:
    """``["k:v", ...]`` (rl_zoo3's form) into a dict, values parsed by :func:`parse_value`."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ValueError(f"{flag} expects key:value pairs, got {item!r}")
        out[key] = parse_value(value)
    return out


#: the torch namespaces a ``policy_kwargs`` string may name classes of (activations, optimisers)
_TORCH_NAMESPACES = {"nn": torch.nn, "th.nn": torch.nn, "torch.nn": torch.nn,
                     "th.optim": torch.optim, "torch.optim": torch.optim}  # fmt: skip
_TORCH_BASES = (torch.nn.Module, torch.optim.Optimizer)


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return f"{head}.{node.attr}" if head else None
    return None


def _literal(node: ast.expr) -> Any:
    """A ``policy_kwargs`` expression without ``eval``: literals, lists, tuples, dicts,
    ``dict(k=...)`` and torch classes by name (``nn.ReLU``, ``th.optim.Adam``), nothing else."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        value = _literal(node.operand)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return -value
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_literal(item) for item in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict) and None not in node.keys:
        return {_literal(k): _literal(v) for k, v in zip(node.keys, node.values, strict=True)}
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict"
            and not node.args and all(kw.arg for kw in node.keywords)):  # fmt: skip
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    name = _dotted(node)
    if name and "." in name:
        namespace, attr = name.rsplit(".", 1)
        cls = getattr(_TORCH_NAMESPACES.get(namespace), attr, None)
        if isinstance(cls, type) and issubclass(cls, _TORCH_BASES):
            return cls
    raise ValueError(f"{ast.unparse(node)!r} is not a literal or a torch.nn/optim class")


def policy_kwargs_from(value: Any) -> dict[str, Any]:
    """rl_zoo3 writes ``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``: read
    that without ``eval`` (a config.yml may come with someone else's checkpoint): literals and
    torch.nn / torch.optim classes by name only."""
    if isinstance(value, Mapping):
        return dict(value)
    if not isinstance(value, str):
        raise ValueError(f"policy_kwargs must be a dict or a 'dict(...)' string, got {value!r}")
    try:
        result = _literal(ast.parse(value, mode="eval").body)
    except (SyntaxError, ValueError) as exc:
        raise ValueError(f"cannot read policy_kwargs {value!r}: {exc}") from None
    if not isinstance(result, dict):
        raise ValueError(f"policy_kwargs must evaluate to a dict, got {value!r}")
    return result


def algo_kwargs_from(params: Mapping[str, Any], action_dim: int) -> dict[str, Any]:
    """The algorithm's constructor arguments in a hyperparameter block (all but :data:`RUN_KEYS`):
    ``policy_kwargs`` evaluated, ``train_freq`` as a tuple, ``noise_type: normal`` as the
    action noise (``noise_std`` in units of the normalised action, default 0.1)."""
    kwargs = {k: v for k, v in params.items() if k not in RUN_KEYS}
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = policy_kwargs_from(kwargs["policy_kwargs"])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise_type = params.get("noise_type")
    if noise_type is not None:
        if noise_type != "normal":
            raise ValueError(f"unknown noise_type {noise_type!r}; valid: normal")
        std = float(params.get("noise_std", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(action_dim), std * np.ones(action_dim))
    return kwargs


def residual_from_env_wrapper(params: Mapping[str, Any]) -> dict[str, Any]:
    """A hyperparameter block with rl_zoo3's ``env_wrapper`` entry read back as ``residual``.

    The yml says ``env_wrapper: [{agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}}]``
    (rl_zoo3 builds that wrapper); ``train.py`` and the checkpoint loader use
    ``residual: {base: lqr_ff, scale: 0.3}`` (the batched residual stack). A block without
    ``env_wrapper`` is returned as it is.

    :raises ValueError: a wrapper other than the residual one, or both forms at once.
    """
    params = dict(params)
    if "env_wrapper" not in params:
        return params
    entry = params.pop("env_wrapper")
    if entry is None:
        return params
    entries = entry if isinstance(entry, list) else [entry]
    if len(entries) != 1:
        raise ValueError(f"env_wrapper: only {RESIDUAL_WRAPPER} is supported, got {entry!r}")
    item = entries[0]
    name, kwargs = (next(iter(item.items())) if isinstance(item, Mapping) and len(item) == 1
                    else (item, {}))  # fmt: skip
    if name != RESIDUAL_WRAPPER:
        raise ValueError(f"env_wrapper: only {RESIDUAL_WRAPPER} is supported, got {name!r}")
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"env_wrapper {RESIDUAL_WRAPPER}: its arguments must be a mapping "
                         f"(base, scale), got {kwargs!r}")  # fmt: skip
    if params.get("residual"):
        raise ValueError("give the residual once: as env_wrapper or as residual, not both")
    params["residual"] = {"base": "lqr_ff", "scale": 0.3, **dict(kwargs)}
    return params


def env_wrapper_from_residual(params: Mapping[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`residual_from_env_wrapper`: a block as rl_zoo3 reads it."""
    params = dict(params)
    residual = params.pop("residual", None)
    if residual:
        params["env_wrapper"] = [{RESIDUAL_WRAPPER: dict(residual)}]
    return params


#: how the tracks read in a title
TRACK_TITLES = {"TruckRoll-v0": "causal", "TruckRollPreview-v0": "1 s preview"}


def describe_run(config: Mapping[str, Any], seed: bool = True) -> str:
    """What a run's policy is, in words, from its ``config.yml``: the algorithm, its base (a
    residual on a baseline, or from scratch), the track and the observation, and (``seed``) the
    seed; e.g. ``"SAC, residual on LQR-FF, causal, seed 0"``.

    >>> describe_run({"args": {"algo": "ppo", "env_id": "TruckRollPreview-v0", "seed": 3}})
    'PPO, from scratch, 1 s preview, seed 3'
    """
    args = config.get("args") or {}
    algo = str(args.get("algo") or "policy").upper()
    residual = (config.get("hyperparams") or {}).get("residual")
    base = (f"residual on {_BASE_TITLES.get(residual.get('base', 'lqr_ff'), residual.get('base'))}"
            if isinstance(residual, dict) else "from scratch")  # fmt: skip
    env_id = str(args.get("env_id") or "TruckRoll-v0")
    parts = [algo, base, TRACK_TITLES.get(env_id, env_id)]
    if (config.get("env_kwargs") or {}).get("observation") == "sensors":
        parts.append("sensors")
    if seed and isinstance(args.get("seed"), int):
        parts.append(f"seed {args['seed']}")
    return ", ".join(parts)


_BASE_TITLES = {"lqr_ff": "LQR-FF", "lqr": "LQR", "zero": "zero current", "lqg_ff": "LQG-FF",
                "lqr_preview": "preview LQR"}  # fmt: skip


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


def zoo_settings(run: str | os.PathLike[str]) -> Path | None:
    """An rl_zoo3 run's settings folder ``<run>/<env_id>/`` (the one sub-folder with an
    ``args.yml``, as rl_zoo3 finds it), else ``None``."""
    found = sorted(Path(run).glob("*/args.yml"))
    return found[0].parent if len(found) == 1 and (found[0].parent / "config.yml").is_file() else None


def config_from_zoo(settings: Path) -> dict[str, Any]:
    """An rl_zoo3 run's settings as our ``config.yml`` holds them: ``args`` (algo, env),
    ``hyperparams`` (its ``env_wrapper`` read back as ``residual``) and ``env_kwargs`` (the
    config's, then the command line's, as rl_zoo3's enjoy merges them)."""
    hyperparams = read_zoo_yaml(settings / "config.yml")
    args = read_zoo_yaml(settings / "args.yml")
    env_kwargs = hyperparams.pop("env_kwargs", None) or {}
    if not isinstance(env_kwargs, dict) or not isinstance(args.get("env_kwargs") or {}, dict):
        raise ValueError(f"{settings}: env_kwargs must be a mapping")
    env_kwargs = {**env_kwargs, **(args.get("env_kwargs") or {})}
    return {"args": {"algo": args.get("algo"), "env_id": args.get("env", settings.name)},
            "hyperparams": residual_from_env_wrapper(hyperparams), "env_kwargs": env_kwargs}  # fmt: skip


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
        "its source, or re-save it with this version (numbers-only .npz)"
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


def _save_npz(path: Path, arrays: Mapping[str, Any]) -> None:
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
    _save_npz(Path(path), {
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
    _save_npz(Path(path), arrays)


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


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (``-n``, ``--n-envs``, ``--n-trials`` ...)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value
