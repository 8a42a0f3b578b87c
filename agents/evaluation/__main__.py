"""``python -m agents.evaluation RUN_OR_CHECKPOINT [MORE ...] [--out DIR] [--cases dlc_80 ...]``:
checkpoints against the baselines on the fixed suite (:mod:`agents.evaluation.evaluate`), or with
``--tracks BOUNDS_JSON`` per track on the bounds' scenario set (:mod:`agents.evaluation.tracks`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.evaluation.evaluate import (
    BASELINES,
    check_jobs,
    default_jobs,
    evaluate_paths,
    progress_wanted,
)
from agents.evaluation.seeds import BOOTSTRAP_SEED, N_RESAMPLES
from agents.evaluation.suite import suite
from agents.evaluation.tracks import cases_from_bounds, evaluate_tracks, tracks_table
from agents.learning.formats import TRUST_FLAG
from agents.learning.hyperparams import parse_key_values
from agents.learning.run_folder import BEST_MODEL, MODEL_CHOICES

DEFAULT_PLOT = "dlc_80"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.evaluation",
        description="Evaluate checkpoints against the baselines on the fixed suite: honest "
        "numbers, side by side."
    )
    parser.add_argument("checkpoints", nargs="*", help="run folders or model zip files")
    parser.add_argument("--out", type=Path, default=None, help="folder for CSV, JSON and plots")
    parser.add_argument("--cases", nargs="*", default=None, help="a subset of the suite's cases")
    parser.add_argument(
        "--baselines", nargs="*", default=list(BASELINES), help="baselines to include"
    )
    parser.add_argument("--plot", nargs="*", default=None,
                        help=f"cases to plot (needs --out; default: {DEFAULT_PLOT} if it runs, "
                             "else the first case run)")  # fmt: skip
    parser.add_argument("--env-kwargs", nargs="*", default=None, help="plant arguments, key:value")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--model", choices=MODEL_CHOICES, default="best",
                        help=f"which model of a run folder: best ({BEST_MODEL}, the best "
                             "evaluation during training; the default) or final (the model at "
                             "the end of training)")  # fmt: skip
    parser.add_argument(TRUST_FLAG, action="store_true",
                        help="also read pickles (statistics older runs pickled, pickled zip fields): a "
                             "pickle can run code, so only for checkpoints you trust")  # fmt: skip
    parser.add_argument("--resamples", type=int, default=N_RESAMPLES,
                        help="bootstrap resamples of the intervals over seeds")
    parser.add_argument("--bootstrap-seed", type=int, default=BOOTSTRAP_SEED,
                        help="seed of the bootstrap resamples")
    parser.add_argument("--tracks", type=Path, default=None, metavar="BOUNDS_JSON",
                        help="instead of the suite: every policy on the scenario set of the "
                             "bounds in BOUNDS_JSON (what `python -m agents.bounds preview --out "
                             "DIR` writes), per track, with its ratio to the track's bound")  # fmt: skip
    parser.add_argument("-j", "--jobs", type=int, default=None, metavar="N",
                        help="worker processes for the episodes (default: every core, here "
                             f"{default_jobs()}); the results are the serial run's")  # fmt: skip
    parser.add_argument("--no-progress", dest="progress", action="store_const", const=False,
                        default=None, help="no progress bar on stderr (default: one when stderr "
                                           "is a terminal)")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        check_jobs(args.jobs)
    except ValueError as exc:
        parser.error(str(exc).replace("jobs", "-j/--jobs", 1))
    if args.tracks is not None:
        try:
            bounds = json.loads(args.tracks.read_text())
            cases = cases_from_bounds(bounds)
            rows = evaluate_tracks(args.checkpoints, cases, bounds, trusted=args.trust_checkpoint,
                                   jobs=args.jobs)  # fmt: skip
        except (OSError, KeyError, json.JSONDecodeError) as exc:
            print(f"error: cannot read the bounds {args.tracks}: {exc}", file=sys.stderr)
            return 2
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        kind = (f"a tree of {bounds['branches']} {bounds['manoeuvre']} branches"
                if bounds.get("set") == "tree" else f"set {bounds.get('set')}")  # fmt: skip
        print(f"{len(cases)} scenarios ({kind}) at {bounds['speed_kmh']:g} km/h (seed "
              f"{bounds['seed']})")  # fmt: skip
        print(tracks_table(rows))
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "tracks.json").write_text(json.dumps(rows, indent=2))
        return 0
    try:
        names = [c.name for c in suite(list(args.cases) if args.cases else None)]
        if args.plot is not None:
            plot = list(args.plot)
        else:  # plot only what runs
            plot = [DEFAULT_PLOT] if DEFAULT_PLOT in names else names[:1]
        evaluate_paths(
            args.checkpoints, out=args.out, cases=args.cases, baselines=args.baselines,
            plot_cases=plot if args.out else (),
            env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"), device=args.device,
            trusted=args.trust_checkpoint, progress=progress_wanted(args.progress, sys.stderr),
            n_resamples=args.resamples, bootstrap_seed=args.bootstrap_seed, model=args.model,
            jobs=args.jobs,
        )  # fmt: skip
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
