"""The clairvoyant bound (agents/bounds/clairvoyant.py): its laws, on short, coarse episodes.

dt = 0.05 s over 5 s (100 steps) keeps every LP under a second while the limits still bind: in the
80 km/h double lane change of 2.2 deg the relief pressure and the 6 deg travel limit are both
active at the optimum, as at dt = 0.02 s over 10 s (docs/oracle.md).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.bounds import __main__ as bounds_cli
from agents.bounds.clairvoyant import BoundResult, ReplayPolicy, clairvoyant_bound, simulate_actions
from truckroll_env import simulation as sim
from truckroll_env.model import PRESSURE_INDEX
from truckroll_env.units import DEG

DT = 0.05
STEPS = 100  # 5 s
TOL = 1e-6  # solver tolerance on the peak (relative to order-one |R|)


def _episode(config: sim.EnvConfig, manoeuvre: str = "dlc", speed_kmh: float = 80.0,
             amplitude_deg: float = 2.2) -> sim.Episode:  # fmt: skip
    options = {"manoeuvre": manoeuvre, "speed_kmh": speed_kmh, "amplitude_deg": amplitude_deg}
    return sim.draw_episode(config, np.random.default_rng(0), options)


@pytest.fixture(scope="module")
def config() -> sim.EnvConfig:
    return sim.EnvConfig(dt=DT)


@pytest.fixture(scope="module")
def dlc80(config: sim.EnvConfig) -> sim.Episode:
    return _episode(config)


@pytest.fixture(scope="module")
def bound80(dlc80: sim.Episode, config: sim.EnvConfig) -> BoundResult:
    return clairvoyant_bound(dlc80, config, STEPS)


@pytest.fixture(scope="module")
def free80(dlc80: sim.Episode, config: sim.EnvConfig) -> BoundResult:
    return clairvoyant_bound(dlc80, config, STEPS, travel_limit=False)


def test_bound_at_or_below_zero_current_which_is_feasible(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult
) -> None:
    zero = simulate_actions(dlc80, config, None, STEPS)
    # zero current is a feasible point of the LP (within every limit) ...
    assert np.abs(zero.pressures).max() < config.actuator.P_s
    assert max(np.abs(zero.susp_roll_f).max(), np.abs(zero.susp_roll_r).max()) < (
        config.vehicle.susp_roll_max
    )
    assert not zero.relief.any()
    # ... so the optimum is at or below it; here far below (about half)
    assert bound80.peak <= zero.peak + TOL
    assert bound80.peak < 0.6 * zero.peak


@pytest.mark.parametrize(("seed", "scale"), [(1, 0.01), (2, 0.03), (3, 0.05)])
def test_bound_at_or_below_any_feasible_sequence(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult, seed: int, scale: float
) -> None:
    """Random current sequences that respect every limit never beat the bound.

    Small ones: held for long, a current of a few % of ``i_max`` already drives the pressure to
    ``P_s`` (the valve's steady pressure gain is ``K_x K_v / (K_p + C_tp)``, 30 times ``P_s`` at
    ``i_max``), so large random currents open the relief valves.
    """
    rng = np.random.default_rng(seed)
    a = scale * np.repeat(rng.uniform(-1, 1, (STEPS // 10, 2)), 10, axis=0)
    actions = np.column_stack([-a[:, 0], a[:, 0], -a[:, 1], a[:, 1]])
    run = simulate_actions(dlc80, config, actions, STEPS)
    assert not run.relief.any()
    assert max(np.abs(run.susp_roll_f).max(), np.abs(run.susp_roll_r).max()) <= (
        config.vehicle.susp_roll_max
    )
    assert bound80.peak <= run.peak + TOL


@pytest.mark.parametrize("policy_name", ["LQRPolicy", "LQRFeedforwardPolicy"])
def test_bound_at_or_below_lqr(policy_name: str) -> None:
    """The LQRs of agents/controllers/lqr.py (written alongside; skipped while absent) do not beat the bound."""
    lqr = pytest.importorskip("agents.controllers.lqr")
    policy_cls = getattr(lqr, policy_name, None)
    if policy_cls is None:
        pytest.skip(f"agents.controllers.lqr has no {policy_name}")
    env = gym.make("TruckRoll-v0", dt=DT, max_episode_steps=STEPS)
    policy = policy_cls(env)
    policy.reset()
    obs, info = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 80.0,
                                           "amplitude_deg": 2.2})  # fmt: skip
    bound = clairvoyant_bound(env.unwrapped.episode, env.unwrapped.config, STEPS)
    peak, done = 0.0, False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        peak = max(peak, abs(info["R_f"]), abs(info["R_r"]))
        done = terminated or truncated
    assert bound.peak <= peak + TOL
    assert bound.peak < 0.8 * peak


def test_every_constraint_holds_and_the_prediction_is_the_plant(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult
) -> None:
    r, act = bound80, config.actuator
    assert r.status == 0 and r.steps == STEPS and r.dt == pytest.approx(DT)
    assert r.currents.shape == r.actions.shape == (STEPS, 4)
    np.testing.assert_allclose(r.currents, r.actions * act.i_max)
    assert np.abs(r.actions).max() <= 1.0
    np.testing.assert_array_equal(r.actions[:, 0], -r.actions[:, 1])  # antisymmetric
    np.testing.assert_array_equal(r.actions[:, 2], -r.actions[:, 3])
    limit = config.vehicle.susp_roll_max
    assert r.peak_susp_roll <= limit * (1 + 1e-7)
    assert np.abs(r.pressures).max() <= act.P_s
    assert r.peak == pytest.approx(max(np.abs(r.R_f).max(), np.abs(r.R_r).max()))
    # the limits bind here: the travel and relief limits are reached, and currents saturate
    assert r.peak_susp_roll > limit * (1 - 1e-6)
    assert np.abs(r.pressures).max() > act.P_s * (1 - 1e-5)
    assert np.isclose(np.abs(r.actions), 1.0).any()
    # the 14-state plant of the env (with its relief clip) driven by the four currents
    run = simulate_actions(dlc80, config, r.actions, STEPS)
    assert not run.relief.any()
    for name in ("R_f", "R_r", "susp_roll_f", "susp_roll_r", "phi", "pressures"):
        pred, sim_ = getattr(r, name), getattr(run, name)
        np.testing.assert_allclose(sim_, pred, rtol=0, atol=1e-7 * np.abs(pred).max(), err_msg=name)


def test_the_pressure_stays_below_the_setting_at_every_sub_step_instant(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult
) -> None:
    """The LP bounds the pressures at the env's interior sub-step instants too (where the env
    decides whether a relief valve opens): checked on the 14-state model stepped at dt / K."""
    K = config.valve_substeps
    assert bound80.substep_pressures.shape == (STEPS, K - 1, 4)
    model = dlc80.plant.model
    Ad, Bd1, Bd2 = model.discretize(config.dt / K)
    x = np.zeros(model.n_states)
    steering = sim.steering_sequence(dlc80, STEPS)
    inner = np.zeros((STEPS, K - 1, 4))
    for k in range(STEPS):
        for j in range(K):
            x = Ad @ x + Bd1[:, 0] * steering[k] + Bd2 @ bound80.currents[k]
            if j < K - 1:
                inner[k, j] = x[PRESSURE_INDEX]
        np.testing.assert_allclose(x[PRESSURE_INDEX], bound80.pressures[k + 1], rtol=0,
                                   atol=1e-6 * config.actuator.P_s)  # fmt: skip
    np.testing.assert_allclose(inner, bound80.substep_pressures, rtol=0,
                               atol=1e-6 * config.actuator.P_s)  # fmt: skip
    P_s = config.actuator.P_s
    assert np.abs(inner).max() <= P_s * (1 - 1e-6) * (1 + 1e-9)
    # the interior rows bind: the optimum presses the pressure to the setting between step ends
    assert np.abs(inner).max() > P_s * (1 - 1e-5)
    between = np.abs(inner).max(axis=(1, 2)) > P_s * (1 - 1e-5)
    at_ends = np.abs(bound80.pressures[1:]).max(axis=1) > P_s * (1 - 1e-5)
    assert np.any(between & ~at_ends)


@pytest.mark.parametrize("action_mode", ["independent", "antisymmetric"])
def test_replay_in_the_env_reproduces_the_prediction(action_mode: str) -> None:
    env = gym.make("TruckRoll-v0", dt=DT, max_episode_steps=STEPS, action_mode=action_mode)
    obs, info = env.reset(seed=3, options={"manoeuvre": "dlc", "speed_kmh": 90.0,
                                           "amplitude_deg": 2.2})  # fmt: skip
    bound = clairvoyant_bound(env.unwrapped.episode, env.unwrapped.config, STEPS)
    policy = ReplayPolicy(bound, env.observation_space.shape[0], action_mode)
    R = [(info["R_f"], info["R_r"])]
    done, relief, steps = False, False, 0
    while not done:
        action, _ = policy.predict(obs, episode_start=np.array([steps == 0]))
        obs, _, terminated, truncated, info = env.step(action)
        R.append((info["R_f"], info["R_r"]))
        relief |= info["relief_active"]
        assert not info["lift_off"]
        done, steps = terminated or truncated, steps + 1
    assert steps == STEPS and not relief
    R = np.array(R)
    predicted = np.column_stack([bound.R_f, bound.R_r])
    np.testing.assert_allclose(R, predicted, rtol=0, atol=1e-6 * bound.peak)
    # zero current lifts a wheel here, the bound does not
    assert simulate_actions(env.unwrapped.episode, env.unwrapped.config, None, STEPS).peak > 1.0
    with pytest.raises(RuntimeError, match="only 100 steps"):
        policy.predict(obs)
    policy.reset()
    np.testing.assert_allclose(policy.predict(obs)[0], policy._actions[0], atol=1e-7)


def test_travel_limit_monotone_and_it_binds(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult, free80: BoundResult
) -> None:
    limits = [4.0, 6.0, 8.0, 10.0]
    peaks = [clairvoyant_bound(dlc80, config, STEPS, susp_roll_max=d * DEG).peak for d in limits]
    assert peaks[1] == pytest.approx(bound80.peak, abs=TOL)
    assert all(
        a >= b - TOL for a, b in zip(peaks[:-1], peaks[1:], strict=True)
    )  # looser limit, lower bound
    assert all(p >= free80.peak - TOL for p in peaks)
    assert free80.susp_roll_max is None
    # the limit binds: without it the optimum leans the body further and lowers the peak
    assert free80.peak < bound80.peak - 1e-3
    assert free80.peak_susp_roll > bound80.peak_susp_roll + 1.0 * DEG
    assert peaks[0] > bound80.peak + 1e-3


def test_tiny_current_limit_approaches_zero_current(config: sim.EnvConfig) -> None:
    zero_peak = None
    for i_max, rel in ((1e-6, 2e-3), (1e-8, 2e-5)):
        tiny = sim.EnvConfig(dt=DT, actuator=config.actuator.replace(i_max=i_max))
        episode = _episode(tiny)
        zero_peak = simulate_actions(episode, tiny, None, STEPS).peak
        peak = clairvoyant_bound(episode, tiny, STEPS).peak
        assert peak <= zero_peak + TOL
        assert peak == pytest.approx(zero_peak, rel=rel)
    assert zero_peak is not None


def test_homogeneous_in_steering_and_limits_together_superlinear_in_steering(
    config: sim.EnvConfig, dlc80: sim.Episode
) -> None:
    """The LP is exactly homogeneous when the steering and every limit scale together.

    With the steering alone doubled, the limits bind harder: the peak more than doubles
    (convexity: bound(2 delta, L) = 2 bound(delta, L / 2) >= 2 bound(delta, L)). With no limit
    active at all the peak would be 0, so plain homogeneity in the amplitude has no case to test.
    """
    act, veh = config.actuator, config.vehicle
    base = clairvoyant_bound(dlc80, config, STEPS, tie_break=0.0)
    doubled = sim.EnvConfig(
        dt=DT,
        actuator=act.replace(i_max=2 * act.i_max, P_s=2 * act.P_s),
        vehicle=veh.replace(susp_roll_max=2 * veh.susp_roll_max),
    )
    both = clairvoyant_bound(_episode(doubled, amplitude_deg=4.4), doubled, STEPS, tie_break=0.0)
    assert both.peak == pytest.approx(2 * base.peak, rel=1e-6)
    only_steering = clairvoyant_bound(_episode(config, amplitude_deg=4.4), config, STEPS)
    assert only_steering.peak > 2 * base.peak * 1.05


def test_tie_break_costs_almost_nothing_and_tidies(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult
) -> None:
    raw = clairvoyant_bound(dlc80, config, STEPS, tie_break=0.0)
    assert raw.peak <= bound80.peak <= raw.peak + 1e-6 * np.abs(bound80.actions).sum()
    assert bound80.peak - raw.peak < 1e-4
    assert np.abs(bound80.actions).sum() <= np.abs(raw.actions).sum() + 1e-6


def test_infeasible_limits_raise_runtime_error_naming_the_status(config: sim.EnvConfig) -> None:
    """No actuator force (P_s = 1 kPa) cannot hold the body within 0.1 deg of the axles."""
    weak = sim.EnvConfig(dt=DT, actuator=config.actuator.replace(P_s=1e3))
    with pytest.raises(RuntimeError, match=r"status 2: The problem is infeasible"):
        clairvoyant_bound(_episode(weak), weak, STEPS, susp_roll_max=0.1 * DEG)


def test_relaxed_relief_is_a_lower_bound_of_the_bound(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult
) -> None:
    relaxed = clairvoyant_bound(dlc80, config, STEPS, relax_relief=True)
    assert relaxed.peak <= bound80.peak + TOL
    assert np.abs(relaxed.substep_pressures).max() <= config.actuator.P_s * (1 + 1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"steps": 0}, "steps must be a positive integer, got 0"),
        ({"steps": 2.5}, "steps must be a positive integer, got 2.5"),
        ({"steps": True}, "steps must be a positive integer"),
        ({"tie_break": -1.0}, "tie_break must be a finite number >= 0, got -1.0"),
        ({"susp_roll_max": -0.1}, "susp_roll_max must be positive and finite, got -0.1"),
        ({"susp_roll_max": "x"}, "susp_roll_max must be a positive number, got 'x'"),
        ({"method": "simplex"}, "unknown method 'simplex'"),
    ],
)
def test_bad_arguments_raise_value_error(
    dlc80: sim.Episode, config: sim.EnvConfig, kwargs: dict, match: str
) -> None:
    args = {"steps": STEPS, **kwargs}
    with pytest.raises(ValueError, match=match):
        clairvoyant_bound(dlc80, config, **args)


def test_bad_objects_raise_value_error(dlc80: sim.Episode, config: sim.EnvConfig) -> None:
    with pytest.raises(ValueError, match="config must be"):
        clairvoyant_bound(dlc80, {"dt": DT}, STEPS)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="episode must be"):
        clairvoyant_bound("dlc", config, STEPS)  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match=r"episode.plant.dt = 0.05 s differs from config.dt = 0.02"
    ):
        clairvoyant_bound(dlc80, sim.EnvConfig(dt=0.02), STEPS)
    with pytest.raises(ValueError, match="result must be a BoundResult"):
        ReplayPolicy(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"actions must have shape \(100, 4\)"):
        simulate_actions(dlc80, config, np.zeros((100, 2)), STEPS)


def test_replay_rejects_batches_and_bad_modes(bound80: BoundResult) -> None:
    with pytest.raises(ValueError, match="unknown action_mode 'sym'"):
        ReplayPolicy(bound80, 17, "sym")
    with pytest.raises(ValueError, match="replays one episode, got a batch of 2"):
        ReplayPolicy(bound80).predict(np.zeros((2, 17)))


def test_cli_prints_the_bound_and_zero_current(capsys: pytest.CaptureFixture[str]) -> None:
    bounds_cli.main(["--manoeuvre", "dlc", "--speed-kmh", "80", "--amplitude-deg", "2.2",
                 "--dt", str(DT), "--seconds", "5"])  # fmt: skip
    out = capsys.readouterr().out
    config = sim.EnvConfig(dt=DT)
    episode = _episode(config)
    bound = clairvoyant_bound(episode, config, STEPS)
    zero = simulate_actions(episode, config, None, STEPS)
    assert f"zero current peak |R|     {zero.peak:.4f}" in out
    assert f"clairvoyant bound peak |R| {bound.peak:.4f}" in out
    assert f"peak suspension roll {bound.peak_susp_roll / DEG:.2f} deg" in out
    assert "travel limit 6.0 deg" in out
    bounds_cli.main(["--dt", str(DT), "--seconds", "5", "--no-travel-limit"])
    assert "travel limit none" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        bounds_cli.main(["--speed-kmh", "-5"])
    assert exc.value.code == 2
    assert math.isfinite(bound.solve_time)


def test_the_relaxed_form_is_a_floor_of_every_actuator_within_the_relief_setting(
    dlc80: sim.Episode, config: sim.EnvConfig, bound80: BoundResult
) -> None:
    """The relaxed form (force sources, |dP(t)| <= P_s at every instant): a floor for runs that
    open the relief valves, it does not need the valve, and it tightens with its resolution.

    Measured here (dt 0.05 s, 5 s): 0.117, 0.225, 0.258 at 1, 2, 4 sub-steps (0.266, 0.268,
    0.269 at 8, 16, 32: converged), the strict bound 0.478; LQR-FF opens the relief valves (0.804)
    and stays above it. Without the moments the same sub-steps give 0, 0.054, 0.144.
    """
    floors = [clairvoyant_bound(dlc80, config, STEPS, relax_relief=True, force_substeps=K).peak
              for K in (1, 2, 4)]  # fmt: skip
    assert floors == pytest.approx([0.1168, 0.2254, 0.2579], abs=2e-3)
    assert all(b > a for a, b in zip(floors, floors[1:], strict=False))  # finer, tighter
    assert floors[-1] < 0.6 * bound80.peak  # and far below the strict bound: the valve counts
    # the first moments carry the floor: without them the same resolution is far looser
    from agents.bounds import lp

    plain = lp.force_source_plant(dlc80.plant.model, config, 4, moments=False)
    with_moments = lp.force_source_plant(dlc80.plant.model, config, 4)
    assert np.all(with_moments.eps < 0.11 * plain.eps)  # measured: 0.047-0.10 of it
    # no valve in it: a current limit 20 000 times smaller gives the same floor
    weak = sim.EnvConfig(dt=DT, actuator=config.actuator.replace(i_max=1e-6))
    weak_floor = clairvoyant_bound(_episode(weak), weak, STEPS, relax_relief=True).peak
    assert weak_floor == pytest.approx(floors[-1], abs=1e-6)
    relaxed = clairvoyant_bound(dlc80, config, STEPS, relax_relief=True)
    assert np.abs(relaxed.substep_pressures).max() <= config.actuator.P_s * (1 + 1e-9)
    assert not np.any(relaxed.actions)
    with pytest.raises(ValueError, match="no currents to replay"):
        ReplayPolicy(relaxed)
    # LQR-FF opens the relief valves here (11 steps) and keeps off the stops: above the floor
    pytest.importorskip("control")
    from agents.controllers.lqr import LQRFeedforwardPolicy

    env = gym.make("TruckRoll-v0", dt=DT, max_episode_steps=STEPS)
    policy = LQRFeedforwardPolicy(env)
    policy.reset()
    obs, info = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 80.0,
                                           "amplitude_deg": 2.2})  # fmt: skip
    assert np.array_equal(env.unwrapped.episode.steering, dlc80.steering)
    peak, relief, contact, done = 0.0, 0, 0, False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        peak = max(peak, abs(info["R_f"]), abs(info["R_r"]))
        relief += int(info["relief_active"])
        contact += int(info["travel_violation"])
        done = terminated or truncated
    assert relief > 5 and contact == 0
    assert relaxed.peak <= peak
