"""Every policy on the scenario set of the causal and preview bounds, per track, against its bound.

``python -m agents.evaluation RUN [RUN ...] --tracks BOUNDS_JSON`` runs the checkpoints and each
track's baselines on the scenario set that ``python -m agents.bounds preview --out DIR`` solved
(:func:`scenario_cases` redraws it), and tabulates each mean peak against the track's bound (the
causal one for ``TruckRoll-v0``, the 1 s preview one for ``TruckRollPreview-v0``) and the
clairvoyant one; a configuration's seeds are pooled (:mod:`agents.evaluation.seeds`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.evaluation.evaluate import evaluate, summarise
from agents.evaluation.seeds import run_info, seed_statistics
from agents.evaluation.suite import Case
from truckroll_env import PREVIEW_SECONDS
from truckroll_env import simulation as sim


def scenario_cases(n: int, seed: int, speed_kmh: float) -> tuple[Case, ...]:
    """The cases of a scenario set of the bounds: ``n`` draws of the env's own distribution at
    ``speed_kmh`` and the mirror image of each, exactly as ``python -m agents.bounds preview
    --scenarios n --seed seed --speed-kmh speed_kmh`` draws them (the bound is over this set)."""
    from agents.bounds.scenarios import draw_scenarios, env_draw

    steps = sim.episode_steps()
    scenarios = draw_scenarios(n, seed, steps, env_draw(speed_kmh), both_directions=True)
    cases = []
    for label, source in zip(scenarios.labels, scenarios.sources, strict=True):
        assert source is not None  # env draws and their mirrors: the env replays each
        case_seed, options = source
        cases.append(Case(label, case_seed, extra_options=tuple(options.items())))
    return tuple(cases)


#: per track: its env arguments, its bound's preview (s), the baselines that may run on it
TRACK_BOUNDS: dict[str, tuple[float, tuple[str, ...]]] = {
    "TruckRoll-v0": (0.0, ("zero", "lqr", "lqr_ff", "mpc")),
    "TruckRollPreview-v0": (PREVIEW_SECONDS, ("lqr_ff", "lqr_preview", "mpc_preview")),
    # the causal track observed through noisy sensors (no side slip): the causal bound still holds
    "TruckRoll-v0, sensors": (0.0, ("zero", "lqg_ff")),
}
#: the env arguments of each track of TRACK_BOUNDS
TRACK_KWARGS: dict[str, dict[str, Any]] = {
    "TruckRoll-v0": {},
    "TruckRollPreview-v0": {"steering_preview": PREVIEW_SECONDS},
    "TruckRoll-v0, sensors": {"observation": "sensors"},
}


def evaluate_tracks(
    paths: Sequence[str],
    cases: Sequence[Case],
    bounds: dict[str, Any],
    trusted: bool = False,
    baselines: dict[str, tuple[str, ...]] | None = None,
    jobs: int | None = None,
) -> list[dict[str, Any]]:
    """Every policy on the scenario set, per track, against that track's bound.

    :param paths: checkpoints; each runs on the track it was trained on (its steering preview).
    :param cases: the scenario set (:func:`scenario_cases`).
    :param bounds: what ``python -m agents.bounds preview --out DIR`` wrote (its JSON).
    :param baselines: per track the baselines to run (default: those of :data:`TRACK_BOUNDS`).
    :param jobs: worker processes for the episodes (``None``: every core;
        :func:`agents.evaluation.evaluate.evaluate`).
    :return: one row per track and policy: mean peak, ratios to the track's bound (relaxed
        relief: the valid floor; relief shut beside it) and to the clairvoyant one.
    """
    from agents.learning.checkpoint import CheckpointPolicy

    def bound(preview: float | None, relax: bool) -> float:
        for b in bounds["bounds"]:
            if b["preview_s"] == preview and b["relax_relief"] == relax:
                return float(b["mean_peak"])
        return float("nan")

    checkpoints = [CheckpointPolicy(p, trusted=trusted) for p in paths]
    rows: list[dict[str, Any]] = []
    for track, (preview, names) in TRACK_BOUNDS.items():
        names = names if baselines is None else baselines.get(track, ())
        kwargs = dict(TRACK_KWARGS[track])
        learned = [c for c in checkpoints
                   if bool(c.env_kwargs.get("steering_preview")) == bool(preview)
                   and c.env_kwargs.get("observation", "state")
                   == kwargs.get("observation", "state")]  # fmt: skip
        results = evaluate([*learned, *names], cases, kwargs, jobs=jobs)
        groups = seed_statistics([run_info(c) for c in learned], results) if len(learned) > 1 else []
        for g in groups:  # a configuration's seeds, pooled: mean [95 % CI] over seeds
            if g.n_seeds < 2:
                continue
            rs = [r for r in results if r.policy in g.policies]
            relaxed, strict = bound(preview, True), bound(preview, False)
            clair = bound(None, True) if np.isfinite(bound(None, True)) else bound(None, False)
            rows.append({
                "track": track, "policy": f"{g.group}, {g.n_seeds} seeds", "mean_peak_R": g.mean,
                "mean_peak_R_ci": list(g.mean_ci), "vs_track_bound": g.mean / relaxed,
                "vs_track_bound_relief_shut": g.mean / strict, "vs_clairvoyant": g.mean / clair,
                "rollovers": sum(r.rollover for r in rs),
                "stop_contact_steps": int(sum(r.violation_steps for r in rs)),
                "relief_steps": int(sum(r.relief_steps for r in rs)),
            })  # fmt: skip
        for row in summarise(results):
            rs = [r for r in results if r.policy == row["policy"]]
            relaxed, strict = bound(preview, True), bound(preview, False)
            clair = bound(None, True) if np.isfinite(bound(None, True)) else bound(None, False)
            rows.append({
                "track": track, "policy": row["policy"], "mean_peak_R": row["mean_peak_R"],
                "vs_track_bound": row["mean_peak_R"] / relaxed,
                "vs_track_bound_relief_shut": row["mean_peak_R"] / strict,
                "vs_clairvoyant": row["mean_peak_R"] / clair,
                "rollovers": row["rollovers"],
                "stop_contact_steps": int(sum(r.violation_steps for r in rs)),
                "relief_steps": row["relief_steps"],
            })  # fmt: skip
        relaxed, strict = bound(preview, True), bound(preview, False)
        clair = bound(None, True) if np.isfinite(bound(None, True)) else bound(None, False)
        for label, value in (("track bound (relaxed relief)", relaxed),
                             ("track bound (relief shut)", strict),
                             ("clairvoyant", clair)):  # fmt: skip
            if not np.isfinite(value):
                continue  # a form the bounds file does not hold
            rows.append({"track": track, "policy": label, "mean_peak_R": value,
                         "vs_track_bound": value / relaxed,
                         "vs_track_bound_relief_shut": value / strict,
                         "vs_clairvoyant": value / clair, "rollovers": "-",
                         "stop_contact_steps": "-", "relief_steps": "-"})  # fmt: skip
    return rows


def tracks_table(rows: Sequence[dict[str, Any]]) -> str:
    """The per-track table as markdown."""
    head = ("| track | policy | mean peak abs(R) | / track bound | / track bound, relief shut | "
            "/ clairvoyant | rollovers | stop-contact steps | relief steps |")  # fmt: skip
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    def ratio(value: float) -> str:
        return f"{value:.2f}" if np.isfinite(value) else "-"

    for r in rows:
        ci = r.get("mean_peak_R_ci")
        peak = f"{r['mean_peak_R']:.3f}" + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")
        lines.append(
            f"| {r['track']} | {r['policy']} | {peak} | {ratio(r['vs_track_bound'])} | "
            f"{ratio(r['vs_track_bound_relief_shut'])} | {ratio(r['vs_clairvoyant'])} | "
            f"{r['rollovers']} | {r['stop_contact_steps']} | {r['relief_steps']} |"
        )
    return "\n".join(lines)
