"""The causal and preview bounds (agents/bounds/preview.py): their laws, on short, coarse sets.

dt = 0.05 s over 5 s (100 steps) at 80 km/h, onsets 0.5-1.5 s, as tests/agents/test_oracle.py:
every LP solves in about a second while the relief and travel limits still bind.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.bounds import __main__ as bounds_cli
from agents.bounds import preview as pb
from agents.bounds import scenarios as sc
from agents.bounds.clairvoyant import clairvoyant_bound, simulate_actions
from tests.conftest import nominal
from truckroll_env import simulation as sim

DT = 0.05
STEPS = 100  # 5 s
SPEED_KMH = 80.0
ONSETS = (0.5, 1.5)  # s
TOL = 1e-6  # LP tolerance on a mean peak of order one
PREVIEWS = (0.0, 0.5, 1.0, 2.0, math.inf)


@pytest.fixture(scope="module")
def config() -> sim.EnvConfig:
    return sim.EnvConfig(dt=DT)


@pytest.fixture(scope="module")
def draw() -> Callable[[int], Any]:
    return sc.env_draw(SPEED_KMH, nominal_timing=True, dt=DT)  # the tests re-time the draws


@pytest.fixture(scope="module")
def mirrored(draw) -> sc.ScenarioSet:
    """Three env draws with random onset and direction, and the mirror image of each (6)."""
    return sc.draw_scenarios(3, 1, STEPS, draw, onset_range_s=ONSETS, both_directions=True)


@pytest.fixture(scope="module")
def one_way(draw) -> sc.ScenarioSet:
    """The same three draws, every one turning positive first."""
    return sc.draw_scenarios(3, 1, STEPS, draw, onset_range_s=ONSETS, random_direction=False)


@pytest.fixture(scope="module")
def ladder(mirrored, config) -> list[pb.PreviewBoundResult]:
    return pb.value_of_preview(mirrored, config, PREVIEWS, use_mirror=True)


def test_tree_groups_by_observed_prefix() -> None:
    steering = np.array([[0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 2.0], [0.0, 0.0, -1.0, -1.0]])
    causal = pb.build_tree(steering, 0)
    assert np.diff(causal.offsets).tolist() == [1, 1, 2, 3]
    # scenarios 0 and 1 share step 2's current (equal up to step 2), not step 3's
    assert causal.node_of[0, 2] == causal.node_of[1, 2] != causal.node_of[2, 2]
    assert causal.node_of[0, 3] != causal.node_of[1, 3]
    assert causal.unseen.tolist() == [True, True, False, False, False, False, False]
    # one step of preview: step 1 already sees step 2's steering
    assert np.diff(pb.build_tree(steering, 1).offsets).tolist() == [1, 2, 3, 3]
    assert np.diff(pb.build_tree(steering, None).offsets).tolist() == [3, 3, 3, 3]
    # every parent is the node of the previous step the scenario was in
    for tree in (causal, pb.build_tree(steering, 1)):
        for s in range(3):
            assert np.array_equal(tree.parent[tree.node_of[s, 1:]], tree.node_of[s, :-1])
    # an observed rate splits equal angles; a difference below EQUAL_TOL does not
    rate = np.zeros_like(steering)
    rate[2, 1] = 1.0
    assert np.diff(pb.build_tree(steering, 0, rate).offsets).tolist() == [1, 2, 2, 3]
    near = steering + np.array([[0.0], [0.5e-12], [0.0]])
    assert np.diff(pb.build_tree(near, 0).offsets).tolist() == [1, 1, 2, 3]


def test_bound_does_not_increase_with_preview(ladder) -> None:
    peaks = [r.mean_peak for r in ladder]
    assert all(b <= a + TOL for a, b in zip(peaks, peaks[1:], strict=False))
    # and preview is worth something on this set (the law is not vacuous)
    assert peaks[0] > peaks[-1] + 0.01
    nodes = [r.n_nodes for r in ladder]
    assert nodes == sorted(nodes) and nodes[-1] == STEPS * 3  # T = inf: one node per scenario


def test_infinite_preview_is_mean_of_clairvoyant_bounds(one_way, config) -> None:
    full = pb.preview_bound(one_way, config, math.inf)
    clair = [clairvoyant_bound(e, config, STEPS).peak for e in one_way.episodes]
    assert full.mean_peak == pytest.approx(np.mean(clair), abs=TOL)
    assert full.peaks == pytest.approx(clair, abs=TOL)
    relaxed = pb.preview_bound(one_way, config, math.inf, relax_relief=True)
    clair_r = [clairvoyant_bound(e, config, STEPS, relax_relief=True).peak for e in one_way.episodes]
    assert relaxed.mean_peak == pytest.approx(np.mean(clair_r), abs=TOL)


def test_single_scenario_every_preview_gives_its_clairvoyant_bound(config) -> None:
    options = {"manoeuvre": "dlc", "speed_kmh": SPEED_KMH, "amplitude_deg": 2.2}
    episode = sim.draw_episode(config, np.random.default_rng(0), options)
    single = sc.scenario_set([episode], STEPS)
    clair = clairvoyant_bound(episode, config, STEPS).peak
    for T in (0.0, 1.0, math.inf):
        assert pb.preview_bound(single, config, T).mean_peak == pytest.approx(clair, abs=TOL)


def test_causal_bound_on_both_directions_gains_nothing_from_leaning_early(
    mirrored, one_way, ladder, config
) -> None:
    free = pb.preview_bound(mirrored, config, 0.0)
    forced = pb.preview_bound(mirrored, config, 0.0, zero_until_seen=True)
    assert forced.mean_peak == pytest.approx(free.mean_peak, abs=TOL)
    assert ladder[0].mean_peak == pytest.approx(free.mean_peak, abs=TOL)  # the mirror shortcut
    # the optimum's currents before any steering is seen are zero in the forced LP
    seen = np.abs(mirrored.steering) + np.abs(mirrored.steering_rate)
    before = seen.cumsum(axis=1) == 0
    assert np.abs(forced.actions[before]).max() == 0.0
    # when every scenario turns positive first, leaning early pays, so forcing zero costs
    lean = pb.preview_bound(one_way, config, 0.0)
    upright = pb.preview_bound(one_way, config, 0.0, zero_until_seen=True)
    assert upright.mean_peak > lean.mean_peak + 0.01


def test_predictions_replay_on_the_env_plant_and_respect_non_anticipativity(
    mirrored, config
) -> None:
    result = pb.preview_bound(mirrored, config, 0.0)
    for s, episode in enumerate(mirrored.episodes):
        run = simulate_actions(episode, config, result.actions[s], STEPS)
        assert not run.relief.any()
        assert np.abs(run.R_f - result.R[s, :, 0]).max() < 1e-8
        assert np.abs(run.R_r - result.R[s, :, 1]).max() < 1e-8
        assert run.peak == pytest.approx(result.peaks[s], abs=1e-8)
    # scenarios that have seen the same angles and rates by step k act alike at step k
    for a in range(mirrored.n_scenarios):
        for b in range(a):
            differ = np.abs(mirrored.steering[a] - mirrored.steering[b]) > sc.EQUAL_TOL
            differ |= np.abs(mirrored.steering_rate[a] - mirrored.steering_rate[b]) > sc.EQUAL_TOL
            k_split = int(np.argmax(differ)) if differ.any() else STEPS
            assert np.array_equal(result.actions[a, :k_split], result.actions[b, :k_split])


def test_the_steering_rate_shows_no_turn_before_the_angle(mirrored, config) -> None:
    # the env's steering rate is causal (a backward difference): at the onset step the angle and
    # the rate are both still zero; a central difference would show the direction there
    onset = np.argmax(np.abs(mirrored.steering) > 0, axis=1)
    rows = np.arange(mirrored.n_scenarios)
    assert np.all(mirrored.steering_rate[rows, onset - 1] == 0.0)
    assert np.all(mirrored.steering[rows, onset - 1] == 0.0)
    # the rate is a sensor of its own all the same: observing it can only lower the bound
    angles_only = dataclasses.replace(mirrored, steering_rate=None)
    with_rate = pb.preview_bound(mirrored, config, 0.0, use_mirror=True)
    without = pb.preview_bound(angles_only, config, 0.0, use_mirror=True)
    assert with_rate.mean_peak <= without.mean_peak + 1e-6


def test_zero_current_is_at_or_above_the_causal_bound(mirrored, ladder, config) -> None:
    zero = [simulate_actions(e, config, None, STEPS) for e in mirrored.episodes]
    # zero current keeps every limit, so it is a point of the causal LP ...
    assert max(np.abs(z.pressures).max() for z in zero) < config.actuator.P_s
    assert max(max(np.abs(z.susp_roll_f).max(), np.abs(z.susp_roll_r).max()) for z in zero) < (
        config.vehicle.susp_roll_max
    )
    # ... and scores well above it
    assert np.mean([z.peak for z in zero]) > ladder[0].mean_peak + 0.1


def _run_in_env(env: gym.Env, policy: Any, sources: Any) -> tuple[float, int, int]:
    peaks, relief, violations = [], 0, 0
    for seed, options in sources:
        obs, info = env.reset(seed=seed, options=options)
        policy.reset()
        peak, done = 0.0, False
        while not done:
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            peak = max(peak, abs(info["R_f"]), abs(info["R_r"]))
            relief += int(info["relief_active"])
            violations += int(info["travel_violation"])
            done = terminated or truncated
        peaks.append(peak)
    return float(np.mean(peaks)), relief, violations


def test_zero_lqr_lqr_ff_and_mpc_in_the_env_are_at_or_above_the_causal_bound(draw, config) -> None:
    pytest.importorskip("control")
    from agents.controllers.lqr import LQRFeedforwardPolicy, LQRPolicy

    scenarios = sc.draw_scenarios(4, 2, STEPS, draw, onset_range_s=None, random_direction=False)
    assert all(src is not None for src in scenarios.sources)  # the env itself can replay them
    strict = pb.preview_bound(scenarios, config, 0.0).mean_peak
    relaxed = pb.preview_bound(scenarios, config, 0.0, relax_relief=True).mean_peak
    assert relaxed < strict
    env = gym.make("TruckRoll-v0", dt=DT, max_episode_steps=STEPS)
    from agents.controllers.mpc import make_mpc
    from agents.controllers.policy import ZeroCurrentPolicy

    policies = (ZeroCurrentPolicy, LQRPolicy, LQRFeedforwardPolicy,
                lambda e: make_mpc(e, preview=False))  # fmt: skip
    for cls in policies:
        mean_peak, relief, violations = _run_in_env(env, cls(env), scenarios.sources)
        # the relaxed-relief bound holds for every policy within the travel limit; the strict one
        # is proven only for policies that keep the relief valves shut (LQR-FF opens them here),
        # and holds for both, measured
        assert violations == 0
        assert mean_peak >= relaxed
        assert mean_peak >= strict
    env.close()


def test_transform_shifts_and_mirrors_exactly(config) -> None:
    options = nominal({"manoeuvre": "dlc", "speed_kmh": SPEED_KMH, "amplitude_deg": 2.2})
    episode = sim.draw_episode(config, np.random.default_rng(0), options)
    later = sc.transform_episode(episode, 7, -1)
    assert np.array_equal(later.steering[7:], -episode.steering[:-7])
    assert np.array_equal(later.steering[:7], np.zeros(7))
    assert np.array_equal(later.steering_rate[7:], -episode.steering_rate[:-7])
    earlier = sc.transform_episode(episode, -10, 1)  # onset 1 s -> 0.5 s
    assert np.array_equal(earlier.steering[:-10], episode.steering[10:])
    assert earlier.steering.size == episode.steering.size
    with pytest.raises(ValueError, match="before t = 0"):
        sc.transform_episode(episode, -22, 1)  # would cut the first turned sample, step 21
    with pytest.raises(ValueError, match="direction"):
        sc.transform_episode(episode, 0, 2)


def test_bad_inputs_raise_value_errors(mirrored, one_way, config) -> None:
    with pytest.raises(ValueError, match="preview_s"):
        pb.preview_bound(mirrored, config, -1.0)
    with pytest.raises(ValueError, match="whole number of steps"):
        pb.preview_bound(mirrored, config, 0.01)
    with pytest.raises(ValueError, match="mirror image"):
        pb.preview_bound(one_way, config, 0.0, use_mirror=True)
    with pytest.raises(ValueError, match="dt"):
        pb.preview_bound(mirrored, sim.EnvConfig(dt=0.02), 0.0)
    other = sim.draw_episode(config, np.random.default_rng(0), {"speed_kmh": 70.0})
    with pytest.raises(ValueError, match="another plant"):
        sc.scenario_set([mirrored.episodes[0], other], STEPS)
    with pytest.raises(ValueError, match="plant is required"):
        sc.scenario_set([np.zeros(STEPS)], STEPS)
    with pytest.raises(ValueError, match="items"):
        sc.scenario_set([np.zeros(STEPS - 1)], STEPS, plant=mirrored.plant)


def test_cli_prints_the_table_and_writes_the_figure(tmp_path, capsys, draw, config) -> None:
    argv = ["--preview-s", "0", "inf", "--scenarios", "2", "--seed", "3", "--dt", str(DT),
            "--seconds", "5", "--form", "strict", "--out", str(tmp_path)]  # fmt: skip
    assert bounds_cli.preview_main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split("|") for line in lines if line.startswith("| 0 ") or line.startswith("| inf")]
    assert (tmp_path / "preview_bound_80.png").stat().st_size > 0
    env_timed = sc.env_draw(SPEED_KMH, dt=DT)  # the CLI keeps the env's own onsets and directions
    scenarios = sc.draw_scenarios(2, 3, STEPS, env_timed, both_directions=True)
    expected = [pb.preview_bound(scenarios, config, T, use_mirror=True) for T in (0.0, math.inf)]
    assert [float(r[2]) for r in rows] == pytest.approx([e.mean_peak for e in expected], abs=1e-4)
    assert rows[1][3].strip() == "1.000"


def test_library_is_every_manoeuvre_onset_and_direction() -> None:
    library = sc.library_scenarios(SPEED_KMH, STEPS, onsets_s=(0.5, 1.0, 1.5), dt=DT)
    assert library.n_scenarios == 5 * 3 * 2
    # the causal rate reads a turn from the step after its onset: 0.5, 1.0, 1.5 s at dt 0.05 s
    onset_steps = np.argmax(np.abs(library.steering_rate) > 0, axis=1)
    assert sorted(set(onset_steps.tolist())) == [11, 21, 31]
    assert np.array_equal(library.steering[15:], -library.steering[:15])
    # one calibration per manoeuvre: the delayed copies are exact shifts of each other
    assert np.array_equal(library.steering[1, 10:], library.steering[0, :-10])


def test_the_env_replays_every_scenario_and_its_mirror_exactly() -> None:
    """A mirrored env-drawn set keeps a reset for each scenario, so policies run on the very
    scenarios of the bound: the same seed with the other direction fixed is the mirror image."""
    from agents.evaluation.tracks import evaluate_tracks, scenario_cases

    scenarios = sc.draw_scenarios(2, 10_001, 200, sc.env_draw(80.0), both_directions=True)
    env = gym.make("TruckRoll-v0")
    for s, (seed, options) in enumerate(scenarios.sources):
        env.reset(seed=seed, options=options)
        np.testing.assert_array_equal(env.unwrapped.episode.steering[:200], scenarios.steering[s])
    cases = scenario_cases(2, 10_001, 80.0)
    assert [c.seed for c in cases] == [src[0] for src in scenarios.sources]
    bounds = {"bounds": [{"preview_s": 0.0, "relax_relief": True, "mean_peak": 0.5},
                         {"preview_s": 0.0, "relax_relief": False, "mean_peak": 0.55},
                         {"preview_s": None, "relax_relief": True, "mean_peak": 0.4}]}  # fmt: skip
    rows = evaluate_tracks([], cases, bounds, baselines={"TruckRoll-v0": ("zero",)})
    zero = next(r for r in rows if r["track"] == "TruckRoll-v0" and r["policy"] == "zero")
    assert zero["vs_track_bound"] == pytest.approx(zero["mean_peak_R"] / 0.55)  # relief shut
    assert zero["vs_track_floor"] == pytest.approx(zero["mean_peak_R"] / 0.5)  # relaxed
    assert zero["vs_clairvoyant"] == pytest.approx(zero["mean_peak_R"] / 0.4)
    # both directions of each case score alike at zero current (a symmetric plant)
    from agents.evaluation.evaluate import evaluate

    peaks = [r.peak_R for r in evaluate(["zero"], cases)]
    np.testing.assert_allclose(peaks[:2], peaks[2:], rtol=1e-9)


@pytest.fixture(scope="module")
def tree(config) -> sc.ScenarioSet:
    """Three futures of one double lane change's first turn, and their mirror images (6)."""
    return sc.tree_scenarios(3, 0, SPEED_KMH, STEPS, dt=DT)


