"""``python -m agents.learning.sweep``: one sweep worker (see :mod:`agents.learning.sweep`)."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: python-control's lqr is steadier

import argparse  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

import optuna  # noqa: E402
from optuna.trial import TrialState  # noqa: E402

import agents.learning.sweep as sweep_package  # noqa: E402
from agents.learning.hyperparams import ALGOS, parse_key_values, positive_int  # noqa: E402
from agents.learning.sweep.config import SweepConfig  # noqa: E402
from agents.learning.sweep.objective import VALIDATION_SEED_BASE  # noqa: E402
from agents.learning.sweep.pruning import PRUNERS  # noqa: E402
from agents.learning.sweep.report import best_command, report_runs, trials_table  # noqa: E402
from agents.learning.sweep.worker import run_worker, worker_id  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.learning.sweep",
                                description=sweep_package.__doc__.splitlines()[0])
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
