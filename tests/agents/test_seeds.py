"""Results over seeds: the grouping of configurations, the IQM, the bootstrap intervals, outputs."""

from __future__ import annotations

import csv
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from agents.evaluation.__main__ import main as evaluate_main
from agents.evaluation.evaluate import EpisodeResult
from agents.evaluation.seeds import (
    RunInfo,
    bootstrap_seed_scores,
    group_runs,
    group_stats,
    interquartile_mean,
    report,
    score_cells,
    seed_statistics,
    seeds_table,
    write_seed_outputs,
)

CASES = ("dlc_80", "fishhook_80", "random_0")


def config(seed: int, learning_rate: float = 3e-4, run: int = 1) -> dict:
    """A config.yml as train.py writes it (the fields that matter and those that must not)."""
    return {
        "args": {"algo": "ppo", "env_id": "TruckRoll-v0", "n_timesteps": None, "seed": seed,
                 "log_folder": f"logs_{run}", "eval_freq": 10_000, "eval_episodes": 10,
                 "device": "cpu", "verbose": 1, "env_kwargs": {}},
        "hyperparams": {"n_envs": 256, "learning_rate": learning_rate, "n_steps": 64},
        "env_kwargs": {"steering_preview": 0.0},
        "n_timesteps": 2_000_000,
        "n_envs": 256,
        "command": f"train.py --algo ppo --seed {seed}",
        "versions": {"numpy": "2.0"},
    }  # fmt: skip


def episode(policy: str, case: str, peak: float, violation_steps: int = 0) -> EpisodeResult:
    return EpisodeResult(policy=policy, case=case, peak_R=peak, rollover=peak >= 1.0,
                         violation_steps=violation_steps, peak_roll_deg=0.0, relief_steps=0,
                         rms_current_mA=0.0, hydraulic_energy_J=0.0, episode_return=0.0,
                         steps=400)  # fmt: skip


def episodes_of(policy: str, peaks: tuple[float, ...]) -> list[EpisodeResult]:
    return [episode(policy, c, p) for c, p in zip(CASES, peaks, strict=True)]


def spread_group(n_seeds: int) -> tuple[list[RunInfo], list[EpisodeResult]]:
    """Seeds whose scores alternate 0.65 and 0.75 (mean 0.70, the same spread for every n)."""
    runs, results = [], []
    for s in range(n_seeds):
        name = f"ppo/TruckRoll-v0_{s + 1}/best_model"
        runs.append(RunInfo(name, config(s, run=s)))
        score = 0.65 if s % 2 == 0 else 0.75
        results += episodes_of(name, (score - 0.1, score, score + 0.1))
    return runs, results


def test_grouping_two_configurations_three_seeds_each() -> None:
    # seeds, run folders and commands differ inside a configuration; a learning rate splits it
    runs = [RunInfo(f"ppo/TruckRoll-v0_{k}/best_model", config(seed=k % 3, learning_rate=lr, run=k))
            for k, lr in enumerate((3e-4, 1e-3, 3e-4, 1e-3, 3e-4, 1e-3))]  # fmt: skip
    groups = group_runs(runs)
    assert len(groups) == 2
    members = [[r.policy for r in g] for g in groups.values()]
    assert members == [[runs[k].policy for k in (0, 2, 4)], [runs[k].policy for k in (1, 3, 5)]]
    assert all(name.startswith("ppo TruckRoll-v0 2000000 steps best_model #") for name in groups)
    # an integer written as a float in another YAML is the same configuration
    same = config(seed=9)
    same["n_timesteps"] = 2e6
    assert len(group_runs([runs[0], RunInfo("other", same)])) == 1
    # the final model of a configuration is another policy than its best one, so another group
    final = RunInfo("ppo/TruckRoll-v0_9/final", config(seed=9), model="TruckRoll-v0.zip")
    assert len(group_runs([runs[0], final])) == 2
    # a checkpoint without config.yml groups alone
    assert len(group_runs([RunInfo("a.zip", {}), RunInfo("b.zip", {})])) == 2


