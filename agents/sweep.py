"""Seeds and hyperparameter sweeps on Optuna: one command, any number of workers.

    python -m agents.sweep --algo ppo --study ppo-seeds --seeds 0 1 2 3 4 --report
    python -m agents.sweep --algo ppo --study ppo-search --search --n-trials 40 -n 200000
    python -m agents.sweep ... --storage postgresql://user:pass@host/db   # the same on N machines

Every worker runs the same command and joins the same study. The study's trials are planned once,
by the worker that creates the study (the creation is atomic in every storage): one trial per seed
without ``--search``, ``--n-trials`` trials with it, all enqueued as ``WAITING``. Each worker then
takes the next waiting trial (a compare-and-set in the storage: a trial goes to one worker only)
until none is left, so that N workers run exactly the planned trials between them and stop
together. Optuna's ``study.optimize`` is not used: when the queue runs dry it creates a new trial,
and its ``MaxTrialsCallback`` is checked only after a trial, so two workers that finish at the
same moment can both start one more. A trial that fails (an error, a worker killed) is marked
``FAIL``; running the command again plans a new trial in its place (the same seed without
``--search``). On SQLite and database URLs, a worker's heartbeat lets the others fail the trial
of a worker that died outright (SIGKILL, a lost machine) after :data:`GRACE_PERIOD_S` and queue
it again; a journal file has no heartbeat, and such a trial stays ``RUNNING`` there until it is
told otherwise (``study.tell(number, state=TrialState.FAIL)``). A trial taken while an equivalent one
already runs or ran (two restarted workers that both re-planned a failed trial) ends as ``FAIL``
with the user attribute ``skipped`` and trains nothing.

Storage (``--storage``): a path ending ``.db`` is a SQLite file, ``.log`` or ``.jsonl`` an Optuna
journal file (``JournalFileBackend``: no database server, safe on one machine or a shared file
system with locks), anything with ``://`` a database URL passed to Optuna as it is
(``postgresql://user:pass@host/db`` with ``psycopg2`` or ``psycopg`` installed, ``mysql://...``).
The default is ``<log folder>/<study>.db``.

Without ``--search``, each seed of ``--seeds`` is one trial with the given hyperparameters (no
pruning: every seed runs its whole budget, or the statistics over seeds would be biased), and
``--report`` evaluates the completed runs on the suite as one group over seeds
(:func:`agents.evaluate.evaluate_paths`: mean, IQM and 95 % bootstrap intervals). With
``--search``, each trial samples hyperparameters from :data:`SEARCH_SPACES` (after rl_zoo3's
``hyperparams_opt.py``; the keys ``--hyperparams`` gives stay fixed) and trains on the first
seed of ``--seeds``; evaluations during training
are reported to the trial and the pruner (``--pruner``) may stop it there.

The objective (minimised) is the mean peak ``max|R|`` over ``--val-episodes`` validation episodes
drawn from the training distribution (the run's own env arguments, no fixed manoeuvre) with the
seeds ``VALIDATION_SEED_BASE + k``: never the evaluation suite's seeds (10 000 and up) and never
those of the training envs or of the evaluation during training (checked). Tuning on the suite
would leak the test into the choice of hyperparameters, and the suite's numbers would no longer
say how a policy does on cases it was not chosen on. The model scored is the run's
``best_model.zip``, what ``agents.evaluate`` loads from a run folder.

Each trial's user attributes hold its seed, its run folder (on the machine of its ``worker``,
``host:pid``) and its objective; the run folder holds ``sweep_trial.json`` (study, trial, state,
hyperparameters). Run folders go to ``<log folder>/<study>/<algo>/<env>_<n>``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: python-control's lqr is steadier

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shlex  # noqa: E402
import socket  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Iterator, Mapping, Sequence  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import optuna  # noqa: E402
from optuna.trial import FrozenTrial, TrialState  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from agents.runs import ALGOS, parse_key_values, policy_kwargs_from, positive_int  # noqa: E402

#: validation episodes: ``reset(seed=VALIDATION_SEED_BASE + k)``, k < ``--val-episodes``
VALIDATION_SEED_BASE = 9_000
#: at most this many validation episodes: their seeds stay below the suite's (10 000)
MAX_VALIDATION_EPISODES = 1_000
#: a heartbeat every this many seconds on a database URL (assumed: a few per trial of minutes)
HEARTBEAT_INTERVAL_S = 60
#: a trial without a heartbeat for this long is failed and queued again (assumed: 3 missed beats)
GRACE_PERIOD_S = 180
#: how long a worker waits for the study's first worker to plan the trials (s, assumed)
PLAN_TIMEOUT_S = 120.0
#: the median pruner's trials that are never pruned, and its warm-up in evaluations
PRUNER_STARTUP_TRIALS = 3
PRUNER_WARMUP_EVALUATIONS = 1
PRUNERS = ("median", "halving", "none")
STORAGE_SUFFIXES = {".db": "sqlite", ".sqlite": "sqlite", ".sqlite3": "sqlite",
                    ".log": "journal", ".jsonl": "journal"}  # fmt: skip
#: the study user attribute that holds the plan (algo, env, seeds, search, n_trials)
PLAN_KEY = "sweep_plan"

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


class SweepError(ValueError):
    """Bad sweep input: the message names the flag and the value."""


# ----------------------------------------------------------------------------------- storage


@dataclass(frozen=True)
class StorageSpec:
    """Where the study lives.

    :param kind: ``"sqlite"``, ``"journal"`` or ``"url"`` (any other database URL).
    :param target: the SQLite or database URL, or the journal file's path.
    """

    kind: str
    target: str

    @property
    def shown(self) -> str:
        """The target with any password masked (for messages and logs)."""
        if self.kind != "url":
            return self.target
        try:
            from sqlalchemy.engine import make_url

            return make_url(self.target).render_as_string(hide_password=True)
        except Exception:  # a malformed URL: shown as given, it carries no parsed password
            return self.target


def parse_storage(text: str | None, log_folder: str | os.PathLike[str], study: str) -> StorageSpec:
    """``--storage`` as a :class:`StorageSpec`.

    :param text: a ``.db``/``.sqlite`` path (SQLite), a ``.log``/``.jsonl`` path (journal file),
        a database URL (``postgresql://user:pass@host/db``), or ``None``:
        ``<log_folder>/<study>.db``.
    :raises SweepError: anything else, or a URL SQLAlchemy cannot parse.
    """
    if text is None:
        text = str(Path(log_folder) / f"{study}.db")
    if not text.strip():
        raise SweepError("--storage is empty; give a .db or .log path or a database URL")
    if "://" in text:
        from sqlalchemy.engine import make_url
        from sqlalchemy.exc import ArgumentError

        try:
            url = make_url(text)
        except (ArgumentError, ValueError) as exc:
            raise SweepError(f"--storage {text!r} is not a database URL: {exc}") from None
        if url.get_backend_name() == "sqlite" and url.database in (None, "", ":memory:"):
            raise SweepError(f"--storage {text!r}: an in-memory SQLite database cannot be shared "
                             "by workers; give a file (sqlite:///path.db)")  # fmt: skip
        return StorageSpec("url", text)
    kind = STORAGE_SUFFIXES.get(Path(text).suffix.lower())
    if kind is None:
        raise SweepError(
            f"--storage {text!r}: expected a path ending {', '.join(STORAGE_SUFFIXES)} or a "
            "database URL such as postgresql://user:pass@host/db"
        )
    path = Path(text).expanduser().resolve()
    return StorageSpec(kind, f"sqlite:///{path}" if kind == "sqlite" else str(path))


def open_storage(spec: StorageSpec, attempts: int = 5) -> optuna.storages.BaseStorage:
    """:func:`open_storage_once`, tried again (after 0.5 s, 1 s, ...) when the database was being
    set up by another worker at the same moment (two workers creating one SQLite file's tables
    collide on its schema version)."""
    for attempt in range(1, attempts + 1):
        try:
            return open_storage_once(spec)
        except _Collision as exc:
            if attempt == attempts:
                raise SweepError(f"--storage {spec.shown!r}: cannot open it: {exc}") from None
            time.sleep(0.5 * attempt)
    raise AssertionError("unreachable")  # pragma: no cover


class _Collision(Exception):
    """Two workers set up one database at once: worth another try."""


def open_storage_once(spec: StorageSpec) -> optuna.storages.BaseStorage:
    """The Optuna storage of ``spec``: an ``RDBStorage`` (SQLite or URL, with a heartbeat and the
    retry of trials whose worker died) or a ``JournalStorage`` on a file.

    :raises SweepError: the storage cannot be opened (unreachable server, missing driver, a
        folder that cannot be made, a file that is not a study database).
    """
    try:
        if spec.kind == "journal":
            from optuna.storages.journal import JournalFileBackend, JournalStorage

            Path(spec.target).parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(spec.target))
        engine_kwargs: dict[str, Any] = {}
        if spec.kind == "sqlite":
            Path(spec.target.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
            # workers wait for each other's write lock instead of failing at once (s, assumed)
            engine_kwargs = {"connect_args": {"timeout": 60}}
        else:
            engine_kwargs = {"pool_pre_ping": True}
        with _experimental_ok():
            return optuna.storages.RDBStorage(
                spec.target, engine_kwargs=engine_kwargs, heartbeat_interval=HEARTBEAT_INTERVAL_S,
                grace_period=GRACE_PERIOD_S,
                heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                    max_retry=3),
            )  # fmt: skip
    except Exception as exc:  # SQLAlchemy, a driver or the OS: all mean the same to the user
        if _is_collision(exc):
            raise _Collision(str(exc).splitlines()[0]) from None
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, ModuleNotFoundError):
            reason = f"its database driver is missing ({exc.name}: pip install it)"
        raise SweepError(f"--storage {spec.shown!r}: cannot open it: {reason}") from None


@contextmanager
def _experimental_ok() -> Iterator[None]:
    """Optuna marks the heartbeat and its retry experimental (since 2.8): used knowingly, so its
    warning is not shown to every worker."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
        yield


def _is_collision(exc: Exception) -> bool:
    """An error of two workers creating one database's tables at once."""
    from sqlalchemy.exc import IntegrityError, OperationalError

    text = str(exc).lower()
    return isinstance(exc, IntegrityError) or (
        isinstance(exc, OperationalError) and ("already exists" in text or "locked" in text)
    )


# ------------------------------------------------------------------------------ the search space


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
    (what :func:`agents.runs.policy_kwargs_from` reads back)."""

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


# ---------------------------------------------------------------------------------- validation


def validation_cases(n_episodes: int) -> tuple[Any, ...]:
    """The validation episodes: seeds ``VALIDATION_SEED_BASE + k``, the env's own draw."""
    from agents.suite import Case

    if not 1 <= n_episodes <= MAX_VALIDATION_EPISODES:
        raise SweepError(f"--val-episodes must be in 1..{MAX_VALIDATION_EPISODES}, "
                         f"got {n_episodes}")  # fmt: skip
    return tuple(Case(f"validation_{k}", VALIDATION_SEED_BASE + k) for k in range(n_episodes))


def training_seeds(seed: int, n_envs: int) -> set[int]:
    """The seeds a run of ``train`` with ``seed`` gives its envs: the training envs
    ``seed + i`` and the evaluation env ``seed + EVAL_SEED_OFFSET``."""
    from agents.training import EVAL_SEED_OFFSET, TRAIN_SEED_OFFSET

    return {seed + TRAIN_SEED_OFFSET + i for i in range(n_envs)} | {seed + EVAL_SEED_OFFSET}


def check_validation_seeds(seeds: Sequence[int], n_envs: int, n_episodes: int) -> None:
    """:raises SweepError: a training or training-evaluation seed among the validation seeds."""
    from agents.training import EVAL_SEED_OFFSET

    validation = {c.seed for c in validation_cases(n_episodes)}
    for seed in seeds:
        shared = sorted(training_seeds(seed, n_envs) & validation)
        if shared:
            raise SweepError(
                f"--seeds {seed}: its training or evaluation envs use seed(s) {shared[:3]}, "
                f"which are validation seeds ({VALIDATION_SEED_BASE}.."
                f"{VALIDATION_SEED_BASE + n_episodes - 1}); pick seeds below "
                f"{VALIDATION_SEED_BASE - EVAL_SEED_OFFSET}"
            )


def validation_objective(run: str | os.PathLike[str], n_episodes: int) -> float:
    """The mean peak ``max|R|`` of the run's ``best_model.zip`` over the validation episodes, on
    the run's own env (its ``config.yml`` env arguments): what :func:`agents.evaluate.evaluate`
    gives for it on :func:`validation_cases`."""
    from agents.checkpoint import CheckpointPolicy
    from agents.evaluate import evaluate
    from agents.runs import read_config

    config = read_config(Path(run) / "config.yml")
    policy = CheckpointPolicy(run, env_kwargs=dict(config.get("env_kwargs") or {}))
    results = evaluate([policy], validation_cases(n_episodes))
    return float(sum(r.peak_R for r in results) / len(results))


# ------------------------------------------------------------------------------------- pruning


class PruneOnEvaluation(BaseCallback):
    """Run after each evaluation of :func:`agents.training.train` (its ``after_eval``): reports
    the evaluation's mean peak ``max|R|`` to the trial at the step reached, and ends the
    training when the pruner says so (:attr:`pruned_at` is then that step)."""

    def __init__(self, trial: optuna.Trial) -> None:
        super().__init__()
        self.trial = trial
        self.pruned_at: int | None = None
        self.reported: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        parent = self.parent
        assert parent is not None, "PruneOnEvaluation runs after an evaluation (train's after_eval)"
        value = float(getattr(parent, "last_mean_peak_R", math.nan))
        if not math.isfinite(value):  # an env without peaks: the return, as a cost
            value = -float(parent.last_mean_reward)
        step = int(parent.num_timesteps)
        self.trial.report(value, step)
        self.reported.append((step, value))
        model = self.model
        total = getattr(model, "_total_timesteps", None)
        if total is not None and step + parent.eval_freq * model.n_envs > total:
            return True  # the last evaluation: the budget is spent, pruning would only lose it
        if self.trial.should_prune():
            self.pruned_at = step
            return False
        return True


def make_pruner(name: str, eval_freq: int) -> optuna.pruners.BasePruner:
    """``--pruner``: ``median`` (after :data:`PRUNER_STARTUP_TRIALS` trials, never in the first
    :data:`PRUNER_WARMUP_EVALUATIONS` evaluation(s) of ``eval_freq`` steps), ``halving``
    (successive halving, its minimum resource found by Optuna) or ``none``."""
    if name == "median":
        return optuna.pruners.MedianPruner(
            n_startup_trials=PRUNER_STARTUP_TRIALS,
            n_warmup_steps=PRUNER_WARMUP_EVALUATIONS * eval_freq + 1,
        )
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource="auto", reduction_factor=3)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise SweepError(f"unknown --pruner {name!r}; valid: {', '.join(PRUNERS)}")


