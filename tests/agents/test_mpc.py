"""The MPC baselines: unconstrained they are the LQRs, constrained their predictions hold the limits.

Episodes use training-distribution manoeuvres (seeds < 10_000, speeds off the suite's grid).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
from agents.controllers.lqr import (
    LQRFeedforwardPolicy,
    LQRMultipliers,
    LQRPolicy,
    SteeringOscillator,
)
from agents.controllers.mpc import MPCPolicy, make_mpc
from tests.conftest import nominal
from truckroll_env import simulation as sim
from truckroll_env.model import AXLE_STATE_NAMES, STATE_NAMES, TruckModel

DLC_85 = nominal({"manoeuvre": "dlc", "speed_kmh": 85.0, "amplitude_deg": 2.2})
#: polishing solves the KKT system of the found active set exactly: the laws hold to round-off
EXACT = {"polishing": True, "polish_refine_iter": 20, "eps_abs": 1e-7, "eps_rel": 1e-7,
         "max_iter": 50_000}


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("TruckRoll-v0")


def _observations(env: gym.Env, steps: int, options: dict, seed: int = 3) -> np.ndarray:
    """Observations of an LQR-FF episode: states with steering, pressures and roll well away from 0."""
    policy = LQRFeedforwardPolicy(env)
    obs, _ = env.reset(seed=seed, options=options)
    out = []
    for _ in range(steps):
        out.append(obs.astype(np.float64))
        obs, *_ = env.step(policy.predict(obs)[0])
    return np.array(out)


@pytest.mark.parametrize(
    ("steering_model", "lqr_class"), [("none", LQRPolicy), ("oscillator", LQRFeedforwardPolicy)]
)
def test_unconstrained_first_move_is_the_lqr(env, steering_model, lqr_class) -> None:
    """Terminal cost = the Riccati P: with no constraint the first move is the LQR's (Bellman)."""
    observations = _observations(env, 110, {"manoeuvre": "dlc", "speed_kmh": 77.5,
                                            "amplitude_deg": 1.0})[::5]  # fmt: skip
    lqr = lqr_class(env)
    mpc = MPCPolicy(env, steering_model=steering_model, horizon_s=0.6, constraints=False,
                    osqp_settings=EXACT)
    expected = lqr.act(observations)
    got = mpc.act(observations)
    assert np.abs(expected).max() > 1e-3  # the moves are not trivially zero (the plain gain is small)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    # a shorter horizon with the same terminal cost gives the same move: it is P, not N
    short = MPCPolicy(env, steering_model=steering_model, horizon_s=0.1, constraints=False,
                      osqp_settings=EXACT)
    np.testing.assert_allclose(short.act(observations), expected, rtol=0, atol=1e-9)


def test_oscillator_prediction_is_the_lqr_ff_disturbance_model(env) -> None:
    """``w_k`` is the first state of ``expm(A_osc dt)^k (delta, delta')``, in scaled units."""
    mpc = MPCPolicy(env, horizon_s=0.5)
    obs = np.zeros(mpc.observation_dim)
    obs[sim.STATE_OBS_NAMES.index("delta_f")] = 0.3
    obs[sim.STATE_OBS_NAMES.index("delta_f_rate")] = -0.2
    w, d_N = mpc.predicted_steering(obs)
    osc = SteeringOscillator()
    wn, zeta = 2 * np.pi * osc.frequency_hz, osc.damping
    wd = wn * np.sqrt(1 - zeta**2)
    t = np.arange(26) * env.unwrapped.dt
    d0 = 0.3 * sim.SCALE_STEERING
    r0 = -0.2 * sim.SCALE_STEERING_RATE
    # the damped oscillator's closed form from (d0, r0)
    delta = np.exp(-zeta * wn * t) * (d0 * np.cos(wd * t) + (r0 + zeta * wn * d0) / wd * np.sin(wd * t))
    np.testing.assert_allclose(w * sim.SCALE_STEERING, delta[:25], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d_N[0] * sim.SCALE_STEERING, delta[25], rtol=0, atol=1e-12)


