"""Results over seeds: checkpoints of one configuration grouped, with bootstrap confidence intervals.

``python -m agents.evaluation RUN [RUN ...]`` evaluates every checkpoint on the suite; this module
then groups the checkpoints trained with the same configuration (:func:`config_key`: the run's
``config.yml`` without its seed, its folder, its command and what does not change the learned
policy) and reports per group the number of seeds, the mean and the interquartile mean (IQM) of
the per-seed mean peak ``|R|`` over the suite, each with a 95 % bootstrap confidence interval.

The statistics (after Agarwal, Schwarzer, Castro, Courville and Bellemare, "Deep Reinforcement
Learning at the Edge of the Statistical Precipice", NeurIPS 2021, the rliable library):

* a seed's score is its mean peak ``|R|`` over the cases, every case weighted equally (the mean of
  its episodes on that case when a case holds several);
* the IQM is the mean of the middle half of the seeds' scores, ``scipy.stats.trim_mean(x, 0.25)``
  as rliable computes it (``floor(n / 4)`` scores cut at each end: with 5 seeds, the middle 3);
* the interval is a percentile bootstrap (rliable's default) of ``n_resamples`` resamples, drawn
  from an explicit seed. One resample draws the seeds with replacement (as many as there are) and
  then, for every drawn seed and every case, that seed's episodes on the case with replacement
  (as many as there are). The cases are the strata: they are never resampled, so every resample
  holds the whole suite, each case with its own weight. With one episode per case and seed (the
  suite's deterministic policies) the inner draw changes nothing and the interval measures the
  spread between training seeds only.

Where this departs from rliable's ``StratifiedBootstrap``: rliable draws the runs independently
for every task, which suits Atari, where run ``i`` of one game and run ``i`` of another are
separate trainings. Here one training seed is evaluated on every case, so a seed that is poor is
poor on most cases; drawing the seeds independently per case would break that correlation and
give too narrow an interval. Whole seeds are drawn instead.

One seed gives no interval (NaN, with a note): a bootstrap of one seed cannot see the spread
between seeds. The issue's target asks for at least :data:`MIN_SEEDS` seeds; fewer get a note.
"""

from __future__ import annotations

import csv
import hashlib
import json
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from scipy.stats import trim_mean

from agents.learning.hyperparams import describe_run
from agents.learning.run_folder import BEST_MODEL, model_label

#: the resamples of the bootstrap (rliable's examples use 2000 to 50 000)
N_RESAMPLES = 2000
CONFIDENCE = 0.95
BOOTSTRAP_SEED = 0
#: the seeds the issue's targets ask for per configuration
MIN_SEEDS = 5
#: the fraction cut at each end for the interquartile mean
IQM_CUT = 0.25

#: ``config.yml`` ``args`` that do not change the learned policy (or are the seed, or the run
#: folder), left out of the configuration; every other field (unknown ones included) splits groups
IGNORED_ARGS = ("seed", "log_folder", "tensorboard_log", "device", "progress", "threads",
                "verbose", "trust_checkpoint", "conf_file", "final_evaluation", "save_freq",
                # the resolved values sit at the top level of config.yml
                "n_timesteps", "n_envs", "env_kwargs")  # fmt: skip
#: top-level ``config.yml`` entries left out: the command line (holds the seed) and the versions
IGNORED_TOP = ("command", "versions")


class Episode(Protocol):
    """What is read of an episode (:class:`agents.evaluation.evaluate.EpisodeResult`)."""

    policy: str
    case: str
    peak_R: float
    rollover: bool
    violation_steps: int


@dataclass(frozen=True)
class RunInfo:
    """One evaluated checkpoint: its policy name in the results, its run's config, its model.

    :param policy: the policy name of its episodes (``CheckpointPolicy.name``).
    :param config: its run's ``config.yml`` (empty: unknown, a group of its own).
    :param model: the model file's name (``best_model.zip``, the final model, ...): the best and
        the final model of one configuration are two policies.
    """

    policy: str
    config: Mapping[str, Any]
    model: str = BEST_MODEL

    @property
    def seed(self) -> int | None:
        seed = (self.config.get("args") or {}).get("seed")
        return int(seed) if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) else None


