"""A study's plan and its queue: the first worker plans the trials, every worker claims the next."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from agents.learning.sweep.config import SweepConfig, SweepError

#: how long a worker waits for the study's first worker to plan the trials (s, assumed)
PLAN_TIMEOUT_S = 120.0
#: the study user attribute that holds the plan (algo, env, seeds, search, n_trials)
PLAN_KEY = "sweep_plan"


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