def test_preview_is_interpolated_then_continued_by_the_oscillator() -> None:
    env = gym.make("TruckRoll-v0", steering_preview=0.3)
    mpc = make_mpc(env, preview=True, horizon_s=0.5)
    assert mpc.name == "mpc_preview"
    obs = np.zeros(mpc.observation_dim)
    obs[sim.STATE_OBS_NAMES.index("delta_f")] = 0.0
    obs[len(sim.STATE_OBS_NAMES):] = [0.1, 0.2, 0.4]  # at 0.1, 0.2, 0.3 s
    w, d_N = mpc.predicted_steering(obs)
    np.testing.assert_allclose(w[:16], np.interp(np.arange(16) * 0.02, [0, 0.1, 0.2, 0.3],
                                                 [0, 0.1, 0.2, 0.4]), atol=1e-12)  # fmt: skip
    # from 0.3 s on: the oscillator from (0.4, slope of the last two samples = 2 per s)
    d = np.array([0.4, 2.0 * sim.SCALE_STEERING / sim.SCALE_STEERING_RATE])
    for k in range(15, 25):
        assert w[k] == pytest.approx(d[0], abs=1e-12)
        d = mpc._Adist @ d
    np.testing.assert_allclose(d_N, d, atol=1e-12)
    # a horizon inside the preview (0.16 s): the interpolation, and the secant slope at its end
    short = make_mpc(env, preview=True, horizon_s=0.16)
    w, d_N = short.predicted_steering(obs)
    np.testing.assert_allclose(w, np.interp(np.arange(8) * 0.02, [0, 0.1, 0.2], [0, 0.1, 0.2]),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(d_N, [0.16, 1.0 * sim.SCALE_STEERING / sim.SCALE_STEERING_RATE],
                               atol=1e-12)  # fmt: skip


def test_predicted_trajectory_holds_current_and_relief_limits(env) -> None:
    """A hard case (the LQR-FF opens the relief valves here): the optimum predicts within limits."""
    observations = _observations(env, 200, DLC_85)
    assert np.abs(observations[:, 6:14:2]).max() >= 1.0 - 1e-6  # the relief pressure is reached
    mpc = MPCPolicy(env)  # the defaults: 1 s, peak term, OSQP tolerance 1e-4
    relief = 1.0 - mpc.relief_margin
    tol = 1e-3  # OSQP's residual at its tolerance 1e-4; the 2 % margin under P_s is 20 times wider
    binding = 0
    for obs in observations[60::10]:
        pred = mpc.solve(obs)
        assert pred.status == "solved"
        assert np.abs(pred.u).max() <= 1.0 + tol
        binding += int(np.abs(pred.z[1:, [6, 8]]).max() > relief - 1e-3)
        assert np.abs(pred.z[1:, [6, 8]]).max() <= relief + tol
        # the predicted trajectory is the model's: z_{k+1} = A z_k + B u_k + e w_k
        prob = mpc.problem(obs[sim.STATE_OBS_NAMES.index("speed")] * mpc.scales[16])
        z_next = pred.z[:-1] @ prob.A.T + pred.u @ prob.B.T + np.outer(pred.steering, prob.e)
        np.testing.assert_allclose(pred.z[1:], z_next, atol=1e-5)
    assert binding > 0  # the relief constraint is active on some predictions: the test sees it bind


def _limit_steps(env: gym.Env, policy, steps: int) -> tuple[int, int]:
    """Stop-contact steps and relief steps of ``policy`` on the 85 km/h lane change."""
    obs, _ = env.reset(seed=7, options=DLC_85)
    policy.reset()
    violations = relief = 0
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        violations += int(info["travel_violation"])
        relief += int(info["relief_active"])
        assert not (terminated or truncated)
    return violations, relief


def test_no_travel_violation_on_a_lane_change(env) -> None:
    """The DLC of 85 km/h, 2.2 deg: the LQR-FF with the sweep's best weights that ignore the limit
    crosses it (measured: 10 steps on the stops, 90 with a relief valve open, since the valves act
    within the step; more than 20 stop steps when the env clipped the pressure at the step's end);
    ``mpc`` with the same weights and oscillator, holding both limits, touches neither."""
    aggressive = {"multipliers": LQRMultipliers(1.0, 1.0, 1.0),
                  "oscillator": SteeringOscillator(0.4, 0.1)}  # fmt: skip
    steps = 250  # the manoeuvre is over by 5 s
    assert _limit_steps(env, LQRFeedforwardPolicy(env, **aggressive), steps) == (10, 90)
    mpc = make_mpc(env, preview=False, horizon_s=1.0, **aggressive)
    assert _limit_steps(env, mpc, steps) == (0, 0)
    stats = mpc.solve_time_stats()
    assert stats["steps"] == steps and stats["max_ms"] >= stats["median_ms"] > 0
    assert stats["fallbacks"] == 0 and mpc.statuses == {"solved": steps}


def test_inactive_constraints_change_nothing(env) -> None:
    """A gentle lane change (0.3 deg): no limit binds, so the constrained MPC's move is LQR-FF's
    (without the peak term, which is not the LQR's cost)."""
    observations = _observations(env, 110, {"manoeuvre": "dlc", "speed_kmh": 77.5,
                                            "amplitude_deg": 0.3})[40::10]  # fmt: skip
    mpc = MPCPolicy(env, horizon_s=0.6, peak_weight=0.0, osqp_settings=EXACT)
    expected = LQRFeedforwardPolicy(env).act(observations)
    assert np.abs(expected).max() > 1e-2
    np.testing.assert_allclose(mpc.act(observations), expected, rtol=0, atol=1e-8)
    # with a peak term a limit binds (t >= |R_k|), and the move differs
    peaked = MPCPolicy(env, horizon_s=0.6, peak_weight=10.0)
    assert np.abs(peaked.act(observations) - expected).max() > 1e-3


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"steering_model": "future"}, "steering_model"),
        ({"horizon_s": 0.0}, "horizon_s"),
        ({"horizon_s": 0.001}, "horizon_s"),
        ({"horizon_s": float("nan")}, "horizon_s"),
        ({"relief_margin": 1.0}, "relief_margin"),
        ({"travel_margin": -0.1}, "travel_margin"),
        ({"travel_penalty": 0.0}, "travel_penalty"),
        ({"peak_weight": -1.0}, "peak_weight"),
        ({"multipliers": (1, 1, 1)}, "multipliers"),
        ({"oscillator": 0.6}, "oscillator"),
        ({"weights": {}}, "weights"),
        ({"constraints": 1}, "constraints"),
        ({"interior": "yes"}, "interior"),
        ({"relief_penalty": 0.0}, "relief_penalty"),
        ({"solver": "cvxopt"}, "solver"),
        ({"solver_settings": 5}, "solver_settings"),
        ({"steering_model": "preview"}, "steering_preview"),
    ],
)
def test_bad_arguments_raise(env, kwargs, name) -> None:
    with pytest.raises(ValueError, match=name):
        MPCPolicy(env, **kwargs)