def test_tree_scenarios_share_their_start_and_the_env_replays_each(tree) -> None:
    steering = tree.steering
    # the first turn (onset 1 s, period 2.5 s) is shared to the tolerance; the second turns part
    # where each branch's hold ends: 3.5 s + hold, at steps 71 and 89 here
    parts = [int(np.argmax(np.abs(steering[s] - steering[0]) > sc.EQUAL_TOL)) for s in (1, 2)]
    assert parts == [71, 89]
    assert np.abs(steering[:3, :70] - steering[0, :70]).max() <= sc.EQUAL_TOL
    assert np.abs(steering[0]).max() > 0.03  # rad: a real lane change
    np.testing.assert_array_equal(steering[3:], -steering[:3])
    env = gym.make("TruckRoll-v0", dt=DT)
    for s, (seed, options) in enumerate(tree.sources):
        env.reset(seed=seed, options=options)
        np.testing.assert_array_equal(env.unwrapped.episode.steering[:STEPS], steering[s])
    env.close()
    with pytest.raises(ValueError, match="branches must be a positive integer, got 0"):
        sc.tree_scenarios(0, 0, SPEED_KMH, STEPS, dt=DT)
    with pytest.raises(ValueError, match="manoeuvre must be one of dlc, fishhook for a tree, got 'step'"):
        sc.tree_scenarios(2, 0, SPEED_KMH, STEPS, "step", dt=DT)


