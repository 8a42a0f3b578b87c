"""A run's configuration: the hyperparameters in rl_zoo3's keys, and the values of the command line.

:func:`load_hyperparams` reads ``hyperparams/<algo>.yml`` (the env id's block, else ``default``)
with the ``--hyperparams`` overrides; the residual agent, which rl_zoo3 names as an
``env_wrapper`` entry (:data:`RESIDUAL_WRAPPER`), comes back as ``residual: {base, scale}``
(:func:`residual_from_env_wrapper`, and its inverse for the files rl_zoo3 reads).
:func:`algo_kwargs_from` turns a block into the algorithm's constructor arguments, reading
rl_zoo3's ``policy_kwargs`` strings without ``eval``; :func:`describe_run` says what a run's
policy is, in words. Nothing here reads or writes a run folder (:mod:`agents.learning.run_folder`
does) or imports env code.
"""

from __future__ import annotations

import argparse
import ast
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from sb3_contrib import TQC, CrossQ
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise

ALGOS: dict[str, type[BaseAlgorithm]] = {
    "sac": SAC,
    "td3": TD3,
    "ppo": PPO,
    "a2c": A2C,
    "ddpg": DDPG,
    "tqc": TQC,  # sb3-contrib: truncated quantile critics (Kuznetsov et al. 2020)
    "crossq": CrossQ,  # sb3-contrib: batch-normalised critics, no target network (Bhatt et al. 2024)
}

#: learners of this project that are not SB3 algorithms, and the SB3 algorithm whose model each
#: saves (so that loading, evaluating and fine-tuning treat their runs as that algorithm's)
LEARNERS: dict[str, str] = {
    "apg": "ppo",  # analytic policy gradients: agents.learning.apg
    "bc": "ppo",  # behaviour cloning of the MPC: agents.learning.imitation
    "dagger": "ppo",  # DAgger on the MPC: agents.learning.imitation
}

# keys of a hyperparameter block that configure the run, not the algorithm
RUN_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "residual", "env_kwargs",
            "actor_warmup_steps",
            "noise_type", "noise_std", "vec_env", "env_wrapper")  # fmt: skip

#: the residual wrapper as a yml's ``env_wrapper`` names it (``agents.learning.residual.WRAPPER_PATH``;
#: spelled out here so that reading a config imports no env code)
RESIDUAL_WRAPPER = "agents.residual.ResidualWrapper"


#: the hyperparameter files, ``hyperparams/<algo>.yml``, at the repository's root
HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "hyperparams"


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



def load_hyperparams(
    algo: str,
    env_id: str,
    conf_file: str | os.PathLike[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id``: the file's ``env_id`` block, else
    ``default``, then ``overrides`` (from ``--hyperparams``). The residual wrapper of an
    ``env_wrapper`` entry comes back as ``residual: {base, scale}``
    (:func:`agents.learning.hyperparams.residual_from_env_wrapper`)."""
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



def normalises(config: dict[str, Any]) -> bool:
    """Whether a run's hyperparameters normalise observations (rl_zoo3's ``normalize`` key)."""
    normalize = (config.get("hyperparams") or {}).get("normalize", False)
    if isinstance(normalize, str):
        normalize = parse_value(normalize)
    if isinstance(normalize, dict):
        return bool(normalize.get("norm_obs", True))
    return bool(normalize)



def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (``-n``, ``--n-envs``, ``--n-trials`` ...)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value
