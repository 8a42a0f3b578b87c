"""What a sweep reports: its trials, the ``train.py`` command of the best one, and its runs on the suite."""

from __future__ import annotations

import shlex
from typing import Any

import optuna
from optuna.trial import TrialState

from agents.learning.sweep.config import SweepConfig
from agents.learning.sweep.space import hyperparams_flag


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
    baselines, grouped over their seeds (:func:`agents.evaluation.evaluate.evaluate_paths`), written to
    ``<log folder>/<study>/report``."""
    from agents.evaluation.evaluate import QUICK_BASELINES, evaluate_paths
    from agents.learning.checkpoint import plant_kwargs
    from agents.learning.run_folder import RunFolder

    runs = [t.user_attrs["run"] for t in study.get_trials(deepcopy=False)
            if t.state == TrialState.COMPLETE and "run" in t.user_attrs]  # fmt: skip
    here = [r for r in runs if RunFolder(r).has_config()]
    if len(here) < len(runs):
        print(f"--report: {len(runs) - len(here)} completed run(s) are on other machines "
              "(their folders are not here): left out")  # fmt: skip
    if not here:
        print("--report: no completed run to evaluate")
        return []
    env_kwargs = plant_kwargs(dict(RunFolder(here[0]).read_config().get("env_kwargs") or {}))
    baselines = tuple(config.baselines) if config.baselines is not None else QUICK_BASELINES
    return evaluate_paths(here, out=config.run_folder_root / "report", baselines=baselines,
                          env_kwargs=env_kwargs, jobs=None)  # every core  # fmt: skip


