"""The command line refuses what it cannot do: bad budgets and env counts (exit 2, one line
naming the flag), failed starts that leave no run folder, racing starts, SIGTERM, plots of cases
that did not run; and the modules import in one direction."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from agents.evaluation.__main__ import main as evaluate_main
from agents.learning import training
from agents.learning.formats import model_timesteps
from agents.learning.run_folder import next_run_folder, replay_buffer_path, vecnormalize_path
from agents.learning.training import RunSpec
from train import main as train_main

ROOT = Path(__file__).resolve().parents[2]
QUIET = ["--no-final-evaluation", "--verbose", "0", "--eval-freq", "0"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["-n", "0"], "argument -n/--n-timesteps: must be a positive integer, got 0"),
        (["-n", "-5"], "argument -n/--n-timesteps: must be a positive integer, got -5"),
        (["--n-envs", "0"], "argument --n-envs: must be a positive integer, got 0"),
        (["-n", "ten"], "argument -n/--n-timesteps: must be a positive integer, got 'ten'"),
    ],
)
def test_budget_and_env_count_must_be_positive(argv, message, tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        train_main([*argv, "-f", str(tmp_path)])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == f"train.py: error: {message}"
    assert not any(tmp_path.iterdir())


def test_the_api_refuses_them_too() -> None:
    with pytest.raises(ValueError, match="n_timesteps must be a positive integer, got 0"):
        RunSpec(n_timesteps=0)
    with pytest.raises(ValueError, match="n_envs must be a positive integer, got -1"):
        RunSpec(n_envs=-1)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--env-kwargs", "no_such_argument:1"], "bad --env-kwargs {'action_mode': "),
        (["--hyperparams", "no_such_key:1"], "bad hyperparameter for sac"),
        (["-i", "no/such/run"], "checkpoint 'no/such/run' not found (-i)"),
        (["--env", "NoSuchEnv-v0"], "unknown env id 'NoSuchEnv-v0' (--env)"),
        (["--env", "Pendulum-v1"], "--vec-env batched needs a TruckRoll env (TruckRoll-v0, TruckRollPreview-v0, TruckRollTandem-v0), got 'Pendulum-v1'"),
        (["--hyperparams", "residual:{'base': 'pid'}"], "unknown baseline"),
    ],
)
def test_a_failed_start_leaves_no_run_folder(argv, message, tmp_path: Path, capsys) -> None:
    assert train_main(["-n", "100", "-f", str(tmp_path), *QUIET, *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and len(err.splitlines()) == 1
    assert list(tmp_path.rglob("*")) == []


def test_racing_starts_never_share_a_folder(tmp_path: Path, monkeypatch) -> None:
    # the race, made certain: another run claims _1 and _2 between this one's look and its mkdir
    listing = Path.iterdir

    def stale_listing(self: Path):
        entries = list(listing(self))
        for n in (1, 2):
            (tmp_path / "sac" / f"TruckRoll-v0_{n}").mkdir(exist_ok=True)
        return iter(entries)

    monkeypatch.setattr(Path, "iterdir", stale_listing)
    assert next_run_folder(tmp_path, "sac", "TruckRoll-v0").name == "TruckRoll-v0_3"
    monkeypatch.undo()
    # and eight threads released at once take eight different folders
    barrier, claimed = threading.Barrier(8), []

    def start() -> None:
        barrier.wait()
        claimed.append(next_run_folder(tmp_path, "ppo", "TruckRoll-v0").name)

    threads = [threading.Thread(target=start) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(claimed, key=lambda n: int(n.rsplit("_", 1)[1])) == [
        f"TruckRoll-v0_{n}" for n in range(1, 9)
    ]


SIGTERM_AT_200 = """
import os, signal, sys
from agents.learning import training
from train import main

step = training.RolloverMetrics._on_step
def on_step(self):
    if self.num_timesteps == 200:  # what timeout or a scheduler sends
        os.kill(os.getpid(), signal.SIGTERM)
    return step(self)
training.RolloverMetrics._on_step = on_step
sys.exit(main(sys.argv[1:]))
"""


def test_sigterm_saves_like_ctrl_c(tmp_path: Path) -> None:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", SIGTERM_AT_200, "-n", "100000", "-f", str(tmp_path), *QUIET,
         "--hyperparams", "learning_starts:50", "batch_size:16", "buffer_size:2000"],
        cwd=ROOT, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "interrupted: saving the model" in done.stderr
    final = tmp_path / "sac" / "TruckRoll-v0_1" / "TruckRoll-v0.zip"
    assert model_timesteps(final) == 200
    assert vecnormalize_path(final).is_file() and replay_buffer_path(final).is_file()


def test_evaluation_plots_only_the_cases_that_ran(tmp_path: Path, capsys) -> None:
    assert evaluate_main(["--cases", "fishhook_80", "--baselines", "zero", "--out",
                          str(tmp_path)]) == 0  # fmt: skip
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["history_fishhook_80.png"]
    capsys.readouterr()
    assert evaluate_main(["--cases", "fishhook_80", "--baselines", "zero", "--out",
                          str(tmp_path), "--plot", "dlc_80"]) == 2  # fmt: skip
    assert capsys.readouterr().err == (
        "error: cannot plot dlc_80: not among the cases run (fishhook_80)\n"
    )


def test_modules_import_in_one_direction() -> None:
    """training -> evaluation -> checkpoint -> run folder -> formats, and never back."""
    code = """
import sys
def loaded(*names):
    return [n for n in names if n in sys.modules]
import agents.learning.formats
assert loaded("agents.learning.run_folder", "agents.learning.checkpoint",
              "agents.learning.training", "agents.evaluation.evaluate") == [], "formats"
import agents.learning.run_folder
assert loaded("agents.learning.checkpoint", "agents.learning.training",
              "agents.evaluation.evaluate") == [], "run folder"
import agents.learning.checkpoint
assert loaded("agents.learning.training", "agents.evaluation.evaluate") == [], "checkpoint"
import agents.evaluation.evaluate
assert loaded("agents.learning.training") == [], "evaluate"
"""
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert training.closing_comparison.__module__ == "agents.learning.runtime"