# --------------------------------------------------------------------------------- the sweep


@dataclass
class SweepConfig:
    """One worker's command line (:func:`build_parser`); see the module docstring."""

    algo: str
    env_id: str
    study: str
    storage: str | None = None
    n_trials: int | None = None
    seeds: list[int] = field(default_factory=lambda: [0])
    search: bool = False
    pruner: str = "median"
    sampler_seed: int = 0
    val_episodes: int = 20
    report: bool = False
    baselines: list[str] | None = None
    n_timesteps: int | None = None
    n_envs: int | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    conf_file: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 10_000
    eval_episodes: int = 5
    log_folder: str = "logs"
    vec_env: str = "batched"
    device: str = "cpu"
    threads: int = 1
    verbose: int = 0

    def plan(self) -> dict[str, Any]:
        """What every worker of the study must agree on."""
        n = self.n_trials if self.search else len(self.seeds)
        return {"algo": self.algo, "env": self.env_id, "search": self.search,
                "seeds": list(self.seeds) if not self.search else list(self.seeds[:1]),
                "n_trials": n}  # fmt: skip

    @property
    def run_folder_root(self) -> Path:
        return Path(self.log_folder) / self.study


def check_config(config: SweepConfig) -> tuple[dict[str, Any], int, int]:
    """Everything that can be checked before joining the study.

    :return: the resolved hyperparameters, the budget (steps) and the number of training envs.
    :raises SweepError: naming the flag and the value.
    """
    from agents.training import check_env_id, load_hyperparams

    if config.algo not in ALGOS:
        raise SweepError(f"unknown --algo {config.algo!r}; valid: {', '.join(ALGOS)}")
    try:
        check_env_id(config.env_id)
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    if not config.study or "/" in config.study:
        raise SweepError(f"--study {config.study!r}: a name without '/' is needed")
    if config.pruner not in PRUNERS:
        raise SweepError(f"unknown --pruner {config.pruner!r}; valid: {', '.join(PRUNERS)}")
    if len(set(config.seeds)) != len(config.seeds):
        twice = sorted({s for s in config.seeds if config.seeds.count(s) > 1})
        raise SweepError(f"--seeds {' '.join(map(str, config.seeds))}: seed(s) "
                         f"{', '.join(map(str, twice))} given twice")  # fmt: skip
    if not config.seeds:
        raise SweepError("--seeds: give at least one seed")
    if config.search:
        if config.n_trials is None:
            raise SweepError("--search needs --n-trials (the study's total over all workers)")
        if config.algo not in SEARCH_SPACES:
            raise SweepError(f"--search: no search space for --algo {config.algo!r}; "
                             f"valid: {', '.join(SEARCH_SPACES)}")  # fmt: skip
    elif config.n_trials is not None and config.n_trials != len(config.seeds):
        raise SweepError(f"--n-trials {config.n_trials}: without --search the trials are the "
                         f"seeds ({len(config.seeds)}); drop --n-trials or give as many seeds")  # fmt: skip
    if config.n_trials is not None and config.n_trials < 1:
        raise SweepError(f"--n-trials must be a positive integer, got {config.n_trials}")
    if config.eval_freq < 0 or config.eval_episodes < 0:
        raise SweepError(f"--eval-freq and --eval-episodes must be >= 0, got {config.eval_freq} "
                         f"and {config.eval_episodes}")  # fmt: skip
    if config.search and config.pruner != "none" and not (config.eval_freq and config.eval_episodes):
        raise SweepError("--pruner needs evaluations during training: --eval-freq and "
                         "--eval-episodes > 0, or --pruner none")  # fmt: skip
    try:
        params = load_hyperparams(config.algo, config.env_id, config.conf_file, config.hyperparams)
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    n_timesteps = int(config.n_timesteps or params.get("n_timesteps", 100_000))
    n_envs = int(config.n_envs or params.get("n_envs", 1))
    check_validation_seeds(config.seeds, n_envs, config.val_episodes)
    if config.baselines:
        from agents.evaluate import BASELINES

        unknown = [b for b in config.baselines if b not in BASELINES]
        if unknown:
            raise SweepError(f"unknown --baselines {', '.join(unknown)}; valid: {', '.join(BASELINES)}")
    return params, n_timesteps, n_envs


