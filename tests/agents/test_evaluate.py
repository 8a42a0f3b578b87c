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
