"""TruckRollTandem-v0: the env checkers, its physics against the plant, the road, the comfort
metric against the frequency domain, the relief valves as in the two-axle env, the load transfer
against the statics, the single and batched envs, the spec's arguments."""

from __future__ import annotations

import dataclasses
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import truckroll_env  # noqa: F401  (registers the envs)
from truckroll_env.manoeuvres import make_manoeuvre
from truckroll_env.ride.params import AXLES
from truckroll_env.tandem.comfort import WeightingFilters, comfort_frequency_domain
from truckroll_env.tandem.discrete import DiscreteTandem, road_hold
from truckroll_env.tandem.env import TruckRollTandemEnv
from truckroll_env.tandem.plant import DISTURBANCE_NAMES
from truckroll_env.tandem.road import RoadTable
from truckroll_env.tandem.sb3 import TruckRollTandemSB3VecEnv
from truckroll_env.tandem.simulation import (
    COMFORT_AXES,
    TandemConfig,
    TandemEpisode,
    build_tandem_plant,
    observation_names,
)
from truckroll_env.tandem.sizing import roll_centre_height
from truckroll_env.tandem.vector import TruckRollTandemVectorEnv

ENV_ID = "TruckRollTandem-v0"
#: straight running (a step steer of 1e-9 deg at 3 s): the road alone moves the truck
STRAIGHT = {"manoeuvre": "step", "amplitude_deg": 1e-9, "onset_s": 3.0}
FIELDS = [f.name for f in dataclasses.fields(TandemConfig)]


def run(env: gym.Env, steps: int, action=None, seed: int = 0, options: dict | None = None):
    """States (after each step, the reset's first), infos and rewards of ``steps`` steps."""
    env.reset(seed=seed, options=options)
    base = env.unwrapped
    n = base.action_space.shape[0]
    states, infos = [base.state.copy()], []
    for k in range(steps):
        a = np.zeros(n, np.float32) if action is None else action(k, n)
        *_, terminated, truncated, info = env.step(a)
        states.append(base.state.copy())
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(states), infos


@pytest.mark.parametrize("kwargs", [{}, {"action_mode": "antisymmetric"}, {"actuated": False}])
def test_gymnasium_and_sb3_env_checkers(kwargs: dict) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    kwargs = {**kwargs, "lead_in_s": 1.0}  # the checkers reset often: a short lead-in
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checkers' warnings are failures here
        check_env(gym.make(ENV_ID, **kwargs).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(ENV_ID, **kwargs), warn=True)


def test_zero_current_is_the_plants_exact_step_and_the_lead_in_its_road() -> None:
    """Closed valves on a class B road at 60 km/h (no relief valve opens): every state of the
    env's episode (plant and weighting filters) equals the plant's own exact step
    (:class:`DiscreteTandem`, built apart from the core) from the same start, to 1e-9 of each
    state's range, and so do ``R_i`` and the weighted accelerations; the start is the plant's
    step over the lead-in's road from the static state on its first knot."""
    env = gym.make(ENV_ID)
    options = {"manoeuvre": "dlc", "speed_kmh": 60, "road_class": "B",
               "target_peak_load_transfer": 0.5}  # fmt: skip
    states, infos = run(env, 300, options=options)
    assert not any(i["relief_active"] or i["travel_violation"] for i in infos)
    episode = env.unwrapped.episode
    model = episode.plant.model
    disc = DiscreteTandem(model.plant, 0.02, 4, "foh", WeightingFilters(COMFORT_AXES))
    lead = episode.lead_steps
    x = model.static_state(episode.road.steps(-lead, 1)[0, 0])
    for knots in episode.road.steps(-lead, lead):
        x = disc.step(x, 0.0, None, knots)
    scale = np.abs(states).max(axis=0) + 1e-30
    np.testing.assert_array_less(np.abs(x - states[0]) / scale, 1e-9)
    X, Y = disc.simulate(episode.road, 300, ["R_1", "R_2", "R_3", "aw_y", "aw_z", "aw_roll"],
                         x0=states[0], steering=episode.steering[:301])  # fmt: skip
    np.testing.assert_array_less(np.abs(X - states) / scale, 1e-9)
    env_y = np.array([[i[k] for k in ("R_1", "R_2", "R_3", "aw_y", "aw_z", "aw_roll")]
                      for i in infos])  # fmt: skip
    np.testing.assert_allclose(env_y, Y, rtol=0, atol=1e-9 * np.abs(Y).max(axis=0).max())
    assert max(i["episode_peak_R"] for i in infos) > 0.4  # the manoeuvre was driven