def worker_id() -> str:
    """``host:pid``: which worker ran a trial."""
    return f"{socket.gethostname()}:{os.getpid()}"


def join_study(storage: optuna.storages.BaseStorage, config: SweepConfig) -> optuna.Study:
    """Create the study and plan its trials, or join it (load it, check its plan, re-plan the
    trials that failed); return it.

    :raises SweepError: the study was planned with another algo, env, seeds, search or number of
        trials, or its first worker did not finish planning within :data:`PLAN_TIMEOUT_S`.
    """
    plan = config.plan()
    try:
        study = optuna.create_study(study_name=config.study, storage=storage,
                                    direction="minimize", load_if_exists=False)  # fmt: skip
        created = True
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=config.study, storage=storage)
        created = False
    if created:
        for seed in _planned_seeds(plan):
            study.enqueue_trial({}, user_attrs={"seed": seed})
        study.set_user_attr(PLAN_KEY, plan)  # last: the other workers wait for it
        return study
    deadline = time.monotonic() + PLAN_TIMEOUT_S
    while PLAN_KEY not in study.user_attrs:
        if time.monotonic() > deadline:
            raise SweepError(f"--study {config.study!r} exists but holds no sweep plan after "
                             f"{PLAN_TIMEOUT_S:g} s (its first worker died while starting, or it "
                             "is not a sweep's study): choose another name or delete it with "
                             "`optuna delete-study`")  # fmt: skip
        time.sleep(0.2)
    theirs = study.user_attrs[PLAN_KEY]
    for key, flag in (("algo", "--algo"), ("env", "--env"), ("search", "--search"),
                      ("seeds", "--seeds"), ("n_trials", "--n-trials")):  # fmt: skip
        if theirs.get(key) != plan[key]:
            raise SweepError(f"{flag} {plan[key]!r} differs from study {config.study!r}'s "
                             f"{theirs.get(key)!r}: every worker runs the same command")  # fmt: skip
    replan_failed(study, plan)
    return study


