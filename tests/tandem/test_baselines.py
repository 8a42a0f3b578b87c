"""TruckRollTandem-v0's baselines: the LQR designs against python-control on the discretised
plant, zero current, the mirror, the measured gain of LQR-FF over closed valves on a lane change,
the registry beside the two-axle one, the suite's seeds and amplitudes, and bad input."""

from __future__ import annotations

import control
import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401  (registers the envs)
from agents.controllers.lqr import LQRPolicy
from agents.controllers.registry import make_baseline, make_tandem_baseline
from agents.controllers.tandem_lqr import (
    DEFAULT_CURRENT_WEIGHT,
    TandemLQRFeedforwardPolicy,
    TandemLQRPolicy,
    _filters,
    design_filter_names,
    design_system,
    mirror_action,
    mirror_signs_and_order,
)
from agents.evaluation import tandem as tev
from agents.evaluation.suite import EVAL_SUITE
from truckroll_env.tandem import simulation as tsim
from truckroll_env.tandem.discrete import DiscreteTandem
from truckroll_env.units import KMH

SPEED = 80 * KMH


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("TruckRollTandem-v0")


@pytest.fixture(scope="module")
def ff(env: gym.Env) -> TandemLQRFeedforwardPolicy:
    return TandemLQRFeedforwardPolicy(env)


def test_gain_is_dlqr_on_the_exactly_discretised_plant(env: gym.Env,
                                                       ff: TandemLQRFeedforwardPolicy) -> None:
    """The design's plant is the env's exact step (DiscreteTandem, the road's hold apart) in the
    observed coordinates; its filters reproduce the env's weighted seat signals step by step;
    its gain is control.dlqr's on that plant, to round-off."""
    config = env.unwrapped.config
    design = ff.design(SPEED)
    plant = tsim.build_tandem_plant(SPEED, config.truck, config.actuators, config.bars, True,
                                    config.dt).model.plant  # fmt: skip
    disc = DiscreteTandem(plant, config.dt, filters=_filters())
    observed = tsim.observed_states(config)
    n_z, n_p = len(observed), plant.n_states
    T = tsim.TandemStepModel(plant, _filters()).state_map(observed)
    Ti = np.linalg.pinv(T)
    # the dropped directions (lateral shift, turn of the heading) are invariant: exact reduction
    assert np.abs(T @ plant.A @ (np.eye(n_p) - Ti @ T)).max() < 1e-12 * np.abs(plant.A).max()
    scale = tsim.observation_scales(config)[:n_z]
    G = tsim.action_expansion(config)
    Ad = T @ disc.Ad[:n_p, :n_p] @ Ti / scale[:, None] * scale[None, :]
    Bd = T @ disc.B_current[:n_p] @ G / scale[:, None]
    bd = T @ disc.B_delta[:n_p] / scale * 0.1
    assert np.abs(design.A[:n_z, :n_z] - Ad).max() < 1e-8 * np.abs(Ad).max()
    assert np.abs(design.B[:n_z] - Bd).max() < 1e-8 * np.abs(Bd).max()
    assert np.abs(design.A[:n_z, -2] - bd).max() < 1e-8 * np.abs(bd).max()
    # the design's filters reproduce the env's weighted seat signals: 30 steps, no road
    rng = np.random.default_rng(1)
    x = np.concatenate([Ti @ (rng.normal(0, 0.2, n_z) * scale), np.zeros(_filters().n_states)])
    n = n_z + len(design_filter_names())
    s = np.concatenate([T @ x[:n_p] / scale, np.zeros(n - n_z)])
    aw = disc.output_map(list(tsim.WEIGHTED_OUTPUTS))
    for _ in range(30):
        a, delta = rng.uniform(-1, 1, 6), rng.uniform(-0.05, 0.05)
        x = disc.step(x, delta, G @ a, np.zeros((disc.substeps + 1, 6)))
        s = design.A[:n, :n] @ s + design.B[:n] @ a + design.A[:n, n] * delta / 0.1
        assert np.allclose(s[:n_z], T @ x[:n_p] / scale, rtol=0, atol=1e-7)
        env_aw = aw.C @ x
        assert np.abs(design.aw_map @ s[n_z:] - env_aw).max() < 1e-7 * np.abs(env_aw).max()
    A = design.A.copy()
    A[:n_z, :n_z], A[:n_z, -2] = Ad, bd
    B = design.B.copy()
    B[:n_z] = Bd
    K, _, _ = control.dlqr(A, B, design.Q, design.R)
    assert np.abs(np.asarray(K) - design.K).max() < 1e-6 * np.abs(design.K).max()
    assert np.abs(design.closed_loop_poles).max() < 1.0
    # the applied gain: K without its filter columns, a stable loop at every speed of the suite
    assert np.array_equal(design.K_applied, np.delete(design.K, range(n_z, n), axis=1))
    for kmh in (60, 80, 100):
        assert np.abs(ff.design(kmh * KMH).applied_poles).max() < 1.0
    # the cost's input weight is the env's: w_i / n_actions on the normalised actions
    assert np.allclose(design.R, np.eye(6) * DEFAULT_CURRENT_WEIGHT / 6)