def test_on_a_tree_the_causal_bound_pays_for_not_knowing_the_second_turn(tree, config) -> None:
    causal = pb.preview_bound(tree, config, 0.0, use_mirror=True)
    preview = pb.preview_bound(tree, config, 1.0, use_mirror=True)
    clair = pb.preview_bound(tree, config, math.inf, use_mirror=True)
    # measured: 0.5419, 0.4961, 0.4932: not knowing the second turn costs 10 % of the peak
    assert [causal.mean_peak, preview.mean_peak, clair.mean_peak] == pytest.approx(
        [0.5419, 0.4961, 0.4932], abs=5e-4
    )
    assert causal.mean_peak > 1.08 * clair.mean_peak
    # one current for the shared first turn, whatever follows: equal actions until each part
    for s in (1, 2):
        k = int(np.argmax(np.abs(tree.steering[s] - tree.steering[0]) > sc.EQUAL_TOL))
        np.testing.assert_array_equal(causal.actions[s, :k], causal.actions[0, :k])
        assert np.abs(causal.actions[s, k:] - causal.actions[0, k:]).max() > 0
    # and each is what the env's plant does with it, no relief valve opening
    for s, episode in enumerate(tree.episodes):
        run = simulate_actions(episode, config, causal.actions[s], STEPS)
        assert not run.relief.any()
        assert run.peak == pytest.approx(causal.peaks[s], abs=1e-8)
    # the relaxed-relief floor (force sources) lies below, and on the same tree
    floor = pb.preview_bound(tree, config, 0.0, use_mirror=True, relax_relief=True)
    assert floor.mean_peak < causal.mean_peak - 0.1
    # its mirror shortcut is exact too (nothing seen: no pressure, moment or slack)
    full = pb.preview_bound(tree, config, 0.0, relax_relief=True)
    assert floor.mean_peak == pytest.approx(full.mean_peak, abs=TOL)