def _planned_seeds(plan: Mapping[str, Any]) -> list[int]:
    """The seed of each planned trial."""
    if plan["search"]:
        return [int(plan["seeds"][0])] * int(plan["n_trials"])
    return [int(s) for s in plan["seeds"]]


def replan_failed(study: optuna.Study, plan: Mapping[str, Any]) -> int:
    """Queue a new trial for each planned one that only failed; return how many."""
    trials = study.get_trials(deepcopy=False)
    live = [t for t in trials if t.state != TrialState.FAIL]
    if plan["search"]:
        missing = [int(plan["seeds"][0])] * max(int(plan["n_trials"]) - len(live), 0)
    else:
        owned = {t.user_attrs.get("seed") for t in live}
        missing = [int(s) for s in plan["seeds"] if s not in owned]
    for seed in missing:
        study.enqueue_trial({}, user_attrs={"seed": seed, "replanned": True})
    return len(missing)


def claim_waiting_trial(storage: optuna.storages.BaseStorage, study_name: str) -> int | None:
    """Take the oldest waiting trial (WAITING -> RUNNING, a compare-and-set in the storage that
    only one worker wins); its id, or ``None`` when the queue is empty. Unlike ``study.ask``,
    never creates a trial."""
    study_id = storage.get_study_id_from_name(study_name)
    waiting = storage.get_all_trials(study_id, deepcopy=False, states=(TrialState.WAITING,))
    for trial in sorted(waiting, key=lambda t: t.number):
        trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
        try:
            if storage.set_trial_state_values(trial_id, state=TrialState.RUNNING):
                return trial_id
        except optuna.exceptions.UpdateFinishedTrialError:
            continue  # another worker took it and finished it meanwhile
    return None


