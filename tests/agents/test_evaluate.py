"""The suite evaluation: metrics against the model, the bounds' ordering, outputs, bad input."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.evaluate import evaluate, markdown_table, summarise, write_outputs
from agents.evaluation.suite import EVAL_SEED_BASE, EVAL_SUITE, NAMED_CASES, suite
from truckroll_env.model import PRESSURE_INDEX, TruckModel, simulate
from truckroll_env.params import ActuatorParams
from truckroll_env.simulation import episode_steps
from truckroll_env.units import KMH

DLC_80 = suite(["dlc_80"])
STEPS = episode_steps()
DLC_80_ONSET, DLC_80_DIRECTION = 2.08, 1  # what the case's seed draws (pinned below)


@pytest.fixture(scope="module")
def dlc80_results() -> list:
    return evaluate(["passive", "zero", "lqr_ff", "bound", "bound_relaxed"], DLC_80)


def by_policy(results: list) -> dict:
    return {r.policy: r for r in results}


def test_suite_is_fixed_and_disjoint_from_training_seeds() -> None:
    assert [c.name for c in NAMED_CASES[:5]] == ["dlc_60", "dlc_70", "dlc_80", "dlc_90", "dlc_100"]
    assert all(c.seed >= EVAL_SEED_BASE for c in EVAL_SUITE)
    assert len({c.seed for c in EVAL_SUITE}) == len(EVAL_SUITE) == 18
    import gymnasium as gym

    env = gym.make("TruckRoll-v0")
    env.reset(seed=DLC_80[0].seed, options=DLC_80[0].options)
    m = env.unwrapped.episode.manoeuvre
    assert (m.onset, m.direction) == pytest.approx((DLC_80_ONSET, DLC_80_DIRECTION), abs=1e-12)
    with pytest.raises(ValueError, match="unknown case 'dlc_85'; valid cases: dlc_60"):
        suite(["dlc_85"])


def test_zero_current_metrics_match_the_model(dlc80_results: list) -> None:
    zero = by_policy(dlc80_results)["zero"]
    model = TruckModel(80 * KMH)
    steering = zero.history["delta_f"]
    # the env's steering at t = 0 is zero (straight running before the onset)
    x = simulate(model, 0.02, np.concatenate([[0.0], steering[:-1]]))
    C, _, _ = model.output_matrix(["R_f", "R_r"])
    R = x[1:] @ C.T
    assert zero.peak_R == pytest.approx(np.abs(R).max(), rel=1e-9)
    assert zero.peak_R == pytest.approx(0.884, abs=0.001)  # suite docs: 2.2 deg at 80 km/h
    assert zero.rms_current_mA == 0.0 and not zero.rollover and zero.steps == STEPS
    # valves closed: Q_L = -K_p dP, so the supply delivers P_s K_p |dP| per actuator
    act = ActuatorParams()
    energy = 0.02 * act.P_s * act.K_p * float(np.sum(np.abs(x[1:, PRESSURE_INDEX])))
    assert zero.hydraulic_energy_J == pytest.approx(energy, rel=1e-9)


def test_current_rate_is_the_rms_step_change_over_dt(dlc80_results: list) -> None:
    results = by_policy(dlc80_results)
    assert results["zero"].rms_current_rate_mA_s == 0.0
    lqr_ff = results["lqr_ff"]
    i = lqr_ff.history["currents"]  # A, one row per step; the episode starts at zero current
    change = np.vstack([i[:1], np.diff(i, axis=0)])
    expected = np.sqrt(np.mean(change**2)) / 0.02 * 1e3
    assert lqr_ff.rms_current_rate_mA_s == pytest.approx(expected, rel=1e-12)
    assert lqr_ff.rms_current_rate_mA_s > 0.0


def test_passive_is_the_truck_without_actuators(dlc80_results: list) -> None:
    from agents.controllers.passive import simulate_passive
    from truckroll_env.manoeuvres import make_manoeuvre
    from truckroll_env.units import DEG

    passive = by_policy(dlc80_results)["passive"]
    passive_manoeuvre = make_manoeuvre(
        "dlc", 2.2 * DEG, 80 * KMH, onset=DLC_80_ONSET, direction=DLC_80_DIRECTION
    )
    sim = simulate_passive(passive_manoeuvre, 0.02, STEPS)
    assert passive.peak_R == pytest.approx(sim["peak_load_transfer"], rel=1e-12)
    # closed valves add a stiff hydraulic anti-roll bar: the passive truck rolls more
    assert passive.peak_R > by_policy(dlc80_results)["zero"].peak_R


def test_bounds_order_the_policies(dlc80_results: list) -> None:
    r = by_policy(dlc80_results)
    assert r["bound_relaxed"].peak_R <= r["bound"].peak_R + 1e-9
    assert r["bound"].peak_R <= r["lqr_ff"].peak_R <= r["zero"].peak_R
    assert r["bound"].relief_steps == 0 and r["bound"].violation_steps == 0
    # the r.m.s. current counts the whole 12.5 s horizon: sum of squares / (625 steps x 4)
    currents = r["bound"].history["currents"]
    rms = np.sqrt(np.sum(currents**2) / (STEPS * 4)) * 1e3
    assert r["bound"].rms_current_mA == pytest.approx(rms, rel=1e-12)
    # the notes: about half of closed valves' peak at 80 km/h
    assert r["bound"].peak_R / r["zero"].peak_R == pytest.approx(0.5, abs=0.05)


def test_summary_and_outputs(dlc80_results: list, tmp_path: Path) -> None:
    rows = summarise(dlc80_results)
    by_name = {row["policy"]: row for row in rows}
    assert by_name["bound"]["peak_R_vs_bound"] == pytest.approx(1.0)
    assert by_name["zero"]["peak_R_vs_bound"] == pytest.approx(
        by_name["zero"]["mean_peak_R"] / by_name["bound"]["mean_peak_R"]
    )
    table = markdown_table(rows)
    assert table.splitlines()[0].startswith("| policy | mean peak abs(R)")
    assert len(table.splitlines()) == 2 + 5 and "| passive |" in table
    write_outputs(dlc80_results, rows, tmp_path, plot_cases=["dlc_80"])
    with open(tmp_path / "episodes.csv") as f:
        assert len(list(csv.DictReader(f))) == 5
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert {row["policy"] for row in data["summary"]} == set(by_name)
    assert (tmp_path / "history_dlc_80.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_baseline_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown baseline 'pid'; valid: passive, zero, lqr"):
        evaluate(["pid"], DLC_80)


def test_lqr_and_lqr_ff_beat_zero_current_on_the_suite() -> None:
    rows = {r["policy"]: r for r in summarise(evaluate(["zero", "lqr", "lqr_ff"], EVAL_SUITE))}
    # state feedback alone changes closed valves' peak by under 1 % (measured 0.807 vs 0.806)
    assert rows["lqr"]["mean_peak_R"] == pytest.approx(rows["zero"]["mean_peak_R"], rel=0.01)
    assert rows["lqr_ff"]["mean_peak_R"] < 0.9 * rows["zero"]["mean_peak_R"]  # 0.720
    assert rows["lqr"]["rollovers"] <= rows["zero"]["rollovers"]
    assert rows["lqr_ff"]["violation_episodes"] == 0


def test_the_bound_is_below_every_policy_on_the_cases_tested() -> None:
    cases = suite(["fishhook_80", "random_0"])
    results = evaluate(["passive", "zero", "lqr", "lqr_ff", "bound", "bound_relaxed"], cases)
    for case in cases:
        peaks = {r.policy: r.peak_R for r in results if r.case == case.name}
        assert peaks["bound_relaxed"] <= peaks["bound"] + 1e-9, case.name
        for policy in ("passive", "zero", "lqr", "lqr_ff"):
            assert peaks["bound"] <= peaks[policy] + 1e-9, (case.name, policy)


#: what may differ between two runs of the same episodes: the measured step times
TIMES = {"mean_step_ms", "max_step_ms"}


def test_parallel_evaluation_is_the_serial_one() -> None:
    """``jobs=2``: the same results in the same order, to the last digit (but the step times),
    stateful policies (the LQG's estimate, the MPC's warm start) included."""
    import dataclasses

    cases = suite(["dlc_80", "random_3"])
    policies = ["passive", "zero", "lqr_ff", "lqg_ff", "mpc", "mpc_preview"]
    serial = evaluate(policies, cases, jobs=1)
    parallel = evaluate(policies, cases, jobs=2)
    assert [(r.policy, r.case) for r in parallel] == [(r.policy, r.case) for r in serial]
    for a, b in zip(serial, parallel, strict=True):
        for f in dataclasses.fields(a):
            if f.name in TIMES or f.name == "history":
                continue
            x, y = getattr(a, f.name), getattr(b, f.name)
            assert x == y or (x != x and y != y), (a.policy, a.case, f.name, x, y)  # NaN == NaN
        assert a.history.keys() == b.history.keys()
        for key in a.history:
            np.testing.assert_array_equal(a.history[key], b.history[key])


def test_step_times_and_fallbacks_are_columns(tmp_path: Path) -> None:
    """Every controller's inference time (mean and worst CPU ms of a step's predict) and the MPC's
    fallbacks, in the summary, the table, the CSVs and the JSON; none for the passive truck."""
    results = evaluate(["passive", "zero", "mpc"], DLC_80)
    by_name = {row["policy"]: row for row in summarise(results)}
    mpc, zero, passive = by_name["mpc"], by_name["zero"], by_name["passive"]
    assert mpc["step_ms_worst"] >= mpc["step_ms_mean"] > 0 and mpc["fallbacks"] == 0
    assert zero["step_ms_worst"] >= zero["step_ms_mean"] > 0 and np.isnan(zero["fallbacks"])
    assert np.isnan(passive["step_ms_mean"]) and np.isnan(passive["fallbacks"])
    episode = by_policy(results)["mpc"]
    assert episode.max_step_ms >= episode.mean_step_ms > 0 and episode.fallbacks == 0
    table = markdown_table(list(by_name.values()))
    assert table.splitlines()[0].endswith("| step ms mean | step ms worst | fallbacks |")
    assert table.splitlines()[2].endswith("| - | - | - |")  # passive
    write_outputs(results, list(by_name.values()), tmp_path)
    with open(tmp_path / "summary.csv") as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    assert float(rows["mpc"]["fallbacks"]) == 0 and float(rows["mpc"]["step_ms_worst"]) > 0
    with open(tmp_path / "episodes.csv") as f:
        assert {"mean_step_ms", "max_step_ms", "fallbacks"} <= set(next(csv.DictReader(f)))
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert data["summary"][2]["step_ms_mean"] == mpc["step_ms_mean"]


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_bad_jobs_are_refused(jobs) -> None:
    with pytest.raises(ValueError, match="jobs must be an integer >= 1"):
        evaluate(["zero"], DLC_80, jobs=jobs)


def test_the_jobs_flag(capsys) -> None:
    from agents.evaluation.__main__ import main

    with pytest.raises(SystemExit):
        main(["--baselines", "zero", "--cases", "dlc_80", "-j", "0"])
    assert "-j/--jobs must be an integer >= 1" in capsys.readouterr().err
    assert main(["--baselines", "zero", "lqr", "--cases", "dlc_80", "-j", "2"]) == 0
    out = capsys.readouterr().out
    assert "| zero |" in out and "| lqr |" in out and "control period of 20 ms" in out
