"""One sweep worker: check the command, join the study, then claim, train and score trials until none
is left."""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from agents.learning.hyperparams import ALGOS
from agents.learning.run_folder import RunFolder
from agents.learning.sweep.config import SweepConfig, SweepError
from agents.learning.sweep.objective import (
    VALIDATION_SEED_BASE,
    check_validation_seeds,
    validation_objective,
)
from agents.learning.sweep.pruning import PRUNERS, PruneOnEvaluation, make_pruner
from agents.learning.sweep.space import SEARCH_SPACES, sample_hyperparams
from agents.learning.sweep.storage import experimental_ok, heartbeat, open_storage, parse_storage
from agents.learning.sweep.study import PLAN_KEY, claim_waiting_trial, join_study, skip_reason


def check_config(config: SweepConfig) -> tuple[dict[str, Any], int, int]:
    """Everything that can be checked before joining the study.

    :return: the resolved hyperparameters, the budget (steps) and the number of training envs.
    :raises SweepError: naming the flag and the value.
    """
    from agents.learning.hyperparams import load_hyperparams
    from agents.learning.training import check_env_id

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
        from agents.evaluation.evaluate import BASELINES

        unknown = [b for b in config.baselines if b not in BASELINES]
        if unknown:
            raise SweepError(f"unknown --baselines {', '.join(unknown)}; valid: {', '.join(BASELINES)}")
    return params, n_timesteps, n_envs


def worker_id() -> str:
    """``host:pid``: which worker ran a trial."""
    return f"{socket.gethostname()}:{os.getpid()}"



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
    from agents.learning.training import RunSpec, train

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
    """The run's record of its sweep (:meth:`RunFolder.write_sweep_trial`): which study and trial
    the run is, and how it ended."""
    record = {"study": trial.study.study_name, "trial": trial.number, "state": state, "seed": seed,
              "worker": worker_id(), "hyperparams": _jsonable(overrides),
              "validation_seeds": f"{VALIDATION_SEED_BASE}+k", **extra}  # fmt: skip
    RunFolder(run).write_sweep_trial(record)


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
        with experimental_ok():  # a dead worker's trial: failed and queued again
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


