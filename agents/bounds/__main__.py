"""``python -m agents.bounds``: the clairvoyant bound of one case, and
``python -m agents.bounds preview ...``: the causal and preview bounds of a scenario set.

The bound on the evaluation suite's cases is an evaluation's:
``python -m agents.evaluation.baselines bound`` (:mod:`agents.evaluation.baselines.bound`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from agents.bounds.clairvoyant import clairvoyant_bound, simulate_actions
from agents.bounds.lp import check_positive
from agents.bounds.preview import (
    DEFAULT_PREVIEWS_S,
    PreviewBoundResult,
    format_table,
    plot_bounds,
    preview_bound,
)
from agents.bounds.scenarios import (
    TREE_BRANCH_FIELDS,
    draw_scenarios,
    env_draw,
    library_scenarios,
    tree_scenarios,
)
from truckroll_env import simulation as sim
from truckroll_env.units import DEG


def _episode_from_env(
    config: sim.EnvConfig, manoeuvre: str, speed_kmh: float, amplitude_deg: float, seed: int
) -> sim.Episode:
    rng = np.random.default_rng(seed)
    options = {"manoeuvre": manoeuvre, "speed_kmh": speed_kmh, "amplitude_deg": amplitude_deg}
    return sim.draw_episode(config, rng, options)


def main(argv: list[str] | None = None) -> None:
    """CLI: the bound of one case next to zero current."""
    parser = argparse.ArgumentParser(
        prog="python -m agents.bounds", description="The clairvoyant bound of one manoeuvre."
    )
    parser.add_argument("--manoeuvre", default="dlc")
    parser.add_argument("--speed-kmh", type=float, default=80.0)
    parser.add_argument("--amplitude-deg", type=float, default=2.2)
    parser.add_argument("--dt", type=float, default=sim.DEFAULT_DT, help="control period (s)")
    parser.add_argument("--seconds", type=float, default=sim.EPISODE_SECONDS, help="horizon (s)")
    parser.add_argument("--seed", type=int, default=0, help="seed (only random manoeuvres use it)")
    parser.add_argument("--no-travel-limit", action="store_true")
    args = parser.parse_args(argv)
    try:
        config = sim.EnvConfig(dt=args.dt)
        seconds = check_positive("seconds", args.seconds)
        steps = int(round(seconds / config.dt))
        episode = _episode_from_env(
            config, args.manoeuvre, args.speed_kmh, args.amplitude_deg, args.seed
        )
        result = clairvoyant_bound(episode, config, steps, travel_limit=not args.no_travel_limit)
    except (ValueError, RuntimeError) as exc:
        parser.exit(2, f"error: {exc}\n")
    zero = simulate_actions(episode, config, None, steps)
    lift = "  (lifts a wheel)" if zero.peak >= 1.0 else ""
    limit = "none" if result.susp_roll_max is None else f"{result.susp_roll_max / DEG:.1f} deg"
    print(
        f"{args.manoeuvre} at {args.speed_kmh:g} km/h, {args.amplitude_deg:g} deg, "
        f"dt {config.dt:g} s, {steps} steps; travel limit {limit}\n"
        f"  zero current peak |R|     {zero.peak:.4f}{lift}\n"
        f"  clairvoyant bound peak |R| {result.peak:.4f}  ({result.peak / zero.peak:.1%} of zero)\n"
        f"  LP: {result.n_variables} variables, {result.n_equalities} equalities, "
        f"{result.n_inequalities} inequalities; build {result.build_time:.2f} s, "
        f"solve {result.solve_time:.2f} s ({result.message})\n"
        f"  optimum: peak body roll {result.peak_body_roll / DEG:.2f} deg, peak suspension roll "
        f"{result.peak_susp_roll / DEG:.2f} deg, peak |dP| "
        f"{np.abs(result.pressures).max() / 1e6:.2f} MPa, r.m.s. action "
        f"{math.sqrt(float(np.mean(result.actions**2))):.3f}"
    )


def _jsonable(options: dict) -> dict:
    """Reset options as JSON values (a shape dataclass as the mapping of its fields)."""
    import dataclasses

    return {key: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
            for key, v in options.items()}  # fmt: skip


def _parse_preview(text: str) -> float:
    if text.lower() in ("inf", "infinity"):
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"preview must be seconds >= 0 or 'inf', got {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"preview must be seconds >= 0 or 'inf', got {text!r}")
    return value


def preview_main(argv: Sequence[str] | None = None) -> int:
    """CLI: the value-of-preview table and figure on a scenario set drawn at one speed."""
    parser = argparse.ArgumentParser(
        prog="python -m agents.bounds preview",
        description="The causal and preview bounds on a scenario set at one speed.",
    )
    parser.add_argument("--preview-s", type=_parse_preview, nargs="+",
                        default=list(DEFAULT_PREVIEWS_S), help="previews T (s), or inf")  # fmt: skip
    parser.add_argument("--scenarios", type=int, default=15,
                        help="scenarios drawn (the mirrored set holds twice as many)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--speed-kmh", type=float, default=80.0)
    parser.add_argument("--seconds", type=float, default=sim.EPISODE_SECONDS, help="horizon (s)")
    parser.add_argument("--dt", type=float, default=sim.DEFAULT_DT, help="control period (s)")
    parser.add_argument("--set", choices=("drawn", "mirrored", "library", "tree"),
                        default="mirrored",
                        help="drawn: env draws, random onset and direction; mirrored: the same "
                        "plus every scenario's mirror image (solved by symmetry, half the LP); "
                        "library: 5 manoeuvres x onsets 1, 2, 3 s x both directions; tree: "
                        "--branches futures of one first turn (--manoeuvre), both directions")  # fmt: skip
    parser.add_argument("--branches", type=int, default=8,
                        help="tree: the futures of the shared first turn (the set holds twice "
                             "as many scenarios: each and its mirror image)")  # fmt: skip
    parser.add_argument("--manoeuvre", choices=tuple(TREE_BRANCH_FIELDS), default="dlc",
                        help="tree: the manoeuvre whose second part branches")  # fmt: skip
    parser.add_argument("--force-substeps", type=int, default=None,
                        help="relaxed form: sub-steps of its mean pressures (default "
                             "agents.bounds.lp.FORCE_SUBSTEPS)")  # fmt: skip
    parser.add_argument("--form", choices=("both", "strict", "relaxed"), default="both")
    parser.add_argument("--out", type=Path, default=None, help="directory for the figure")
    args = parser.parse_args(argv)
    try:
        config = sim.EnvConfig(dt=args.dt)
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise ValueError(f"--seconds must be positive, got {args.seconds!r}")
        steps = int(round(args.seconds / config.dt))
        if args.set == "library":
            scenarios = library_scenarios(args.speed_kmh, steps, dt=config.dt)
        elif args.set == "tree":
            scenarios = tree_scenarios(args.branches, args.seed, args.speed_kmh, steps,
                                       args.manoeuvre, dt=config.dt)  # fmt: skip
        else:
            draw = env_draw(args.speed_kmh, dt=config.dt)
            scenarios = draw_scenarios(args.scenarios, args.seed, steps, draw,
                                       both_directions=args.set == "mirrored")  # fmt: skip
        use_mirror = args.set != "drawn"
        kind = f"tree of {args.branches} {args.manoeuvre} branches" if args.set == "tree" else args.set
        title = (f"{scenarios.n_scenarios} scenarios ({kind}, seed {args.seed}) at "
                 f"{args.speed_kmh:g} km/h, {steps} steps of {config.dt:g} s")  # fmt: skip
        extra = {} if args.force_substeps is None else {"force_substeps": args.force_substeps}
        print(title, flush=True)
        t0 = time.perf_counter()
        forms = {"both": (False, True), "strict": (False,), "relaxed": (True,)}[args.form]
        results: dict[bool, list[PreviewBoundResult]] = {relax: [] for relax in forms}
        for T in args.preview_s:
            for relax in forms:
                r = preview_bound(scenarios, config, T, use_mirror=use_mirror, relax_relief=relax,
                                  **(extra if relax else {}))  # fmt: skip
                results[relax].append(r)
                print(f"  T = {r.preview_s:g} s, {'relaxed' if relax else 'strict'} relief: "
                      f"{r.mean_peak:.4f} ({r.n_variables} columns, {r.n_equalities} + "
                      f"{r.n_inequalities} rows, solve {r.solve_time:.1f} s)", flush=True)  # fmt: skip
    except (ValueError, RuntimeError) as exc:
        parser.exit(2, f"error: {exc}\n")
    print(f"total {time.perf_counter() - t0:.0f} s")
    strict = results.get(False)
    relaxed = results.get(True)
    main_form = strict if strict is not None else relaxed
    assert main_form is not None
    print(format_table(main_form, relaxed if strict is not None else None))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        stem = f"preview_bound_{args.speed_kmh:g}"
        if args.set == "tree":
            stem = f"tree_bound_{args.manoeuvre}_{args.branches}_{args.speed_kmh:g}"
        path = args.out / f"{stem}.png"
        plot_bounds(main_form, relaxed if strict is not None else None, path, title)
        print(f"figure: {path}")
        # the numbers, for `python -m agents.evaluation RUN ... --tracks FILE`
        record = {
            "set": args.set, "scenarios": args.scenarios, "seed": args.seed,
            "speed_kmh": args.speed_kmh, "steps": steps, "dt": config.dt,
            "branches": args.branches if args.set == "tree" else None,
            "manoeuvre": args.manoeuvre if args.set == "tree" else None,
            # every scenario's env reset: the evaluation runs the policies on exactly these
            "cases": [None if src is None else {"label": label, "seed": src[0],
                                                "options": _jsonable(src[1])}
                      for label, src in zip(scenarios.labels, scenarios.sources, strict=True)],
            "bounds": [
                {"preview_s": None if math.isinf(r.preview_s) else r.preview_s,
                 "relax_relief": r.relax_relief, "mean_peak": r.mean_peak,
                 "columns": r.n_variables, "rows": r.n_equalities + r.n_inequalities,
                 "nodes": r.n_nodes, "solve_s": r.solve_time, "message": r.message}
                for form in results.values() for r in form
            ],
        }  # fmt: skip
        name = f"preview_bound_{args.speed_kmh:g}"
        if args.set == "tree":
            name = f"tree_bound_{args.manoeuvre}_{args.branches}_{args.speed_kmh:g}"
        json_path = args.out / f"{name}.json"
        json_path.write_text(json.dumps(record, indent=2))
        print(f"numbers: {json_path}")
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0] == "preview":
        sys.exit(preview_main(args[1:]))
    main(args)