def test_cli_writes_a_tree_the_evaluation_reads_back(tmp_path, capsys, tree) -> None:
    import json

    from agents.evaluation.tracks import cases_from_bounds

    argv = ["--set", "tree", "--branches", "3", "--seed", "0", "--preview-s", "0", "--dt",
            str(DT), "--seconds", "5", "--form", "strict", "--out", str(tmp_path)]  # fmt: skip
    assert bounds_cli.preview_main(argv) == 0
    assert "6 scenarios (tree of 3 dlc branches, seed 0)" in capsys.readouterr().out
    record = json.loads((tmp_path / "tree_bound_dlc_3_80.json").read_text())
    assert record["set"] == "tree" and record["branches"] == 3
    assert record["bounds"][0]["mean_peak"] == pytest.approx(0.5419, abs=5e-4)
    cases = cases_from_bounds(record)
    assert len(cases) == 6
    env = gym.make("TruckRoll-v0", dt=DT)
    for case, steering in zip(cases, tree.steering, strict=True):
        env.reset(seed=case.seed, options=case.options)
        np.testing.assert_array_equal(env.unwrapped.episode.steering[:STEPS], steering)
    env.close()
    with pytest.raises(ValueError, match="records no cases and its set is 'library'"):
        cases_from_bounds({"set": "library", "bounds": []})