def test_iqm_of_known_numbers() -> None:
    # rliable's IQM: floor(n / 4) cut at each end
    assert interquartile_mean(np.arange(1.0, 9.0)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert interquartile_mean(np.array([0.6, 0.7, 0.8, 0.9, 5.0])) == pytest.approx(0.8)
    assert interquartile_mean(np.array([0.7, 0.1, 0.9, 0.8])) == pytest.approx(0.75)


def test_per_seed_score_weights_every_case_equally() -> None:
    # two episodes on one case and one on the others: the case's mean counts once
    eps = episodes_of("s", (0.2, 0.5, 0.8)) + [episode("s", "dlc_80", 0.4)]
    cells, cases = score_cells(eps, ["s"])
    assert cases == list(CASES) and cells.shape == (1, 3, 2)
    stats = group_stats("g", [RunInfo("s", config(0))], eps)
    assert stats.scores[0] == pytest.approx((0.3 + 0.5 + 0.8) / 3)
    with pytest.raises(ValueError, match="no episode on case\\(s\\) random_0"):
        score_cells(episodes_of("a", (0.5, 0.5, 0.5)) + episodes_of("b", (0.5, 0.5, 0.5))[:2],
                    ["a", "b"])  # fmt: skip


def test_interval_contains_the_estimate_and_shrinks_with_more_seeds() -> None:
    widths = {}
    for n in (4, 40):
        runs, results = spread_group(n)
        g = group_stats("g", runs, results, n_resamples=2000, seed=1)
        assert g.mean == pytest.approx(0.70) and g.iqm == pytest.approx(0.70)
        assert g.mean_ci[0] < g.mean < g.mean_ci[1]
        assert g.iqm_ci[0] <= g.iqm <= g.iqm_ci[1]
        widths[n] = g.mean_ci[1] - g.mean_ci[0]
    # a mean's interval narrows as 1/sqrt(n): 10 times the seeds, about a third of the width
    assert widths[40] == pytest.approx(widths[4] / np.sqrt(10), rel=0.35)
    # 4 seeds of 0.65/0.75: all four drawn alike has probability 1/16 > 2.5 %, so the interval
    # runs from 0.65 to 0.75
    assert widths[4] == pytest.approx(0.10, abs=1e-12)


def test_bootstrap_is_reproducible_with_its_seed() -> None:
    runs, results = spread_group(6)
    cells, _ = score_cells(results, [r.policy for r in runs])
    a = bootstrap_seed_scores(cells, 500, seed=3)
    assert np.array_equal(a, bootstrap_seed_scores(cells, 500, seed=3))
    assert not np.array_equal(a, bootstrap_seed_scores(cells, 500, seed=4))
    # every resample holds seeds' own scores (whole seeds drawn, cases never resampled)
    assert set(np.round(a.ravel(), 12)) <= {0.65, 0.75}
    g1 = group_stats("g", runs, results, 500, seed=3)
    g2 = group_stats("g", runs, results, 500, seed=3)
    assert (g1.mean_ci, g1.iqm_ci) == (g2.mean_ci, g2.iqm_ci)


def test_inner_resampling_draws_a_seeds_own_episodes_within_a_case() -> None:
    # one seed (drawn every time), two episodes on one case: the case's mean is 0.2, 0.3 or 0.4
    cells = np.array([[[0.2, 0.4], [0.6, np.nan]]])
    scores = bootstrap_seed_scores(cells, 4000, seed=0)[:, 0]
    assert set(np.round(scores, 12)) == {0.4, 0.45, 0.5}
    assert scores.mean() == pytest.approx(0.45, abs=0.003)


def test_single_seed_gives_no_interval_with_a_message() -> None:
    runs, results = spread_group(1)
    g = group_stats("g", runs, results)
    assert g.n_seeds == 1 and g.mean == pytest.approx(0.65)
    assert np.isnan(g.mean_ci).all() and np.isnan(g.iqm_ci).all()
    assert "1 seed: no interval" in g.note
    assert "0.650 (-)" in seeds_table([g]) and "1 seed: no interval" in seeds_table([g])
    few = group_stats("g", *spread_group(3))
    assert "fewer than 5" in few.note and np.isfinite(few.mean_ci).all()


def test_bad_input_is_refused() -> None:
    cells = np.ones((2, 3, 1))
    with pytest.raises(ValueError, match="n_resamples must be a positive integer, got 0"):
        bootstrap_seed_scores(cells, 0)
    with pytest.raises(ValueError, match="confidence must be in \\(0, 1\\), got 95"):
        group_stats("g", *spread_group(2), confidence=95)
    with pytest.raises(ValueError, match="n_resamples must be a positive integer, got -5"):
        group_stats("g", *spread_group(1), n_resamples=-5)  # one seed draws nothing, still checked
    # the command refuses it before evaluating anything
    assert evaluate_main(["--cases", "dlc_80", "--baselines", "zero", "--resamples", "0"]) == 2


def test_seeds_csv_holds_the_per_seed_numbers(tmp_path: Path) -> None:
    runs_a, results_a = spread_group(3)
    runs_b = [RunInfo(f"b{s}", config(s, learning_rate=1e-3)) for s in range(2)]
    results_b = episodes_of("b0", (0.5, 0.6, 0.7)) + episodes_of("b1", (0.9, 1.0, 0.8))
    groups = seed_statistics(runs_a + runs_b, results_a + results_b, n_resamples=200)
    assert [g.n_seeds for g in groups] == [3, 2]
    write_seed_outputs(groups, tmp_path, {"lqr_ff": 0.72, "bound": 0.5})
    with open(tmp_path / "seeds.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["0", "1", "2", "0", "1"]
    assert [float(r["mean_peak_R"]) for r in rows] == pytest.approx([0.65, 0.75, 0.65, 0.6, 0.9])
    assert [int(r["rollovers"]) for r in rows] == [0, 0, 0, 0, 1]
    assert float(rows[3]["group_mean"]) == pytest.approx(0.75)
    assert (tmp_path / "seeds.png").stat().st_size > 0


def test_report_groups_two_or_more_checkpoints_only(tmp_path: Path, capsys) -> None:
    def checkpoint(name: str, seed: int) -> SimpleNamespace:
        files = SimpleNamespace(config=config(seed), model=Path(f"/runs/{name}/best_model.zip"))
        return SimpleNamespace(name=name, files=files)

    results = episodes_of("a", (0.6, 0.7, 0.8)) + episodes_of("b", (0.8, 0.9, 1.0))
    rows = [{"policy": "a", "mean_peak_R": 0.7}, {"policy": "b", "mean_peak_R": 0.9},
            {"policy": "lqr_ff", "mean_peak_R": 0.72}]  # fmt: skip
    # one run (train.py's closing comparison): nothing to group, nothing printed or written
    assert report([checkpoint("a", 0)], results, rows, tmp_path) == []
    assert capsys.readouterr().out == "" and not (tmp_path / "seeds.csv").exists()
    groups = report([checkpoint("a", 0), checkpoint("b", 1)], results, rows, tmp_path, 300)
    assert [g.n_seeds for g in groups] == [2] and groups[0].mean == pytest.approx(0.8)
    out = capsys.readouterr().out
    assert "| 2 | 0.800 [0.700, 0.900] |" in out and (tmp_path / "seeds.csv").exists()


def test_the_per_track_table_pools_a_configurations_seeds(monkeypatch) -> None:
    """--tracks: the seeds of one configuration get a pooled row, mean of the per-seed mean peaks
    with its bootstrap interval, beside each seed's own row and the track's bound."""
    import agents.evaluation.tracks as tracks
    import agents.learning.checkpoint

    class FakeCheckpoint(SimpleNamespace):
        def __init__(self, path: str, trusted: bool = False) -> None:
            seed = int(path[-1])
            files = SimpleNamespace(config=config(seed), model=Path(f"/runs/{path}/best_model.zip"))
            super().__init__(name=path, files=files, env_kwargs={})

    peaks = {"s0": (0.6, 0.7, 0.8), "s1": (0.7, 0.8, 0.9), "s2": (0.65, 0.75, 0.85)}

    def fake_evaluate(policies, cases, kwargs, jobs=None):
        names = [getattr(p, "name", p) for p in policies]
        return [r for n in names for r in episodes_of(n, peaks.get(n, (0.7, 0.7, 0.7)))]

    monkeypatch.setattr(agents.learning.checkpoint, "CheckpointPolicy", FakeCheckpoint)
    monkeypatch.setattr(tracks, "evaluate", fake_evaluate)
    bounds = {"bounds": [{"preview_s": 0.0, "relax_relief": False, "mean_peak": 0.5},
                         {"preview_s": None, "relax_relief": False, "mean_peak": 0.4}]}  # fmt: skip
    rows = tracks.evaluate_tracks(["s0", "s1", "s2"], [], bounds, baselines={})
    causal = [r for r in rows if r["track"] == "TruckRoll-v0"]
    pooled = next(r for r in causal if r["policy"].endswith("3 seeds"))
    assert pooled["mean_peak_R"] == pytest.approx(0.75, abs=1e-12)
    low, high = pooled["mean_peak_R_ci"]
    assert 0.7 - 1e-12 <= low < 0.75 < high <= 0.8 + 1e-12
    assert pooled["vs_track_bound"] == pytest.approx(0.75 / 0.5)  # relief shut: the reference
    assert pooled["vs_clairvoyant"] == pytest.approx(0.75 / 0.4)
    assert {r["policy"] for r in causal} >= {"s0", "s1", "s2"}
    assert "0.750 [" in tracks.tracks_table(rows)