def skip_reason(trial: FrozenTrial, others: Sequence[FrozenTrial], plan: Mapping[str, Any]) -> str:
    """Why a claimed trial must not run (empty: it runs). A trial with the same seed that
    completed, or one with a smaller number that waits or runs, takes precedence (seeds); the
    study's budget already taken by finished and earlier trials (search)."""
    earlier_live = [t for t in others if t.number != trial.number and (
        t.state in (TrialState.COMPLETE, TrialState.PRUNED)
        or (t.state in (TrialState.RUNNING, TrialState.WAITING) and t.number < trial.number))]  # fmt: skip
    if plan["search"]:
        if len(earlier_live) >= int(plan["n_trials"]):
            return f"the study's {plan['n_trials']} trials are taken"
        return ""
    seed = trial.user_attrs.get("seed")
    for t in earlier_live:
        if t.user_attrs.get("seed") == seed and t.state != TrialState.PRUNED:
            return f"seed {seed} is trial {t.number}'s"
    return ""


@contextmanager
def heartbeat(storage: optuna.storages.BaseStorage, trial_id: int) -> Iterator[None]:
    """Record the trial's heartbeat every interval while inside (RDB storages with one), so that
    other workers can tell a dead worker's trial from a running one."""
    interval = getattr(storage, "get_heartbeat_interval", lambda: None)()
    if not interval:
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        while True:
            storage.record_heartbeat(trial_id)
            if stop.wait(interval):
                return

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