def run_info(checkpoint: Any) -> RunInfo:
    """The :class:`RunInfo` of a :class:`agents.learning.checkpoint.CheckpointPolicy`."""
    files = checkpoint.files
    return RunInfo(checkpoint.name, dict(files.config), files.model.name)


def _plain(value: Any) -> Any:
    """A JSON-comparable form: mappings sorted, sequences as lists, numbers as floats (so that
    ``1e5`` and ``100000`` from two YAML files compare equal)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, (bool, np.bool_)):
        return value if value is None else bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    return value


def config_key(info: RunInfo) -> dict[str, Any]:
    """What defines a configuration: ``config.yml`` without the seed, the run folder, the command
    and the settings of :data:`IGNORED_ARGS` (algo, env id, hyperparameters, env arguments,
    n_timesteps, n_envs, evaluation settings, ... remain), plus the model file's name. A run
    without ``config.yml`` is a configuration of its own (its policy name)."""
    config = dict(info.config)
    if not config:
        return {"unknown_config": info.policy, "model": info.model}
    key = {k: v for k, v in config.items() if k not in IGNORED_TOP and k != "args"}
    args = {k: v for k, v in (config.get("args") or {}).items() if k not in IGNORED_ARGS}
    # the yml's budget and env count, where config.yml holds the values the run resolved
    resolved = {k for k in ("n_timesteps", "n_envs") if config.get(k) is not None}
    hyperparams = {k: v for k, v in (config.get("hyperparams") or {}).items()
                   if k != "seed" and k not in resolved}  # fmt: skip
    key.update(args=args, hyperparams=hyperparams, model=info.model)
    return _plain(key)


def group_name(key: Mapping[str, Any]) -> str:
    """A readable, unique name: algo, env id, budget, model and a short hash of the whole key."""
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:6]
    if "unknown_config" in key:
        return f"{key['unknown_config']} #{digest}"
    args = key.get("args") or {}
    steps = key.get("n_timesteps")
    budget = f" {int(steps)} steps" if isinstance(steps, float) else ""
    model = model_label(str(key.get("model", "")))
    return f"{args.get('algo', '?')} {args.get('env_id', '?')}{budget} {model} #{digest}"


def group_title(info: RunInfo) -> str:
    """What a configuration is, in words, for a figure: :func:`agents.learning.hyperparams.describe_run` without
    the seed, its budget and which model (best or final), e.g. ``"PPO, residual on LQR-FF,
    causal, 2 M steps, best model"``."""
    if not info.config:
        return info.policy
    steps = info.config.get("n_timesteps")
    parts = [describe_run(info.config, seed=False)]
    if isinstance(steps, (int, float)) and not isinstance(steps, bool):
        parts.append(f"{steps / 1e6:g} M steps" if steps >= 1e5 else f"{int(steps)} steps")
    model = model_label(info.model)
    parts.append("best model" if model == model_label(BEST_MODEL) else f"model {model}")
    return ", ".join(parts)


def group_titles(groups: Mapping[str, Sequence[RunInfo]]) -> dict[str, str]:
    """Each group's :func:`group_title`; where two groups would read alike, with the short hash
    of its configuration (the one in its name) appended."""
    titles = {name: group_title(runs[0]) for name, runs in groups.items()}
    counts: dict[str, int] = {}
    for title in titles.values():
        counts[title] = counts.get(title, 0) + 1
    return {name: (f"{t} ({name.rsplit(' #', 1)[-1]})" if counts[t] > 1 and " #" in name else t)
            for name, t in titles.items()}  # fmt: skip


def group_runs(runs: Sequence[RunInfo]) -> dict[str, list[RunInfo]]:
    """The runs by configuration (:func:`config_key`), in the order they first appear."""
    groups: dict[str, list[RunInfo]] = {}
    for info in runs:
        groups.setdefault(group_name(config_key(info)), []).append(info)
    return groups


