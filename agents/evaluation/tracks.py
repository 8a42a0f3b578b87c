"""Every policy on the scenario set of the causal and preview bounds, per track, against its bound.

``python -m agents.evaluation RUN [RUN ...] --tracks BOUNDS_JSON`` runs the checkpoints and each
track's baselines on the scenario set that ``python -m agents.bounds preview --out DIR`` solved
(:func:`cases_from_bounds`: the env resets the JSON records, or :func:`scenario_cases` redraws an
older mirrored set), and tabulates each mean peak against the track's bound (the causal one for
``TruckRoll-v0``, the 1 s preview one for ``TruckRollPreview-v0``; relief valves shut, "inside
the physics"), the relaxed-relief floor where the JSON holds it, and the clairvoyant bound; a
configuration's seeds are pooled (:mod:`agents.evaluation.seeds`). The causal track's reference
is the bound on a tree of scenarios that share their start (``--set tree``, docs/oracle.md): on
such a set the first samples do not tell the future, so the causal bound means something.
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


def cases_from_bounds(bounds: dict[str, Any]) -> tuple[Case, ...]:
    """The scenario set of a bounds JSON as evaluation cases: the env reset of every scenario it
    records (``"cases"``), or, for an older mirrored set without them, :func:`scenario_cases`.

    :raises ValueError: if the JSON records no reset for some scenario (a transformed set the env
        cannot replay) or is neither.
    """
    recorded = bounds.get("cases")
    if recorded:
        if any(c is None for c in recorded):
            raise ValueError("the bounds' scenario set has scenarios the env cannot replay "
                             f"(set {bounds.get('set')!r}): use --set mirrored or tree")  # fmt: skip
        return tuple(Case(str(c["label"]), int(c["seed"]), extra_options=tuple(c["options"].items()))
                     for c in recorded)  # fmt: skip
    if bounds.get("set") != "mirrored":
        raise ValueError(f"the bounds JSON records no cases and its set is {bounds.get('set')!r}; "
                         "the per-track table needs a mirrored or a tree set")  # fmt: skip
    return scenario_cases(int(bounds["scenarios"]), int(bounds["seed"]), float(bounds["speed_kmh"]))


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
    :return: one row per track and policy: mean peak, ratios to the track's bound (relief
        valves shut: inside the physics), to its relaxed-relief floor (NaN where the JSON does not
        hold it) and to the clairvoyant bound (relief shut where held).
    """
    from agents.learning.checkpoint import CheckpointPolicy

    def bound(preview: float | None, relax: bool) -> float:
        for b in bounds["bounds"]:
            if b["preview_s"] == preview and b["relax_relief"] == relax:
                return float(b["mean_peak"])
        return float("nan")

    def references(preview: float) -> tuple[float, float, float]:
        clair = bound(None, False) if np.isfinite(bound(None, False)) else bound(None, True)
        return bound(preview, True), bound(preview, False), clair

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
            relaxed, strict, clair = references(preview)
            rows.append({
                "track": track, "policy": f"{g.group}, {g.n_seeds} seeds", "mean_peak_R": g.mean,
                "mean_peak_R_ci": list(g.mean_ci), "vs_track_bound": g.mean / strict,
                "vs_track_floor": g.mean / relaxed, "vs_clairvoyant": g.mean / clair,
                "rollovers": sum(r.rollover for r in rs),
                "stop_contact_steps": int(sum(r.violation_steps for r in rs)),
                "relief_steps": int(sum(r.relief_steps for r in rs)),
            })  # fmt: skip
        for row in summarise(results):
            rs = [r for r in results if r.policy == row["policy"]]
            relaxed, strict, clair = references(preview)
            rows.append({
                "track": track, "policy": row["policy"], "mean_peak_R": row["mean_peak_R"],
                "vs_track_bound": row["mean_peak_R"] / strict,
                "vs_track_floor": row["mean_peak_R"] / relaxed,
                "vs_clairvoyant": row["mean_peak_R"] / clair,
                "rollovers": row["rollovers"],
                "stop_contact_steps": int(sum(r.violation_steps for r in rs)),
                "relief_steps": row["relief_steps"],
            })  # fmt: skip
        relaxed, strict, clair = references(preview)
        for label, value in (("track bound (relief shut)", strict),
                             ("track floor (relaxed relief)", relaxed),
                             ("clairvoyant", clair)):  # fmt: skip
            if not np.isfinite(value):
                continue  # a form the bounds file does not hold
            rows.append({"track": track, "policy": label, "mean_peak_R": value,
                         "vs_track_bound": value / strict,
                         "vs_track_floor": value / relaxed,
                         "vs_clairvoyant": value / clair, "rollovers": "-",
                         "stop_contact_steps": "-", "relief_steps": "-"})  # fmt: skip
    return rows


def tracks_table(rows: Sequence[dict[str, Any]]) -> str:
    """The per-track table as markdown."""
    head = ("| track | policy | mean peak abs(R) | / track bound (relief shut) | "
            "/ track floor (relaxed relief) | / clairvoyant | rollovers | stop-contact steps | "
            "relief steps |")  # fmt: skip
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    def ratio(value: float) -> str:
        return f"{value:.2f}" if np.isfinite(value) else "-"

    for r in rows:
        ci = r.get("mean_peak_R_ci")
        peak = f"{r['mean_peak_R']:.3f}" + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")
        lines.append(
            f"| {r['track']} | {r['policy']} | {peak} | {ratio(r['vs_track_bound'])} | "
            f"{ratio(r['vs_track_floor'])} | {ratio(r['vs_clairvoyant'])} | "
            f"{r['rollovers']} | {r['stop_contact_steps']} | {r['relief_steps']} |"
        )
    return "\n".join(lines)