def test_refuses_sensors_and_bad_preview_flag() -> None:
    with pytest.raises(ValueError, match="observation"):
        make_mpc(gym.make("TruckRoll-v0", observation="sensors"))
    with pytest.raises(ValueError, match="preview"):
        make_mpc(gym.make("TruckRoll-v0"), preview="yes")


def test_episodes_do_not_depend_on_the_previous_one(env) -> None:
    """``reset()`` starts the solver cold: the same episode gives the same actions after another."""
    mpc = make_mpc(env, preview=False)

    def actions(options: dict) -> np.ndarray:
        obs, _ = env.reset(seed=3, options=options)
        mpc.reset()
        out = []
        for _ in range(70):
            action = mpc.predict(obs)[0]
            out.append(action)
            obs, *_ = env.step(action)
        return np.array(out)

    gentle = {"manoeuvre": "dlc", "speed_kmh": 85.0, "amplitude_deg": 1.0}
    first = actions(gentle)
    actions(DLC_85)  # another episode on the same QP (same speed)
    np.testing.assert_array_equal(actions(gentle), first)


def test_relief_limit_holds_at_the_envs_interior_instants(env) -> None:
    """The interior rows are the env's sub-step instants (``truckroll_env.dynamics``), and the
    MPC's predicted pressure there is the env's own step product's sample, to round-off."""
    from truckroll_env.dynamics import (
        OUT_SAMPLES,
        Z_ACTION,
        Z_DELTA_NOW,
        step_matrix,
        substep_times,
    )
    from truckroll_env.model import AXLE_MAP, PRESSURE_INDEX

    mpc = MPCPolicy(env)
    config = env.unwrapped.config
    env.reset(seed=7, options=DLC_85)
    plant = env.unwrapped.episode.plant
    prob = mpc.problem(plant.model.speed)
    assert prob.interior == substep_times(config.dt, config.valve_substeps)[:-1]
    assert len(prob.interior) == 3 and prob.rows.names.count("relief interior") == 3 * 2 * mpc.horizon
    # over a whole step the scaled transition is the design's (one discretisation, two uses)
    from agents.controllers.mpc import scaled_transition

    model = TruckModel(plant.model.speed, vehicle=config.vehicle, actuator=config.actuator,
                       variant=config.variant).antisymmetric()  # fmt: skip
    A, B, e = scaled_transition(model, config, config.dt)
    np.testing.assert_array_equal(A, prob.A)
    np.testing.assert_array_equal(B, prob.B)
    np.testing.assert_array_equal(e, prob.e)
    # a state, move and steering: the env's sampled pressures against the MPC's prediction
    rng = np.random.default_rng(0)
    scales10 = np.array([sim.state_scales(config)[n] for n in AXLE_STATE_NAMES])
    z0 = rng.normal(size=10) * 0.3
    u, w = np.array([0.7, -0.4]), 0.5
    row = np.zeros(Z_ACTION + config.n_actions)
    row[: len(STATE_NAMES)] = AXLE_MAP.lift(z0 * scales10)
    row[Z_DELTA_NOW] = w * sim.SCALE_STEERING
    row[Z_ACTION:] = AXLE_MAP.expand(u)
    out = row @ step_matrix(plant, config)
    for k in range(len(prob.interior)):
        p14 = np.zeros(len(STATE_NAMES))
        p14[PRESSURE_INDEX] = out[OUT_SAMPLES + 4 * k : OUT_SAMPLES + 4 * (k + 1)]
        env_dp = (AXLE_MAP.projection @ p14 / scales10)[[6, 8]]
        mpc_dp = (prob.A_sub[k] @ z0 + prob.B_sub[k] @ u + prob.e_sub[k] * w)[[6, 8]]
        np.testing.assert_allclose(mpc_dp, env_dp, rtol=0, atol=1e-10)
        assert np.abs(env_dp).max() > 1e-3