def interquartile_mean(values: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """The mean of the middle half along ``axis``: ``scipy.stats.trim_mean(values, 0.25)``."""
    return trim_mean(np.asarray(values, dtype=float), IQM_CUT, axis=axis)


def score_cells(episodes: Sequence[Episode], policies: Sequence[str]) -> tuple[np.ndarray, list[str]]:
    """The peaks of every policy (a seed) on every case, as an array ``(seeds, cases, k)``.

    ``k`` is the largest number of episodes of a seed on a case; missing ones are NaN.

    :raises ValueError: a policy without episodes, or one that lacks a case the others ran (the
        seeds of a group must be compared on the same suite).
    """
    cases = list(dict.fromkeys(e.case for e in episodes if e.policy in policies))
    cells: dict[tuple[str, str], list[float]] = {}
    for e in episodes:
        if e.policy in policies:
            cells.setdefault((e.policy, e.case), []).append(float(e.peak_R))
    for p in policies:
        missing = [c for c in cases if (p, c) not in cells]
        if len(missing) == len(cases):
            raise ValueError(f"policy {p!r} has no episodes")
        if missing:
            raise ValueError(f"policy {p!r} has no episode on case(s) {', '.join(missing)}; the "
                             "seeds of a group must run the same cases")  # fmt: skip
    k = max(len(v) for v in cells.values())
    out = np.full((len(policies), len(cases), k), np.nan)
    for i, p in enumerate(policies):
        for j, c in enumerate(cases):
            values = cells[(p, c)]
            out[i, j, : len(values)] = values
    return out, cases


def seed_scores(cells: np.ndarray) -> np.ndarray:
    """Each seed's score: the mean over cases of its mean peak on each case."""
    return np.nanmean(cells, axis=2).mean(axis=1)


def check_resamples(n_resamples: int) -> None:
    """:raises ValueError: ``n_resamples`` is not a positive integer (checked before an
        evaluation of minutes, not after it)."""
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, (int, np.integer)) or n_resamples < 1:
        raise ValueError(f"n_resamples must be a positive integer, got {n_resamples!r}")


def bootstrap_seed_scores(cells: np.ndarray, n_resamples: int = N_RESAMPLES,
                          seed: int = BOOTSTRAP_SEED) -> np.ndarray:  # fmt: skip
    """The seeds' scores of ``n_resamples`` resamples (module docstring): seeds drawn with
    replacement, then each drawn seed's episodes within every case. Shape ``(n_resamples, seeds)``.

    :param cells: peaks ``(seeds, cases, k)``, NaN-padded (:func:`score_cells`).
    :param seed: the seed of the generator (``numpy.random.default_rng``).
    """
    check_resamples(n_resamples)
    cells = np.asarray(cells, dtype=float)
    if cells.ndim != 3 or 0 in cells.shape:
        raise ValueError(f"cells must be a non-empty (seeds, cases, episodes) array, got shape "
                         f"{cells.shape}")  # fmt: skip
    counts = np.sum(np.isfinite(cells), axis=2)
    if (counts == 0).any():
        raise ValueError("cells: every seed needs at least one episode on every case")
    rng = np.random.default_rng(seed)
    n_seeds, n_cases, k = cells.shape
    drawn = rng.integers(0, n_seeds, size=(n_resamples, n_seeds))
    if k == 1:
        return cells[drawn, :, 0].mean(axis=2)
    # within each case: the drawn seed's own episodes, as many as it has, with replacement
    n = counts[drawn]  # (B, seeds, cases)
    episode = np.floor(rng.random((*n.shape, k)) * n[..., None]).astype(int)
    values = cells[drawn[..., None, None], np.arange(n_cases)[None, None, :, None], episode]
    used = np.arange(k) < n[..., None]
    return (np.where(used, values, 0.0).sum(axis=3) / n).mean(axis=2)


@dataclass
class GroupStats:
    """A configuration's results over its seeds (peaks are ``|R|``, dimensionless)."""

    group: str
    policies: list[str]
    seeds: list[int | None]
    scores: np.ndarray
    mean: float
    mean_ci: tuple[float, float]
    iqm: float
    iqm_ci: tuple[float, float]
    n_resamples: int
    note: str = ""
    confidence: float = CONFIDENCE
    per_seed: list[dict[str, Any]] = field(default_factory=list, repr=False)
    #: what the configuration is, in words (figures): :func:`group_titles`
    title: str = ""

    @property
    def n_seeds(self) -> int:
        return len(self.policies)


