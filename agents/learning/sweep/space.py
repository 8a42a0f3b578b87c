"""The search spaces of ``--search``, and the hyperparameters of a trial as ``train.py`` reads them."""

from __future__ import annotations

import shlex
from collections.abc import Mapping
from typing import Any

import optuna

from agents.learning.hyperparams import policy_kwargs_from
from agents.learning.sweep.config import SweepError

#: A search space per algorithm, in the spirit of rl_zoo3's ``hyperparams_opt.py``: each entry
#: ``name: (kind, ...)`` with kind ``"log"`` (log-uniform float, low, high), ``"float"``
#: (uniform, low, high), ``"int"`` (low, high) or ``"categorical"`` (choices). ``net_arch``
#: names one of :data:`NET_ARCHS` (it goes into ``policy_kwargs``, merged with the yml's); for
#: SAC ``gradient_steps`` follows ``train_freq``; PPO's ``batch_size`` is cut to the rollout
#: (``n_steps * n_envs``). To extend: add an entry (a key of the algorithm's constructor or of the
#: yml) or an algorithm.
SEARCH_SPACES: dict[str, dict[str, tuple[Any, ...]]] = {
    "ppo": {
        "learning_rate": ("log", 1e-5, 3e-3),
        "n_steps": ("categorical", [32, 64, 128, 256, 512]),
        "batch_size": ("categorical", [64, 256, 1024, 4096]),
        "n_epochs": ("categorical", [3, 5, 10, 20]),
        "gamma": ("categorical", [0.95, 0.98, 0.99, 0.995]),
        "gae_lambda": ("categorical", [0.9, 0.95, 0.98]),
        "clip_range": ("categorical", [0.1, 0.2, 0.3]),
        "ent_coef": ("log", 1e-8, 1e-2),
        "net_arch": ("categorical", ["small", "medium"]),
    },
    "sac": {
        "learning_rate": ("log", 1e-5, 3e-3),
        "batch_size": ("categorical", [64, 128, 256, 512]),
        "buffer_size": ("categorical", [100_000, 300_000, 1_000_000]),
        "learning_starts": ("categorical", [1_000, 2_000, 10_000]),
        "gamma": ("categorical", [0.95, 0.98, 0.99, 0.995]),
        "tau": ("categorical", [0.005, 0.01, 0.02]),
        "train_freq": ("categorical", [1, 4, 8]),
        "net_arch": ("categorical", ["small", "medium", "big"]),
    },
}
NET_ARCHS: dict[str, list[int]] = {"small": [64, 64], "medium": [256, 256], "big": [400, 300]}



def sample_hyperparams(
    trial: optuna.Trial,
    algo: str,
    n_envs: int,
    base: Mapping[str, Any] | None = None,
    fixed: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The hyperparameter overrides of one trial, sampled from :data:`SEARCH_SPACES`.

    :param n_envs: the training envs (PPO's batch is cut to a rollout of ``n_steps * n_envs``).
    :param base: the hyperparameters the sample overrides (their ``policy_kwargs`` is kept, with
        the sampled ``net_arch``).
    :param fixed: what ``--hyperparams`` gives: those keys are not searched (``net_arch`` is not
        when its ``policy_kwargs`` names one), and ``n_steps`` among them bounds PPO's batch.
    :raises SweepError: no search space for ``algo``.
    """
    if algo not in SEARCH_SPACES:
        raise SweepError(f"--search: no search space for --algo {algo!r}; "
                         f"valid: {', '.join(SEARCH_SPACES)}")  # fmt: skip
    fixed = dict(fixed or {})
    skip = set(fixed)
    if "net_arch" in policy_kwargs_from(fixed.get("policy_kwargs") or {}):
        skip.add("net_arch")
    out: dict[str, Any] = {}
    for name, (kind, *args) in SEARCH_SPACES[algo].items():
        if name in skip:
            continue
        if kind == "log":
            out[name] = trial.suggest_float(name, args[0], args[1], log=True)
        elif kind == "float":
            out[name] = trial.suggest_float(name, args[0], args[1])
        elif kind == "int":
            out[name] = trial.suggest_int(name, args[0], args[1])
        elif kind == "categorical":
            out[name] = trial.suggest_categorical(name, args[0])
        else:
            raise SweepError(f"SEARCH_SPACES[{algo!r}][{name!r}]: unknown kind {kind!r}")
    if "net_arch" in out:
        policy_kwargs = policy_kwargs_from((base or {}).get("policy_kwargs") or {})
        policy_kwargs["net_arch"] = list(NET_ARCHS[out.pop("net_arch")])
        out["policy_kwargs"] = policy_kwargs_text(policy_kwargs)
    if algo == "sac" and "train_freq" in out:
        out["gradient_steps"] = out["train_freq"]
    if algo == "ppo" and "batch_size" in out:
        n_steps = out.get("n_steps", fixed.get("n_steps", (base or {}).get("n_steps", 2048)))
        out["batch_size"] = min(out["batch_size"], int(n_steps) * n_envs)
    return out


def policy_kwargs_text(policy_kwargs: Mapping[str, Any]) -> str:
    """rl_zoo3's ``"dict(net_arch=[64, 64], activation_fn=nn.ReLU)"`` form of ``policy_kwargs``
    (what :func:`agents.learning.hyperparams.policy_kwargs_from` reads back)."""

    def text(value: Any) -> str:
        if isinstance(value, type):  # a torch class: by the name policy_kwargs_from resolves
            space = "nn" if value.__module__.startswith("torch.nn") else "th.optim"
            return f"{space}.{value.__name__}"
        if isinstance(value, Mapping):
            return "dict(" + ", ".join(f"{k}={text(v)}" for k, v in value.items()) + ")"
        if isinstance(value, (list, tuple)):
            inner = ", ".join(text(v) for v in value)
            return f"[{inner}]" if isinstance(value, list) else f"({inner}{',' if len(value) == 1 else ''})"
        return repr(value)

    return text(dict(policy_kwargs))


def hyperparams_flag(overrides: Mapping[str, Any]) -> str:
    """``--hyperparams k:v ...`` as ``train.py`` reads it back, quoted for a POSIX shell."""
    items = []
    for key, value in overrides.items():
        if key == "policy_kwargs" and isinstance(value, Mapping):
            value = policy_kwargs_text(value)
        items.append(shlex.quote(f"{key}:{value if key == 'policy_kwargs' else repr(value)}"))
    return "--hyperparams " + " ".join(items) if items else ""