def test_zero_current_and_zero_action_at_rest(env: gym.Env,
                                              ff: TandemLQRFeedforwardPolicy) -> None:
    obs_dim = env.observation_space.shape[0]
    rest = np.zeros(obs_dim)
    rest[tsim.observation_names(env.unwrapped.config).index("speed")] = 0.8  # 80 / 100 km/h
    zero = make_tandem_baseline("zero", env.unwrapped)
    assert np.array_equal(zero.predict(rest)[0], np.zeros(6))
    for policy in (ff, TandemLQRPolicy(env)):
        assert np.array_equal(policy.predict(rest)[0], np.zeros(6))


def test_mirrored_observations_give_mirrored_currents(env: gym.Env,
                                                      ff: TandemLQRFeedforwardPolicy) -> None:
    """Any observation sequence and its mirror image: mirrored currents, step by step (the gain
    and the filter predictor commute with the mirror), to round-off."""
    config = env.unwrapped.config
    names = tsim.observation_names(config)
    signs, order = mirror_signs_and_order(names)
    rng = np.random.default_rng(3)
    obs = rng.normal(0, 0.05, (40, len(names)))
    obs[:, names.index("speed")] = 0.8
    antisymmetric = gym.make("TruckRollTandem-v0", action_mode="antisymmetric")
    for policy in (ff, TandemLQRPolicy(env), TandemLQRFeedforwardPolicy(antisymmetric)):
        a = np.asarray(policy.predict(obs)[0], dtype=float)
        b = np.asarray(policy.predict(signs * obs[:, order])[0], dtype=float)
        assert 0.05 < np.abs(a).max() < 1  # something to mirror, unclipped
        assert a.shape[1] == policy.action_dim
        assert np.abs(b - mirror_action(a)).max() < 1e-6  # float32 actions
    # the gains themselves: K M_s = M_a K on the design coordinates, applied and full (measured
    # 1.2e-8 of the largest entry: the exponential's round-off through the Riccati solution)
    design = ff.design(SPEED)
    coords = (*tsim.observed_states(config), "delta_f", "delta_f_rate")
    s, o = mirror_signs_and_order(coords)
    M_s = np.eye(len(coords))[o] * s[:, None]
    M_a = np.eye(6)[[1, 0, 3, 2, 5, 4]]
    assert np.abs(design.K_applied @ M_s - M_a @ design.K_applied).max() < 1e-7 * np.abs(
        design.K_applied).max()
    full = (*tsim.observed_states(config), *design_filter_names(), "delta_f", "delta_f_rate")
    s_f, o_f = mirror_signs_and_order(full)
    M_f = np.eye(len(full))[o_f] * s_f[:, None]
    assert np.abs(design.K @ M_f - M_a @ design.K).max() < 1e-7 * np.abs(design.K).max()


def test_lqr_ff_lowers_the_peak_of_closed_valves_on_the_dlc() -> None:
    """dlc_60_B of the suite (seed 11 000, 5.023 deg, class B; measured by `python -m
    agents.evaluation.tandem suite`): closed valves 0.7830, LQR-FF 0.6908 (-11.8 %), and a better
    ride, a_v 1.387 -> 1.112 m/s^2."""
    case = tev.select_cases(["dlc_60_B"])[0]
    zero = tev.evaluate_policy("zero", [case])["episodes"][0]
    lqr_ff = tev.evaluate_policy("lqr_ff", [case])["episodes"][0]
    assert zero["peak_R"] == pytest.approx(0.7830, abs=2e-3)
    assert lqr_ff["peak_R"] == pytest.approx(0.6908, abs=2e-3)
    assert lqr_ff["peak_R"] < zero["peak_R"] - 0.08
    assert zero["a_v"] == pytest.approx(1.387, abs=5e-3)
    assert lqr_ff["a_v"] == pytest.approx(1.112, abs=5e-3)
    assert zero["relief_steps"] == 0 and lqr_ff["relief_steps"] <= 4 and not lqr_ff["rollover"]