def group_stats(
    group: str,
    runs: Sequence[RunInfo],
    episodes: Sequence[Episode],
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
) -> GroupStats:
    """Mean and IQM of the seeds' scores with their percentile bootstrap intervals.

    :param confidence: the interval's coverage, in (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    check_resamples(n_resamples)
    policies = [r.policy for r in runs]
    if len(set(policies)) != len(policies):
        raise ValueError(f"group {group!r}: a policy appears twice ({policies})")
    cells, cases = score_cells(episodes, policies)
    scores = seed_scores(cells)
    nan = (float("nan"), float("nan"))
    notes = []
    if len(scores) < 2:
        notes.append("1 seed: no interval (the spread between seeds needs at least 2)")
        mean_ci = iqm_ci = nan
    else:
        boot = bootstrap_seed_scores(cells, n_resamples, seed)
        tail = 100 * (1 - confidence) / 2
        lo, hi = np.percentile(boot.mean(axis=1), [tail, 100 - tail])
        mean_ci = (float(lo), float(hi))
        lo, hi = np.percentile(interquartile_mean(boot, axis=1), [tail, 100 - tail])
        iqm_ci = (float(lo), float(hi))
        if len(scores) < MIN_SEEDS:
            notes.append(f"{len(scores)} seeds: fewer than {MIN_SEEDS}, the interval is rough")
    seeds = [r.seed for r in runs]
    repeated = sorted({s for s in seeds if s is not None and seeds.count(s) > 1})
    if repeated:
        notes.append(f"seed(s) {', '.join(map(str, repeated))} appear more than once")
    per_seed = []
    for i, r in enumerate(runs):
        rs = [e for e in episodes if e.policy == r.policy]
        per_seed.append({
            "group": group, "policy": r.policy, "seed": "" if r.seed is None else r.seed,
            "episodes": len(rs), "cases": len(cases), "mean_peak_R": float(scores[i]),
            "worst_peak_R": float(max(e.peak_R for e in rs)),
            "rollovers": int(sum(bool(e.rollover) for e in rs)),
            "violation_episodes": int(sum(e.violation_steps > 0 for e in rs)),
        })  # fmt: skip
    return GroupStats(group, policies, seeds, scores, float(scores.mean()), mean_ci,
                      float(interquartile_mean(scores)), iqm_ci, n_resamples, "; ".join(notes),
                      confidence, per_seed)  # fmt: skip


def seed_statistics(runs: Sequence[RunInfo], episodes: Sequence[Episode],
                    n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> list[GroupStats]:  # fmt: skip
    """:func:`group_stats` of every configuration among ``runs`` (:func:`group_runs`); every
    group is resampled from the same ``seed``."""
    groups = group_runs(runs)
    titles = group_titles(groups)
    stats = [group_stats(name, members, episodes, n_resamples, seed)
             for name, members in groups.items()]  # fmt: skip
    for g in stats:
        g.title = titles[g.group]
    return stats


def _value_ci(value: float, ci: tuple[float, float]) -> str:
    if not np.all(np.isfinite(ci)):
        return f"{value:.3f} (-)"
    return f"{value:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def seeds_table(groups: Sequence[GroupStats]) -> str:
    """The groups as markdown: seeds, mean and IQM of the per-seed mean peak with their CIs."""
    pct = f"{100 * (groups[0].confidence if groups else CONFIDENCE):g} %"
    lines = [f"| configuration | seeds | mean peak abs(R) [{pct} CI] | IQM peak abs(R) [{pct} CI] "
             "| per-seed range | note |", "|---|---|---|---|---|---|"]  # fmt: skip
    for g in groups:
        lines.append(f"| {g.group} | {g.n_seeds} | {_value_ci(g.mean, g.mean_ci)} | "
                     f"{_value_ci(g.iqm, g.iqm_ci)} | {g.scores.min():.3f}-{g.scores.max():.3f} | "
                     f"{g.note or '-'} |")  # fmt: skip
    return "\n".join(lines)


def write_seed_outputs(groups: Sequence[GroupStats], out: Path,
                       baselines: Mapping[str, float] | None = None) -> None:  # fmt: skip
    """``seeds.csv`` (one row per seed, with its group's statistics) and ``seeds.png``."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for g in groups:
        for row in g.per_seed:
            rows.append({**row, "group_seeds": g.n_seeds, "group_mean": g.mean,
                         "group_mean_ci_low": g.mean_ci[0], "group_mean_ci_high": g.mean_ci[1],
                         "group_iqm": g.iqm, "group_iqm_ci_low": g.iqm_ci[0],
                         "group_iqm_ci_high": g.iqm_ci[1], "resamples": g.n_resamples})  # fmt: skip
    if not rows:
        return
    with open(out / "seeds.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plot_seeds(groups, out / "seeds.png", baselines or {})


def plot_seeds(groups: Sequence[GroupStats], path: Path, baselines: Mapping[str, float]) -> None:
    """Per group a box of its seeds' scores with every seed as a dot, its IQM interval as a bar,
    and the baselines' mean peaks as horizontal lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(groups) + 3.0), 4.5))
    positions = np.arange(1, len(groups) + 1)
    ax.boxplot([g.scores for g in groups], positions=positions, widths=0.5, showfliers=False,
               medianprops={"color": "k"})  # fmt: skip
    for x, g in zip(positions, groups, strict=True):
        # a fixed spread of the dots, so that equal scores stay visible (no random jitter)
        offsets = np.linspace(-0.12, 0.12, len(g.scores)) if len(g.scores) > 1 else np.zeros(1)
        ax.plot(x + offsets, g.scores, "o", color="C0", ms=5, alpha=0.8)
        if np.all(np.isfinite(g.iqm_ci)):
            ax.errorbar(x + 0.32, g.iqm, yerr=[[g.iqm - g.iqm_ci[0]], [g.iqm_ci[1] - g.iqm]],
                        fmt="s", color="C3", capsize=4, ms=4,
                        label=f"IQM, {100 * g.confidence:g} % CI" if x == positions[0] else None)  # fmt: skip
    # C0 (the seeds) and C3 (the IQM) stay the groups'
    colours = [c for k, c in enumerate(plt.rcParams["axes.prop_cycle"].by_key()["color"])
               if k not in (0, 3)]  # fmt: skip
    for k, (name, value) in enumerate(baselines.items()):
        if np.isfinite(value):
            # past the colours, another line style: no two baselines drawn alike
            style = ("--", "-.", ":")[(k // len(colours)) % 3]
            ax.axhline(value, color=colours[k % len(colours)], ls=style, lw=1.0, label=name)
    labels = [textwrap.fill(g.title or g.group, 20, break_long_words=False,
                            break_on_hyphens=False) for g in groups]  # fmt: skip
    ax.set_xticks(positions, labels, fontsize=7)
    ax.set_ylabel("per-seed mean peak abs(R) over the suite (lower is better)")
    ax.set_title("per-seed scores (dots, box), baselines (lines); lower is better", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def report(
    checkpoints: Sequence[Any],
    episodes: Sequence[Episode],
    rows: Sequence[Mapping[str, Any]],
    out: Path | None = None,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> list[GroupStats]:
    """What ``agents.evaluation`` calls: group the checkpoints, print the table, write the files.

    :param checkpoints: the evaluated :class:`agents.learning.checkpoint.CheckpointPolicy` objects.
    :param rows: the summary rows (``agents.evaluation.evaluate.summarise``): the baselines' mean peaks.
    :return: the groups; none for fewer than two checkpoints (nothing to group: train.py's
        closing comparison of its one run stays as it was).
    """
    if len(checkpoints) < 2:
        return []
    groups = seed_statistics([run_info(c) for c in checkpoints], episodes, n_resamples, seed)
    learned = {c.name for c in checkpoints}
    baselines = {r["policy"]: float(r["mean_peak_R"]) for r in rows if r["policy"] not in learned}
    print(f"\nresults over seeds ({n_resamples} bootstrap resamples of the seeds, seed {seed})")
    print(seeds_table(groups))
    if out is not None:
        write_seed_outputs(groups, Path(out), baselines)
        print(f"wrote {out}/seeds.csv, seeds.png")
    return groups