def test_passive_env_is_the_passive_plant() -> None:
    """``actuated=False``: the plant without actuators (the ride model's, pinned in
    ``test_plant``), stepped exactly; no relief, the action ignored."""
    env = gym.make(ENV_ID, actuated=False)
    assert env.observation_space.shape == (32,) and env.action_space.shape == (6,)
    rng = np.random.default_rng(0)
    states, infos = run(env, 150, action=lambda k, n: rng.uniform(-1, 1, n).astype(np.float32),
                        options={**STRAIGHT, "speed_kmh": 80, "road_class": "C"})  # fmt: skip
    episode = env.unwrapped.episode
    plant = episode.plant.model.plant
    assert plant.n_states == 28 and not plant.laws
    disc = DiscreteTandem(plant, 0.02, 4, "foh", WeightingFilters(COMFORT_AXES))
    X, _ = disc.simulate(episode.road, 150, x0=states[0], steering=episode.steering[:151])
    scale = np.abs(states).max(axis=0) + 1e-30
    np.testing.assert_array_less(np.abs(X - states) / scale, 1e-9)
    assert not any(i["relief_active"] for i in infos) and infos[0]["F_act"].shape == (0,)


@pytest.mark.parametrize(("actuated", "road_class", "speed"), [(False, "C", 80), (True, "B", 60)])
def test_comfort_through_the_env_is_the_ride_frequency_domain(actuated, road_class, speed) -> None:
    """A straight run through the env (one episode after its lead-in; the road periodic over it,
    so its mean square is the line spectrum's): the running ISO 2631-1 values in ``info`` at the
    end equal :mod:`truckroll_env.ride`'s frequency-domain result on the plant to 1 %, per axis
    and in total (measured: within 0.4 %). Passive on class C, closed valves on class B (where no
    relief valve opens: the frequency domain is linear)."""
    env = gym.make(ENV_ID, actuated=actuated)
    _, infos = run(env, 625, options={**STRAIGHT, "speed_kmh": speed, "road_class": road_class})
    assert len(infos) == 625 and not any(i["relief_active"] for i in infos)
    plant = env.unwrapped.episode.plant.model.plant
    fd = comfort_frequency_domain(plant, road_class, 0.0, COMFORT_AXES)
    last = infos[-1]
    for axis in COMFORT_AXES:
        assert last[f"a_w_{axis}"] == pytest.approx(fd[axis], rel=0.01), axis
    assert last["a_v"] == pytest.approx(fd["a_v"], rel=0.01)
    # the reward's comfort terms sum to w_c K a_v^2 exactly
    w_c = env.unwrapped.config.reward_weights.comfort
    total = sum(i["cost_comfort"] for i in infos)
    assert total == pytest.approx(w_c * 625 * last["a_v"] ** 2, rel=1e-12)


def _reference_step(model, x, w, delta, currents, P_s, fine: int):
    """A control step by brute force, apart from the env's: ``fine`` exact sub-steps of the
    40-state plant with the road linear over each (:func:`road_hold`), each relief valve opened
    where its pressure passes ``P_s`` at a sub-step's end (set back to it) and shut where its
    shut-valve rate turns inward. ``w``: the step's five knots."""
    plant = model.plant
    P = plant.pressure_index
    n_d, n_i = len(DISTURBANCE_NAMES), plant.n_inputs
    held = np.sign(x[P]) * (np.abs(x[P]) >= P_s)
    road, rate = list(range(1, 7)), list(range(7, 13))
    cols = [0, *range(n_d, n_d + 2 * n_i + 1)]  # delta, currents, inflows, 1
    c = np.concatenate([[delta], currents, np.zeros(n_i), [1.0]])
    A_free, B_free = plant.hydraulic_system()
    systems = {}
    per = fine // (w.shape[0] - 1)
    for k in range(fine):
        key = tuple(int(h) for h in held)
        if key not in systems:
            A, B = plant.hydraulic_system(key)
            systems[key] = road_hold(A, B[:, cols], B[:, road], B[:, rate], 0.02 / fine, 1)
        Ad, Bh, Br = systems[key]
        j, s = divmod(k, per)
        w0 = w[j] + (w[j + 1] - w[j]) * s / per
        w1 = w[j] + (w[j + 1] - w[j]) * (s + 1) / per
        x = Ad @ x + Bh @ c + Br[:, 0] @ w0 + Br[:, 1] @ w1
        p = x[P]
        d = np.zeros(n_d)
        d[0], d[road], d[rate] = delta, w1, (w1 - w0) / (0.02 / fine)
        r = (A_free @ x + B_free[:, :n_d] @ d + B_free[:, n_d : n_d + n_i] @ currents)[P]
        opens = (held == 0) & (np.abs(p) > P_s)
        shuts = (held != 0) & (held * r < 0)
        held = np.where(opens, np.sign(p), np.where(shuts, 0.0, held))
        x[P] = np.where(held != 0, held * P_s, p)
    return x


