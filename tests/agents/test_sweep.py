"""python -m agents.learning.sweep: workers sharing one study, the storage forms, pruning, the objective."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import optuna
import pytest
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState

from agents.evaluation.suite import EVAL_SUITE
from agents.learning.sweep import __main__ as sweep_cli
from agents.learning.sweep import config as sweep_config
from agents.learning.sweep import objective as sweep_objective
from agents.learning.sweep import pruning as sweep_pruning
from agents.learning.sweep import space as sweep_space
from agents.learning.sweep import storage as sweep_storage
from agents.learning.sweep import study as sweep_study

ROOT = Path(__file__).resolve().parents[2]
#: tiny budgets: PPO, 2 trucks, rollouts of 64 steps, an evaluation every 64 steps
TINY = ["--algo", "ppo", "-n", "128", "--n-envs", "2", "--hyperparams", "n_steps:32",
        "batch_size:64", "n_epochs:1", "residual:None", "--eval-freq", "64", "--eval-episodes",
        "1", "--val-episodes", "1"]  # fmt: skip


def two_workers(tmp: Path, study: str, *flags: str) -> tuple[optuna.Study, list[str]]:
    """Start two workers of the same command at once, wait for both; the study and their output."""
    command = [sys.executable, "-m", "agents.learning.sweep", "--study", study, "-f", str(tmp), *TINY,
               *flags]  # fmt: skip
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    workers = [subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True) for _ in range(2)]  # fmt: skip
    outputs = [w.communicate(timeout=240)[0] for w in workers]
    for w, out in zip(workers, outputs, strict=True):
        assert w.returncode == 0, out
    storage = sweep_storage.open_storage(sweep_storage.parse_storage(None, tmp, study))
    return optuna.load_study(study_name=study, storage=storage), outputs


@pytest.fixture(scope="module")
def search_study(tmp_path_factory: pytest.TempPathFactory) -> optuna.Study:
    tmp = tmp_path_factory.mktemp("search")
    study, _ = two_workers(tmp, "search", "--search", "--n-trials", "4")
    return study


@pytest.fixture(scope="module")
def seeds_study(tmp_path_factory: pytest.TempPathFactory) -> optuna.Study:
    tmp = tmp_path_factory.mktemp("seeds")
    study, _ = two_workers(tmp, "seeds", "--seeds", "0", "1", "2", "3")
    return study


def test_two_workers_share_a_search_study_and_lose_no_trial(search_study: optuna.Study) -> None:
    trials = search_study.get_trials()
    assert len(trials) == 4
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    assert all(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in trials)
    runs = [Path(t.user_attrs["run"]) for t in trials]
    assert len(set(runs)) == 4
    for t, run in zip(trials, runs, strict=True):
        marker = json.loads((run / "sweep_trial.json").read_text())
        assert (marker["trial"], marker["state"]) == (t.number, t.state.name)
        assert t.user_attrs["seed"] == 0  # --search trains on the first seed
    assert len({t.user_attrs["worker"] for t in trials}) == 2
    # the evaluations during training reported their mean peak |R| (not the return) at the step
    for t in trials:
        assert t.intermediate_values and all(step % 64 == 0 for step in t.intermediate_values)
        assert all(0.0 < v < 1.5 for v in t.intermediate_values.values())
    # each trial sampled its own hyperparameters; the fixed ones stayed as given
    assert len({t.params["learning_rate"] for t in trials}) == 4
    assert all("n_steps" not in t.params and t.user_attrs["hyperparams"]["n_steps"] == 32
               for t in trials)  # fmt: skip


def test_two_workers_run_every_seed_once(seeds_study: optuna.Study) -> None:
    trials = seeds_study.get_trials()
    assert all(t.state == TrialState.COMPLETE for t in trials)
    assert sorted(t.user_attrs["seed"] for t in trials) == [0, 1, 2, 3]
    assert len({t.user_attrs["run"] for t in trials}) == 4
    assert len({t.user_attrs["worker"] for t in trials}) == 2
    # no search: every seed trains with the same hyperparameters, unpruned
    assert all(t.params == {} and "pruned_at_step" not in t.user_attrs for t in trials)


def test_objective_is_what_evaluate_reports_on_the_validation_seeds(seeds_study: optuna.Study) -> None:
    from agents.evaluation.evaluate import evaluate, summarise
    from agents.learning.checkpoint import CheckpointPolicy
    from agents.learning.formats import read_config

    trial = min(seeds_study.get_trials(), key=lambda t: t.number)
    run = trial.user_attrs["run"]
    env_kwargs = read_config(Path(run) / "config.yml")["env_kwargs"]
    policy = CheckpointPolicy(run, env_kwargs=env_kwargs)
    rows = summarise(evaluate([policy], sweep_objective.validation_cases(1)))
    assert abs(trial.value - rows[0]["mean_peak_R"]) < 1e-12
    assert trial.user_attrs["objective"] == trial.value
    # and on more episodes, the mean over them
    three = evaluate([policy], sweep_objective.validation_cases(3))
    assert sweep_objective.validation_objective(run, 3) == pytest.approx(np.mean([r.peak_R for r in three]),
                                                               abs=1e-12)  # fmt: skip


def test_validation_seeds_are_neither_the_suites_nor_trainings() -> None:
    validation = {c.seed for c in sweep_objective.validation_cases(sweep_objective.MAX_VALIDATION_EPISODES)}
    assert len(validation) == sweep_objective.MAX_VALIDATION_EPISODES
    assert not validation & {c.seed for c in EVAL_SUITE}
    assert not any(c.options for c in sweep_objective.validation_cases(5))  # the env's own distribution
    for seed in (0, 1, 2, 3, 4, 3_999 - 16):
        assert not validation & sweep_objective.training_seeds(seed, 16)
    # seed 4000's evaluation env during training would be validation episode 0
    assert 9_000 in sweep_objective.training_seeds(4_000, 2)
    with pytest.raises(sweep_config.SweepError, match="--seeds 4000"):
        sweep_objective.check_validation_seeds([0, 4_000], 2, 20)
    with pytest.raises(sweep_config.SweepError, match="--val-episodes"):
        sweep_objective.validation_cases(sweep_objective.MAX_VALIDATION_EPISODES + 1)


def test_storage_forms(tmp_path: Path) -> None:
    default = sweep_storage.parse_storage(None, tmp_path, "study1")
    assert default == sweep_storage.StorageSpec("sqlite", f"sqlite:///{tmp_path.resolve()}/study1.db")
    assert sweep_storage.parse_storage(str(tmp_path / "a.db"), "logs", "s").target == \
        f"sqlite:///{tmp_path.resolve()}/a.db"  # fmt: skip
    for suffix in (".log", ".jsonl"):
        spec = sweep_storage.parse_storage(str(tmp_path / f"j{suffix}"), "logs", "s")
        assert spec == sweep_storage.StorageSpec("journal", str(tmp_path.resolve() / f"j{suffix}"))
    url = "postgresql://user:secret@db.example:5432/sweeps"
    spec = sweep_storage.parse_storage(url, "logs", "s")
    assert spec == sweep_storage.StorageSpec("url", url)
    assert "secret" not in spec.shown and "user:***@db.example" in spec.shown
    journal = sweep_storage.open_storage(sweep_storage.parse_storage(str(tmp_path / "j.log"), "logs", "s"))
    assert isinstance(journal, optuna.storages.JournalStorage)
    sqlite = sweep_storage.open_storage(default)
    assert isinstance(sqlite, optuna.storages.RDBStorage)
    assert sqlite.get_heartbeat_interval() == sweep_storage.HEARTBEAT_INTERVAL_S


@pytest.mark.parametrize("text, match", [
    ("study.txt", "expected a path ending"),
    ("sqlite://", "in-memory"),
    ("", "empty"),
    ("postgresql://user:pw@host:notaport/db", "not a database URL"),
])  # fmt: skip
def test_bad_storage_is_refused(text: str, match: str) -> None:
    with pytest.raises(sweep_config.SweepError, match=match):
        sweep_storage.parse_storage(text, "logs", "s")


def test_unreachable_storage_is_refused_without_its_password(tmp_path: Path) -> None:
    with pytest.raises(sweep_config.SweepError, match="cannot open") as info:
        sweep_storage.open_storage(sweep_storage.StorageSpec("url", "postgresql://u:secret@127.0.0.1:1/db"),
                           attempts=1)  # fmt: skip
    assert "secret" not in str(info.value)
    not_a_db = tmp_path / "x.db"
    not_a_db.write_text("not a database")
    with pytest.raises(sweep_config.SweepError, match="cannot open"):
        sweep_storage.open_storage(sweep_storage.parse_storage(str(not_a_db), "logs", "s"), attempts=1)


@pytest.mark.parametrize("flags, message", [
    (["--algo", "dqn"], "--algo: invalid choice: 'dqn'"),
    (["--pruner", "hyperband"], "--pruner: invalid choice: 'hyperband'"),
    (["--search", "--n-trials", "0"], "--n-trials: must be a positive integer, got 0"),
    (["--env", "CartPole-v9"], "unknown env id 'CartPole-v9' (--env)"),
    (["--seeds", "0", "1", "0"], "--seeds 0 1 0: seed(s) 0 given twice"),
    (["--storage", "s.txt"], "--storage 's.txt': expected a path ending"),
    (["--search"], "--search needs --n-trials"),
    (["--search", "--algo", "td3", "--n-trials", "2"], "no search space for --algo 'td3'"),
    (["--seeds", "0", "1", "--n-trials", "3"], "--n-trials 3: without --search"),
    (["--seeds", "4000"], "--seeds 4000"),
])  # fmt: skip
def test_bad_input_exits_2_naming_the_flag(
    flags: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--study", "s", "-f", str(tmp_path), *flags]
    try:
        code = sweep_cli.main(argv)
    except SystemExit as exc:  # argparse's own checks
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "s.db").exists()  # refused before any storage is made


def test_a_joining_worker_with_another_plan_is_refused(tmp_path: Path) -> None:
    config = sweep_config.SweepConfig(algo="ppo", env_id="TruckRoll-v0", study="s", seeds=[0, 1])
    storage = sweep_storage.open_storage(sweep_storage.parse_storage(None, tmp_path, "s"))
    study = sweep_study.join_study(storage, config)
    assert [t.user_attrs["seed"] for t in study.get_trials()] == [0, 1]
    assert all(t.state == TrialState.WAITING for t in study.get_trials())
    other = sweep_config.SweepConfig(algo="ppo", env_id="TruckRoll-v0", study="s", seeds=[0, 1, 2])
    with pytest.raises(sweep_config.SweepError, match=r"--seeds \[0, 1, 2\] differs"):
        sweep_study.join_study(storage, other)
    # a trial that failed is planned again when a worker joins; the others are not
    trial_id = sweep_study.claim_waiting_trial(storage, "s")
    study.tell(optuna.Trial(study, trial_id), state=TrialState.FAIL)
    sweep_study.join_study(storage, config)
    waiting = [t for t in study.get_trials() if t.state == TrialState.WAITING]
    assert sorted(t.user_attrs["seed"] for t in waiting) == [0, 1]
    # the queue gives each waiting trial once, then nothing (no trial is created)
    claimed = [sweep_study.claim_waiting_trial(storage, "s") for _ in range(3)]
    assert claimed[2] is None and len(set(claimed[:2])) == 2


def test_a_second_trial_of_a_seed_is_skipped() -> None:
    study = optuna.create_study()
    plan = {"search": False, "seeds": [0, 1], "n_trials": 2}
    for seed in (0, 1, 0):
        study.enqueue_trial({}, user_attrs={"seed": seed})
    first, second, again = study.get_trials()
    assert sweep_study.skip_reason(again, study.get_trials(), plan) == "seed 0 is trial 0's"
    assert sweep_study.skip_reason(first, study.get_trials(), plan) == ""
    assert sweep_study.skip_reason(second, study.get_trials(), plan) == ""
    search = {"search": True, "seeds": [0], "n_trials": 2}
    assert sweep_study.skip_reason(again, study.get_trials(), search) == "the study's 2 trials are taken"


def test_the_median_pruner_stops_a_curve_worse_than_the_median() -> None:
    eval_freq = 100
    study = optuna.create_study(pruner=sweep_pruning.make_pruner("median", eval_freq))
    dist = {"x": FloatDistribution(0.0, 1.0)}
    for k in range(sweep_pruning.PRUNER_STARTUP_TRIALS):  # three finished curves: 0.8, 0.7 at each step
        study.add_trial(optuna.trial.create_trial(
            params={"x": 0.5}, distributions=dist, value=0.6,
            intermediate_values={100: 0.8 + 0.01 * k, 200: 0.7 + 0.01 * k}))  # fmt: skip

    def evaluation(trial: optuna.Trial, step: int, peak: float, total: int = 1000) -> bool:
        callback = sweep_pruning.PruneOnEvaluation(trial)
        callback.parent = SimpleNamespace(last_mean_peak_R=peak, num_timesteps=step,
                                          last_mean_reward=0.0, eval_freq=eval_freq)  # fmt: skip
        callback.model = SimpleNamespace(_total_timesteps=total, n_envs=1)
        return callback._on_step()

    worse = study.ask()
    assert evaluation(worse, 100, 0.95)  # the first evaluation is warm-up: never pruned
    callback_continues = evaluation(worse, 200, 0.75)  # above the median 0.71: pruned
    assert not callback_continues
    better = study.ask()
    assert evaluation(better, 100, 0.9)
    assert evaluation(better, 200, 0.705)  # below the median: goes on
    assert study.get_trials()[3].intermediate_values == {100: 0.95, 200: 0.75}  # reported
    # at the budget's last evaluation nothing is saved by pruning: the trial completes
    last = study.ask()
    assert evaluation(last, 100, 0.95, total=200)
    assert evaluation(last, 200, 0.75, total=200)


def test_search_space_sample_and_its_train_command() -> None:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    trial = study.ask()
    base = {"policy_kwargs": "dict(net_arch=[64, 64], log_std_init=-1.0)", "n_steps": 256}
    params = sweep_space.sample_hyperparams(trial, "ppo", 2, base, fixed={"gamma": 0.9})
    assert "gamma" not in params and "gamma" not in trial.params
    assert params["batch_size"] <= params["n_steps"] * 2
    from agents.learning.hyperparams import parse_key_values, policy_kwargs_from

    kwargs = policy_kwargs_from(params["policy_kwargs"])
    assert kwargs["log_std_init"] == -1.0
    assert kwargs["net_arch"] == sweep_space.NET_ARCHS[trial.params["net_arch"]]
    import shlex

    flag = shlex.split(sweep_space.hyperparams_flag(params))
    assert flag[0] == "--hyperparams"
    assert parse_key_values(flag[1:], "--hyperparams") == params  # train.py reads it back
    sac = sweep_space.sample_hyperparams(optuna.create_study().ask(), "sac", 1)
    assert sac["gradient_steps"] == sac["train_freq"]


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_a_dead_workers_trial_is_queued_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import time

    monkeypatch.setattr(sweep_storage, "HEARTBEAT_INTERVAL_S", 1)
    monkeypatch.setattr(sweep_storage, "GRACE_PERIOD_S", 1)
    config = sweep_config.SweepConfig(algo="ppo", env_id="TruckRoll-v0", study="s", seeds=[7])
    storage = sweep_storage.open_storage(sweep_storage.parse_storage(None, tmp_path, "s"))
    study = sweep_study.join_study(storage, config)
    trial_id = sweep_study.claim_waiting_trial(storage, "s")
    storage.record_heartbeat(trial_id)  # one beat, then the worker "dies"
    time.sleep(2.5)
    optuna.storages.fail_stale_trials(study)
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL, TrialState.WAITING]
    retry = study.get_trials()[1]
    assert retry.user_attrs["seed"] == 7
    assert sweep_study.skip_reason(retry, study.get_trials(), study.user_attrs[sweep_study.PLAN_KEY]) == ""