@dataclass
class TrialOutcome:
    """What one worker's trial ended as."""

    number: int
    state: TrialState
    value: float | None = None
    run: Path | None = None


def run_trial(
    trial: optuna.Trial, config: SweepConfig, params: Mapping[str, Any], n_timesteps: int,
    n_envs: int,
) -> TrialOutcome:  # fmt: skip
    """Train one trial and score it; tell the study how it ended.

    :param params: the resolved hyperparameters the sample (``--search``) overrides.
    """
    from agents.training import RunSpec, train

    seed = int(trial.user_attrs["seed"])
    trial.set_user_attr("worker", worker_id())
    overrides = dict(config.hyperparams)
    if config.search:
        overrides.update(sample_hyperparams(trial, config.algo, n_envs, params, config.hyperparams))
    trial.set_user_attr("hyperparams", _jsonable(overrides))
    pruning = PruneOnEvaluation(trial)
    spec = RunSpec(
        algo=config.algo, env_id=config.env_id, n_timesteps=config.n_timesteps, seed=seed,
        log_folder=str(config.run_folder_root), eval_freq=config.eval_freq,
        eval_episodes=config.eval_episodes, hyperparams=overrides, conf_file=config.conf_file,
        env_kwargs=dict(config.env_kwargs), n_envs=config.n_envs, vec_env=config.vec_env,
        device=config.device, progress=False, threads=config.threads, final_evaluation=False,
        verbose=config.verbose,
    )  # fmt: skip
    run = train(spec, after_eval=[pruning])
    trial.set_user_attr("run", str(run))
    # train saves and returns on Ctrl-C or SIGTERM: a budget cut short that no pruner cut is one
    model = getattr(pruning, "model", None)  # set when the first evaluation ran
    steps = int(model.num_timesteps) if model is not None else None
    if pruning.pruned_at is None and steps is not None and steps < n_timesteps:
        _write_marker(run, trial, "FAIL", seed, overrides, steps=steps)
        raise KeyboardInterrupt(f"trial {trial.number} interrupted after {steps} steps")
    if pruning.pruned_at is not None:
        trial.set_user_attr("pruned_at_step", pruning.pruned_at)
        _write_marker(run, trial, "PRUNED", seed, overrides, steps=pruning.pruned_at)
        return TrialOutcome(trial.number, TrialState.PRUNED, None, run)
    value = validation_objective(run, config.val_episodes)
    trial.set_user_attr("objective", value)
    _write_marker(run, trial, "COMPLETE", seed, overrides, objective=value)
    return TrialOutcome(trial.number, TrialState.COMPLETE, value, run)


def _write_marker(run: Path, trial: optuna.Trial, state: str, seed: int,
                  overrides: Mapping[str, Any], **extra: Any) -> None:  # fmt: skip
    """``<run>/sweep_trial.json``: which study and trial the run is, and how it ended."""
    record = {"study": trial.study.study_name, "trial": trial.number, "state": state, "seed": seed,
              "worker": worker_id(), "hyperparams": _jsonable(overrides),
              "validation_seeds": f"{VALIDATION_SEED_BASE}+k", **extra}  # fmt: skip
    (run / "sweep_trial.json").write_text(json.dumps(record, indent=2) + "\n")


