"""Train a valve-current policy on TruckRoll-v0 with Stable-Baselines3 (rl_zoo3's flags).

    python train.py --algo sac                      # the default budget: 12 min 18 s measured on 2 cores shared with one other job
    python train.py --algo ppo -n 200000 --seed 1 -tb runs/tb
    python train.py --algo sac -i logs/sac/TruckRoll-v0_1 -n 50000   # resume its latest save

A run writes ``logs/<algo>/TruckRoll-v0_<n>/``: the final model, ``best_model.zip``, checkpoints,
the normalisation statistics beside every model, ``config.yml``, ``evaluations.npz``, TensorBoard
logs (with the rollover metrics) and, at the end, the comparison of its best model with the
baselines on the evaluation suite (``evaluation/``), and ``TruckRoll-v0/`` with the files rl_zoo3's
``enjoy`` reads. The yml files are rl_zoo3's: ``python -m rl_zoo3.train --algo sac --env
TruckRoll-v0 --gym-packages truckroll_env -conf hyperparams/sac.yml`` trains on them too. Ctrl-C and SIGTERM save the model and exit
cleanly. Bad arguments exit with code 2 and one line naming what is wrong, leaving no run folder.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: python-control's lqr is steadier

import argparse  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from agents.learning.formats import TRUST_FLAG  # noqa: E402
from agents.learning.hyperparams import (  # noqa: E402
    ALGOS,
    LEARNERS,
    parse_key_values,
    positive_int,  # noqa: E402
)
from agents.learning.training import VEC_ENVS, RunSpec, train  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="train.py", description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="sac", choices=[*ALGOS, *LEARNERS],
                   help="RL algorithm (SB3, sb3-contrib), or apg: analytic policy gradients "
                        "through the simulator (agents.learning.apg), or bc | dagger: imitation "
                        "of the MPC (agents.learning.imitation)")  # fmt: skip
    p.add_argument("--env", default="TruckRoll-v0", help="environment id")
    p.add_argument("-n", "--n-timesteps", type=positive_int, default=None,
                   help="overrides the yml budget (resuming: this many more steps)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="random seed (training envs: seed + i)")
    p.add_argument("-f", "--log-folder", default="logs", help="root of the run folders")
    p.add_argument(
        "--eval-freq", type=int, default=10_000, help="evaluate every N steps (0: never)"
    )
    p.add_argument("--eval-episodes", type=int, default=10, help="episodes per evaluation")
    p.add_argument("--save-freq", type=int, default=-1, help="checkpoint every N steps (-1: never)")
    p.add_argument(
        "-tb", "--tensorboard-log", default=None, help="TensorBoard folder (default: in the run)"
    )
    p.add_argument("--hyperparams", nargs="*", default=None, metavar="KEY:VALUE",
                   help="override hyperparameters, e.g. learning_rate:0.001")  # fmt: skip
    p.add_argument("-conf", "--conf-file", default=None,
                   help="a yml file instead of hyperparams/<algo>.yml (rl_zoo3's flag too)")
    p.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY:VALUE",
                   help="env arguments, e.g. randomize:True action_mode:'independent'")  # fmt: skip
    p.add_argument("--n-envs", type=positive_int, default=None, help="number of training envs")
    p.add_argument("--vec-env", default="batched", choices=list(VEC_ENVS), help="vec env type")
    p.add_argument("-i", "--trained-agent", default=None,
                   help="resume from this model, or a run folder's latest save")  # fmt: skip
    p.add_argument(TRUST_FLAG, action="store_true",
                   help="resuming may read pickles (statistics and buffers older runs pickled, pickled zip "
                        "fields): a pickle can run code, so only for checkpoints you trust")  # fmt: skip
    p.add_argument("--device", default="cpu", help="torch device")
    shown = p.add_mutually_exclusive_group()
    shown.add_argument("-P", "--progress", dest="progress", action="store_const", const=True,
                       default=None, help="show progress bars even when not on a terminal "
                                          "(default: only on a terminal)")  # fmt: skip
    shown.add_argument("--no-progress", dest="progress", action="store_const", const=False,
                       help="no progress bars, not even on a terminal")  # fmt: skip
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 is steadiest here)")
    p.add_argument("--no-final-evaluation", action="store_true",
                   help="skip the comparison with the baselines at the end")  # fmt: skip
    p.add_argument("--verbose", type=int, default=1, help="SB3 verbosity")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        spec = RunSpec(
            algo=args.algo, env_id=args.env, n_timesteps=args.n_timesteps, seed=args.seed,
            log_folder=args.log_folder, eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes, save_freq=args.save_freq,
            tensorboard_log=args.tensorboard_log,
            hyperparams=parse_key_values(args.hyperparams, "--hyperparams"),
            conf_file=args.conf_file, env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"),
            n_envs=args.n_envs, vec_env=args.vec_env, trained_agent=args.trained_agent,
            device=args.device, progress=args.progress, threads=args.threads,
            final_evaluation=not args.no_final_evaluation, verbose=args.verbose,
            trust_checkpoint=args.trust_checkpoint,
        )  # fmt: skip
        run = train(spec)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"run folder: {run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