def test_registry_keeps_the_two_axle_baselines_and_adds_the_tandem_ones(env: gym.Env) -> None:
    two = gym.make("TruckRoll-v0")
    assert type(make_baseline("lqr", two.unwrapped)) is LQRPolicy
    assert type(make_baseline("lqr", env.unwrapped)) is TandemLQRPolicy
    assert type(make_baseline("lqr_ff", env.unwrapped)) is TandemLQRFeedforwardPolicy
    passive_env = gym.make("TruckRollTandem-v0", actuated=False)
    passive = make_tandem_baseline("passive", passive_env.unwrapped)
    assert passive.predict(np.zeros(passive_env.observation_space.shape[0]))[0].shape == (6,)
    policy = make_tandem_baseline("lqr", env.unwrapped, comfort=0.05, load_transfer=2.0)
    assert (policy.weights.comfort, policy.weights.load_transfer) == (0.05, 2.0)


def test_bad_input_names_the_field(env: gym.Env) -> None:
    with pytest.raises(ValueError, match="unknown tandem baseline 'mpc'"):
        make_tandem_baseline("mpc", env.unwrapped)
    with pytest.raises(ValueError, match="comfort must be a finite number >= 0, got -1"):
        TandemLQRPolicy(env, comfort=-1)
    with pytest.raises(ValueError, match="load_transfer .* got nan"):
        TandemLQRFeedforwardPolicy(env, load_transfer=float("nan"))
    with pytest.raises(ValueError, match="current must be > 0"):
        make_tandem_baseline("lqr", env.unwrapped, current=0.0)
    with pytest.raises(ValueError, match="unknown weight 'roll'"):
        make_tandem_baseline("lqr_ff", env.unwrapped, roll=1.0)
    with pytest.raises(ValueError, match="'zero' has no design weights, got comfort"):
        make_tandem_baseline("zero", env.unwrapped, comfort=0.1)
    with pytest.raises(ValueError, match="actuated=False"):
        make_tandem_baseline("passive", env.unwrapped)
    with pytest.raises(ValueError, match="actuated must be True"):
        TandemLQRPolicy(gym.make("TruckRollTandem-v0", actuated=False))
    with pytest.raises(ValueError, match="unknown case 'dlc_100_B'"):
        tev.select_cases(["dlc_100_B"])
    with pytest.raises(ValueError, match="env must be a TruckRollTandem env"):
        TandemLQRPolicy(gym.make("TruckRoll-v0"))
    with pytest.raises(ValueError, match="actuated must be True"):
        design_system(tsim.TandemConfig(actuated=False), SPEED, tsim.TandemConfig().reward_weights)


def test_suite_seeds_and_amplitudes() -> None:
    """Seeds from 11 000, disjoint from training (< 10 000) and from TruckRoll-v0's suite; the
    B and C cases of a manoeuvre share a seed; the fixed amplitudes are the env's calibration to
    a closed-valve peak of 0.6 on a flat road."""
    seeds = {c.seed for c in tev.TANDEM_SUITE}
    assert min(seeds) >= 11_000 and not seeds & {c.seed for c in EVAL_SUITE}
    assert len(tev.TANDEM_SUITE) == 6 and len(seeds) == 3
    assert not {c.seed for c in tev.tandem_cases(tev.TUNING_SEED_BASE)} & seeds
    env = gym.make("TruckRollTandem-v0")
    for case in tev.TANDEM_SUITE[::2]:
        options = {k: v for k, v in case.options.items() if k != "amplitude_deg"}
        _, info = env.reset(seed=case.seed, options={**options, "target_peak_load_transfer": 0.6})
        assert info["amplitude_deg"] == pytest.approx(case.amplitude_deg, abs=6e-4)


def test_cli(capsys: pytest.CaptureFixture[str]) -> None:
    assert tev.main(["suite", "--cases", "fishhook_80_B", "--baselines", "passive"]) == 0
    out = capsys.readouterr().out
    assert "| passive | - |" in out and "fishhook_80_B" in out
    assert tev.main(["suite", "--cases", "nope"]) == 2
    assert "unknown case 'nope'" in capsys.readouterr().err