def _jsonable(value: Any) -> Any:
    """A JSON-safe copy (torch classes in ``policy_kwargs`` by name)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return getattr(value, "__name__", repr(value))


def run_worker(config: SweepConfig) -> tuple[optuna.Study, list[TrialOutcome]]:
    """Join the study and run waiting trials until none is left; return the study and this
    worker's trials."""
    params, n_timesteps, n_envs = check_config(config)
    storage = open_storage(parse_storage(config.storage, config.log_folder, config.study))
    try:
        study = join_study(storage, config)
    except SweepError:
        raise
    except Exception as exc:  # the storage answered with an error: not a study of ours
        raise SweepError(f"--storage {config.storage!r}: {exc}") from None
    plan = study.user_attrs[PLAN_KEY]
    pruner = make_pruner(config.pruner if config.search else "none", config.eval_freq)
    outcomes: list[TrialOutcome] = []
    while True:
        with _experimental_ok():  # a dead worker's trial: failed and queued again
            optuna.storages.fail_stale_trials(study)
        trial_id = claim_waiting_trial(storage, config.study)
        if trial_id is None:
            break
        number = storage.get_trial_number_from_id(trial_id)
        # the sampler of a trial is seeded from its number: workers draw different samples, and
        # a study's draws repeat given the same history
        sampler = optuna.samplers.TPESampler(seed=config.sampler_seed + number)
        trial_study = optuna.load_study(study_name=config.study, storage=storage,
                                        sampler=sampler, pruner=pruner)  # fmt: skip
        trial = optuna.Trial(trial_study, trial_id)
        frozen = storage.get_trial(trial_id)
        reason = skip_reason(frozen, study.get_trials(deepcopy=False), plan)
        if reason:
            trial.set_user_attr("skipped", reason)
            study.tell(trial, state=TrialState.FAIL)
            print(f"trial {number}: skipped ({reason})", flush=True)
            continue
        print(f"trial {number}: seed {trial.user_attrs['seed']} on {worker_id()}", flush=True)
        try:
            with heartbeat(storage, trial_id):
                outcome = run_trial(trial, config, params, n_timesteps, n_envs)
        except BaseException as exc:
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}")
            study.tell(trial, state=TrialState.FAIL)
            raise
        if outcome.state == TrialState.COMPLETE:
            study.tell(trial, outcome.value)
        else:
            study.tell(trial, state=outcome.state)
        outcomes.append(outcome)
        shown = "pruned" if outcome.value is None else f"{outcome.value:.4f}"
        print(f"trial {number}: {shown} ({outcome.run})", flush=True)
    return study, outcomes


# ------------------------------------------------------------------------------------ reporting