def _mpc_observations(env: gym.Env, steps: int) -> np.ndarray:
    """Observations of the default MPC's own episode on the 85 km/h lane change."""
    mpc = make_mpc(env)
    obs, _ = env.reset(seed=7, options=DLC_85)
    out = []
    for _ in range(steps):
        out.append(obs.astype(np.float64))
        obs, *_ = env.step(mpc.predict(obs)[0])
    return np.array(out)


def test_relief_penalty_is_exact(env) -> None:
    """Where the relief limit can be held the soft rows hold it exactly: a hundred times the
    penalty gives the same move, on steps where the predicted pressure sits on the limit."""
    observations = _mpc_observations(env, 200)[60:200:4]
    base, stiff = MPCPolicy(env), MPCPolicy(env, relief_penalty=1e6)
    binding = 0
    for obs in observations:
        a, b = base.solve(obs), stiff.solve(obs)
        assert not a.fallback and not b.fallback
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-7)
        binding += int(np.abs(a.z[1:, [6, 8]]).max() > 1 - base.relief_margin - 1e-6)
    assert binding >= 3


def test_an_unconverged_solve_applies_the_shifted_plan(env) -> None:
    """A solve bounded at 2 iterations: every step that does not converge applies the last plan
    one step on (or, with no plan, LQR-FF's move clipped), counted per episode and in the
    evaluation's results; the solver's unconverged iterate is never applied."""
    from agents.evaluation.evaluate import run_episode
    from agents.evaluation.suite import Case

    mpc = MPCPolicy(env, solver_settings={"iter_limit": 2})
    obs, _ = env.reset(seed=7, options=DLC_85)
    mpc.reset()
    mpc.prepare(obs)
    previous = None
    for _ in range(150):
        pred = mpc.solve(obs)
        if pred.fallback:
            assert pred.status == "fallback: maximum iterations reached"
            if previous is None:
                lqr = LQRFeedforwardPolicy(env).act(obs[None])[0]
                np.testing.assert_array_equal(np.tile(pred.u[0], 2) * [-1, 1, -1, 1], lqr)
            else:
                np.testing.assert_array_equal(pred.u, np.vstack([previous.u[1:], previous.u[-1:]]))
        previous = pred
        obs, *_ = env.step(np.repeat(pred.u[0], 2) * [-1, 1, -1, 1])
    fallbacks = sum(n for s, n in mpc.statuses.items() if s.startswith("fallback"))
    assert fallbacks > 10 and mpc.episode_fallbacks == mpc.fallbacks == fallbacks
    assert mpc.statuses.get("solved", 0) > 0
    mpc.reset()
    assert mpc.episode_fallbacks == 0 and mpc.fallbacks == fallbacks
    result = run_episode(env, mpc, Case("dlc_85", 7, extra_options=tuple(DLC_85.items())))
    assert result.fallbacks == mpc.episode_fallbacks > 0
    assert result.max_step_ms >= result.mean_step_ms > 0