def test_relief_valves_act_within_the_step_as_in_the_two_axle_env() -> None:
    """Full antisymmetric currents changing side every 0.1 s on a class C road: every step of the
    env (4 sub-steps, events to 2**-10 of one) ends where a brute-force step of 256 sub-steps
    with the valves acting at each ends, within 1e-3 of each state's range; no actuator ever
    pulls past ``A_p P_s``, and the relief valves opened and shut many times."""
    env = gym.make(ENV_ID)
    env.reset(seed=3, options={**STRAIGHT, "speed_kmh": 70, "road_class": "C"})
    core = env.unwrapped.core
    model = core.episodes[0].plant.model
    P_s, n = core.layout.P_s, model.n_plant
    push = np.array([-1, 1, -1, 1, -1, 1], np.float32)
    trace, relief, forces = [], 0, []
    for k in range(60):
        x0 = core.state[0, :n].copy()
        knots = core._step_knots(np.array([0]), np.array([k]))[0].reshape(5, 6)
        delta = float(core._steering[0, k])
        *_, terminated, _, info = env.step(push * (1 if (k // 5) % 2 else -1))
        assert not terminated
        relief += info["relief_active"]
        forces.append(np.abs(info["F_act"]) / np.array([a.max_force for a in model.plant.actuators
                                                        for _ in range(2)]))  # fmt: skip
        trace.append((x0, knots, delta, info["currents"], core.state[0, :n].copy(),
                      info["travel_violation"]))  # fmt: skip
    assert relief > 20 and np.max(forces) <= 1 + 1e-12
    scale = np.abs([t[4] for t in trace]).max(axis=0) + 1e-30
    for x0, knots, delta, currents, x1, on_stop in trace[::3]:
        if on_stop:
            continue
        ref = _reference_step(model, x0, knots, delta, currents, P_s, 256)
        np.testing.assert_array_less(np.abs(x1 - ref) / scale, 1e-3)


def test_load_transfer_in_a_steady_turn_is_the_static_balance() -> None:
    """A step steer on a flat road, passive truck (its modes settle within seconds): at the end
    each ``R_i`` equals the plant's exact zero-frequency solution, and the tyres' roll moments
    balance the static overturning moment, the masses' lateral load ``m a_y`` at their heights
    plus the gravity moment of the body's roll (the tilt-table statics of the turn's ``a_y``),
    to 1e-6; the front axle's single tyres carry ``b_f W_1 g R_1`` exactly."""
    config = TandemConfig(actuated=False)
    plant = build_tandem_plant(70 / 3.6, config.truck, config.actuators, False, False, 0.02)
    amplitude = 1.5 * np.pi / 180
    manoeuvre = make_manoeuvre("step", amplitude, 70 / 3.6, onset=1.0)
    t = np.arange(plant.steps + 1) * 0.02
    ramp = np.clip((t - 1.0) / 0.25, 0.0, 1.0)  # a steer held to the end
    flat = RoadTable(np.zeros((2500, 6)), 0.005, 4, 70 / 3.6, "A", 0.0)
    episode = TandemEpisode(plant, manoeuvre, amplitude * ramp,
                            amplitude / 0.25 * ((t > 1.0) & (t < 1.25)), None, flat, 0)  # fmt: skip
    env = TruckRollTandemEnv(actuated=False)
    env.reset(seed=0)
    env.core.reset([0], episodes=[episode])
    for _ in range(600):
        *_, info = env.step(np.zeros(6, np.float32))
    p = plant.model.plant
    d = np.zeros(len(DISTURBANCE_NAMES))
    d[0] = amplitude
    steady = p.steady_outputs(["R_1", "R_2", "R_3"], d)
    np.testing.assert_allclose([info["R_1"], info["R_2"], info["R_3"]], steady, rtol=1e-4)
    C, D1, _ = p.output_matrix(["M_tyre_1", "M_tyre_2", "M_tyre_3", "a_y", "phi"])
    m1, m2, m3, a_y, phi = C @ env.state[: p.n_states] + D1 @ d
    tr = p.truck
    mass_height = tr.m_s * tr.h_cg + sum(tr.unsprung_mass(i) * tr.r_tyre for i in AXLES)
    gravity = sum(tr.sprung_share(i) * tr.g * (tr.h_cg - roll_centre_height(tr, i)) for i in AXLES)
    assert m1 + m2 + m3 == pytest.approx(mass_height * a_y + gravity * phi, rel=1e-6)
    assert info["R_1"] == pytest.approx(m1 / (tr.b_f * tr.W_1 * tr.g), rel=1e-9)
    assert 0.2 < info["R_3"] < 1.0 and info["R_3"] > info["R_1"]  # the second rear axle leads


def test_single_and_batched_envs_agree_and_the_adapter_reports_comfort() -> None:
    """Three batched trucks step as three single envs reset with ``seed + i`` (random actions,
    autoreset after a short time limit), to round-off (a product of one row and of three may
    round apart); the SB3 adapter's last info of an episode holds its peak and its ISO 2631-1
    values."""
    N, steps, limit = 3, 30, 20
    kwargs = {"lead_in_s": 1.0}  # a short lead-in: the test is of the batching
    venv = TruckRollTandemVectorEnv(N, max_episode_steps=limit, **kwargs)
    obs, _ = venv.reset(seed=7)
    singles = [gym.make(ENV_ID, max_episode_steps=limit, **kwargs) for _ in range(N)]
    single_obs = [e.reset(seed=7 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(obs, np.array(single_obs), rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(1)
    restart = np.zeros(N, bool)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (N, 6)).astype(np.float32)
        obs, reward, terminated, truncated, infos = venv.step(a)
        for i, e in enumerate(singles):
            if restart[i]:  # NEXT_STEP: this truck restarted
                o, _ = e.reset()
                np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-6)
                continue
            o, r, te, tr, info = e.step(a[i])
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-6)
            assert reward[i] == pytest.approx(r, rel=1e-9, abs=1e-12)
            assert terminated[i] == te and truncated[i] == tr
            for key in ("R_2", "a_v", "aw_z", "cost", "reward_cost", "relief_active"):
                assert infos[key][i] == pytest.approx(info[key], rel=1e-9, abs=1e-12), key
            np.testing.assert_allclose(infos["F_act"][i], info["F_act"], rtol=1e-9, atol=1e-6)
        restart = terminated | truncated
    adapter = TruckRollTandemSB3VecEnv(2, max_episode_steps=5, **kwargs)
    adapter.seed(0)
    adapter.reset()
    for _ in range(5):
        _, _, dones, infos = adapter.step(np.zeros((2, 6), np.float32))
    assert dones.all()
    assert {"episode_peak_R", "rollover", "episode_a_v", "episode_a_w_z"} <= set(infos[0])
    assert infos[0]["episode_a_v"] > 0


def test_same_manoeuvre_draws_as_the_two_axle_env_calibrated_on_this_truck() -> None:
    """The same seed gives TruckRoll-v0's manoeuvre, speed, onset, direction, shape and target;
    the amplitude is this truck's: its zero-current peak on a flat road is the target. The road's
    class is drawn in ``road_classes`` (fixed by the option ``road_class``)."""
    two = gym.make("TruckRoll-v0").unwrapped
    tandem = TruckRollTandemEnv(road_classes=("A", "D"), lead_in_s=0.0)  # no lead-in: draws only
    classes = set()
    for seed in range(12):
        two.reset(seed=seed)
        tandem.reset(seed=seed)
        a, b = two.episode, tandem.episode
        for field in ("name", "speed", "onset", "direction", "shape"):
            assert getattr(a.manoeuvre, field) == getattr(b.manoeuvre, field), field
        assert a.target_peak_load_transfer == b.target_peak_load_transfer
        peak = b.plant.peak_load_transfer(b.steering)
        assert peak == pytest.approx(b.target_peak_load_transfer, rel=1e-9)
        classes.add(b.road.road_class)
    assert classes <= set("ABCD") and len(classes) >= 3
    _, info = tandem.reset(seed=0, options={"road_class": "e"})
    assert info["road_class"] == "E"


def test_episode_end_reward_and_constraint_cost() -> None:
    """Zero current on a strong manoeuvre lifts a wheel: termination at ``max |R_i| >= 1`` with
    reward 0 and lift-off in the constraint cost; every other step's reward is
    ``1 - min(cost, 1)`` of its terms; the observation stays finite and inside its box."""
    env = gym.make(ENV_ID)
    states, infos = run(env, 625, options={"manoeuvre": "fishhook", "speed_kmh": 90,
                                           "road_class": "B",
                                           "target_peak_load_transfer": 1.6})  # fmt: skip
    last = infos[-1]
    assert last["lift_off"] and max(abs(last[f"R_{i}"]) for i in AXLES) >= 1.0
    assert last["cost"] >= 1.0
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(6, np.float32))
    terms = ("cost_load_transfer", "cost_comfort", "cost_suspension", "cost_current",
             "cost_violation")  # fmt: skip
    for info in infos[:-1]:
        assert info["reward_cost"] == pytest.approx(sum(info[t] for t in terms), rel=1e-12)
    assert np.all(np.isfinite(states))
    obs = env.unwrapped.last_observation
    assert env.observation_space.contains(obs)


def test_every_argument_is_in_the_docstring_table_and_bad_ones_name_themselves() -> None:
    doc = TruckRollTandemEnv.__doc__ or ""
    table = doc[doc.index("## Arguments") : doc.index("## Version History")]
    documented = re.findall(r"^\s*\| ``(\w+)`` \|", table, flags=re.MULTILINE)
    assert documented == ["render_mode", *FIELDS]
    bad = [({"dt": 0.5}, "dt must be a positive number"), ({"bars": "yes"}, "bars must be True"),
           ({"actuated": 1}, "actuated must be True or False"),
           ({"road_classes": ("C", "B")}, "road_classes: road classes must satisfy low <= high"),
           ({"road_classes": "BC"}, "road_classes"), ({"road_correlation": 2.0}, "road_correlation"),
           ({"lead_in_s": -1}, "lead_in_s must be a number in"),
           ({"valve_substeps": 6}, "valve_substeps must be None"),
           ({"action_mode": "common"}, "unknown action_mode 'common'"),
           ({"actuators": (1, 2, 3)}, "actuators must be None"),
           ({"reward_weights": 0.5}, "reward_weights must be a TandemRewardWeights"),
           ({"reward_weights": {"comfrot": 0.1}}, "unknown reward_weights field 'comfrot'"),
           ({"speed_range_kmh": (5, 60)}, "speed_range_kmh must be"),
           ({"manoeuvres": ()}, "manoeuvres must be a non-empty sequence"),
           ({"render_mode": "human"}, "render_mode"), ({"nope": 1}, "unknown TruckRollTandem argument nope")]  # fmt: skip
    for kwargs, match in bad:
        with pytest.raises(ValueError, match=re.escape(match) if "(" not in match else match):
            TruckRollTandemEnv(**kwargs)
    env = TruckRollTandemEnv()
    for options, match in [({"road_class": "Z"}, "option road_class must be an ISO 8608 class"),
                           ({"speed_kmh": 300}, "option speed_kmh"),
                           ({"wind": 1}, "unknown reset option 'wind'")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            env.reset(seed=0, options=options)
    assert env.observation_names == observation_names(env.config)
    assert len(env.observation_names) == 44


def test_reward_weights_may_be_given_as_the_fields_to_change() -> None:
    from truckroll_env.tandem.reward import TandemRewardWeights

    weights = TruckRollTandemEnv(reward_weights={"comfort": 0.05}).config.reward_weights
    assert weights == TandemRewardWeights(comfort=0.05)
    assert weights.load_transfer == TandemRewardWeights().load_transfer