def trials_table(study: optuna.Study) -> str:
    """The study's trials as markdown: state, seed, worker, objective, run folder."""
    lines = ["| trial | state | seed | worker | mean peak abs(R), validation | run |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        state = t.state.name
        if "skipped" in t.user_attrs:
            state += f" (skipped: {t.user_attrs['skipped']})"
        elif "pruned_at_step" in t.user_attrs:
            state += f" at step {t.user_attrs['pruned_at_step']}"
        elif "error" in t.user_attrs:
            state += f" ({str(t.user_attrs['error'])[:60]})"
        # a pruned trial's value is Optuna's last reported one (training evaluation): not shown
        value = f"{t.value:.4f}" if t.state == TrialState.COMPLETE and t.value is not None else "-"
        lines.append(f"| {t.number} | {state} | {t.user_attrs.get('seed', '-')} | "
                     f"{t.user_attrs.get('worker', '-')} | {value} | {t.user_attrs.get('run', '-')} |")  # fmt: skip
    return "\n".join(lines)


def best_command(study: optuna.Study, config: SweepConfig) -> str | None:
    """``train.py``'s command that repeats the best completed trial (``None``: none completed)."""
    complete = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not complete:
        return None
    best = min(complete, key=lambda t: (t.value, t.number))
    parts = [f"python train.py --algo {config.algo} --env {config.env_id}",
             f"--seed {best.user_attrs['seed']}"]  # fmt: skip
    if config.n_timesteps:
        parts.append(f"-n {config.n_timesteps}")
    if config.n_envs:
        parts.append(f"--n-envs {config.n_envs}")
    if config.conf_file:
        parts.append(f"-conf {shlex.quote(config.conf_file)}")
    if config.env_kwargs:
        parts.append("--env-kwargs " + " ".join(shlex.quote(f"{k}:{v!r}")
                                                for k, v in config.env_kwargs.items()))  # fmt: skip
    flag = hyperparams_flag(best.user_attrs.get("hyperparams") or {})
    if flag:
        parts.append(flag)
    return f"# trial {best.number}, validation mean peak {best.value:.4f}\n" + " ".join(parts)


def report_runs(study: optuna.Study, config: SweepConfig) -> list[dict[str, Any]]:
    """``--report``: the completed trials' runs on this machine evaluated on the suite with the
    baselines, grouped over their seeds (:func:`agents.evaluate.evaluate_paths`), written to
    ``<log folder>/<study>/report``."""
    from agents.checkpoint import plant_kwargs
    from agents.evaluate import QUICK_BASELINES, evaluate_paths
    from agents.runs import read_config

    runs = [t.user_attrs["run"] for t in study.get_trials(deepcopy=False)
            if t.state == TrialState.COMPLETE and "run" in t.user_attrs]  # fmt: skip
    here = [r for r in runs if (Path(r) / "config.yml").is_file()]
    if len(here) < len(runs):
        print(f"--report: {len(runs) - len(here)} completed run(s) are on other machines "
              "(their folders are not here): left out")  # fmt: skip
    if not here:
        print("--report: no completed run to evaluate")
        return []
    env_kwargs = plant_kwargs(dict(read_config(Path(here[0]) / "config.yml").get("env_kwargs") or {}))
    baselines = tuple(config.baselines) if config.baselines is not None else QUICK_BASELINES
    return evaluate_paths(here, out=config.run_folder_root / "report", baselines=baselines,
                          env_kwargs=env_kwargs)  # fmt: skip


# ---------------------------------------------------------------------------------- command line


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.sweep", description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="ppo", choices=list(ALGOS), help="RL algorithm")
    p.add_argument("--env", default="TruckRoll-v0", help="environment id")
    p.add_argument("--study", required=True, help="the study's name (every worker the same)")
    p.add_argument("--storage", default=None,
                   help="a .db file (SQLite), a .log/.jsonl file (journal) or a database URL "
                        "(postgresql://user:pass@host/db); default <log folder>/<study>.db")  # fmt: skip
    p.add_argument("--n-trials", type=positive_int, default=None,
                   help="the study's trials over all workers (--search; default: one per seed)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0],
                   help="training seeds: one trial each, or (--search) the first for every trial")
    p.add_argument("--search", action="store_true", help="sample hyperparameters per trial")
    p.add_argument("--pruner", default="median", choices=list(PRUNERS),
                   help="stop poor trials on their evaluation curve (--search only)")
    p.add_argument("--sampler-seed", type=int, default=0, help="the TPE sampler's seed (+ trial)")
    p.add_argument("--val-episodes", type=positive_int, default=20,
                   help=f"validation episodes of the objective (seeds {VALIDATION_SEED_BASE}+k)")
    p.add_argument("--report", action="store_true",
                   help="at the end, the completed runs on the suite, grouped over their seeds")
    p.add_argument("--baselines", nargs="*", default=None,
                   help="baselines of --report (default: train.py's, all but the MPCs)")
    p.add_argument("-n", "--n-timesteps", type=positive_int, default=None,
                   help="each trial's budget (default: the yml's)")
    p.add_argument("--n-envs", type=positive_int, default=None, help="training envs per trial")
    p.add_argument("--hyperparams", nargs="*", default=None, metavar="KEY:VALUE",
                   help="hyperparameters of every trial (--search samples over them)")
    p.add_argument("-conf", "--conf-file", default=None, help="a yml instead of hyperparams/<algo>.yml")
    p.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY:VALUE", help="env arguments")
    p.add_argument("--eval-freq", type=int, default=10_000,
                   help="evaluate (and report to the pruner) every N steps")
    p.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation")
    p.add_argument("-f", "--log-folder", default="logs", help="root of the study's run folders")
    p.add_argument("--vec-env", default="batched", choices=["dummy", "subproc", "batched"])
    p.add_argument("--device", default="cpu", help="torch device")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity of each trial")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        config = SweepConfig(
            algo=args.algo, env_id=args.env, study=args.study, storage=args.storage,
            n_trials=args.n_trials, seeds=list(args.seeds), search=args.search,
            pruner=args.pruner, sampler_seed=args.sampler_seed, val_episodes=args.val_episodes,
            report=args.report, baselines=args.baselines, n_timesteps=args.n_timesteps,
            n_envs=args.n_envs, hyperparams=parse_key_values(args.hyperparams, "--hyperparams"),
            conf_file=args.conf_file, env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"),
            eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
            log_folder=args.log_folder, vec_env=args.vec_env, device=args.device,
            threads=args.threads, verbose=args.verbose,
        )  # fmt: skip
        study, outcomes = run_worker(config)
    except ValueError as exc:  # SweepError, and the checks of train's own
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"\ninterrupted: {exc}", file=sys.stderr)
        return 130
    print(f"\nthis worker ({worker_id()}) ran {len(outcomes)} trial(s)")
    print(f"study {config.study!r}:")
    print(trials_table(study))
    command = best_command(study, config)
    if command:
        print("\nbest trial, repeated by train.py:\n" + command)
    unfinished = [t for t in study.get_trials(deepcopy=False)
                  if t.state in (TrialState.RUNNING, TrialState.WAITING)]  # fmt: skip
    if config.report:
        if unfinished:
            print(f"--report: {len(unfinished)} trial(s) still run on other workers; the last "
                  "worker to finish reports")  # fmt: skip
        else:
            report_runs(study, config)
    return 0


if __name__ == "__main__":
    sys.exit(main())