def test_osqp_solves_the_same_rows(env) -> None:
    """The sparse QP on OSQP and the condensed QP on DAQP: one problem, two solvers. OSQP runs to
    a tolerance of 1e-5 with polishing (at its default 1e-4 and 4000 iterations it does not always
    converge, and its polished answer measured up to 0.25 % above the optimum in cost); the optimum
    is flat, so the costs are compared: the active-set solution is never worse, and OSQP's within
    1 %."""
    observations = _mpc_observations(env, 90)[[70, 85]]
    daqp_mpc = MPCPolicy(env)
    osqp_mpc = MPCPolicy(env, solver="osqp", solver_settings={
        "eps_abs": 1e-5, "eps_rel": 1e-5, "polishing": True, "polish_refine_iter": 20,
        "max_iter": 50_000})  # fmt: skip
    prob = osqp_mpc.problem(observations[0][16] * osqp_mpc.scales[16])
    assert prob.n_constraints > prob.rows.n_rows  # the dynamics, the slacks' rows
    for obs in observations:
        a, b = daqp_mpc.solve(obs), osqp_mpc.solve(obs)
        assert a.status == "solved" and b.status == "solved"
        _, _, _, p = daqp_mpc._parameters(obs)
        peak = daqp_mpc._peak_so_far[0]
        cost_a, cost_b = prob.objective(a.u, p, peak), prob.objective(b.u, p, peak)
        assert cost_a <= cost_b + 1e-9 and cost_b - cost_a < 1e-2 * abs(cost_a)
