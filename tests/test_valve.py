"""The valve within the step: relief valves that act the instant a pressure reaches the setting
(never a pressure past it, never a force past ``A_p P_s``), the step unchanged where no valve
opens, convergence in the resolution, and the orifice flow law (the linear law at the null)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from truckroll_env.core import N_OUT, N_STATES, TruckBatch
from truckroll_env.dynamics import finish_step
from truckroll_env.model import PRESSURE_INDEX, TruckModel, zoh
from truckroll_env.params import ActuatorParams
from truckroll_env.simulation import EnvConfig

ACT = ActuatorParams()
#: straight running (a step steer of 1e-9 deg at 3 s): the currents alone move the truck
QUIET = {"manoeuvre": "step", "speed_kmh": 80, "amplitude_deg": 1e-9, "onset_s": 3.0}


def push(k: int) -> np.ndarray:
    """Full antisymmetric currents that change side every 0.1 s: the relief valves open and shut
    (63 steps of 150 with a valve open), no wheel lifts, no stop is touched."""
    return np.array([1.0, -1.0, 1.0, -1.0], np.float32) * (1.0 if (k // 5) % 2 else -1.0)


def reference_step(model: TruckModel, x: np.ndarray, v: np.ndarray, dt: float,
                   fine: int) -> tuple[np.ndarray, float]:  # fmt: skip
    """A control step by brute force, written apart from the env's: ``fine`` exact sub-steps,
    each relief valve opened where its pressure passes ``P_s`` at a sub-step's end (the pressure
    set back to it) and shut where its shut-valve rate turns inward. Returns the state at the
    step's end and the largest ``|dP|`` at any sub-step end (before the clip)."""
    P_s = ACT.P_s
    held = np.sign(x[PRESSURE_INDEX]) * (np.abs(x[PRESSURE_INDEX]) >= P_s)
    systems: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
    A_free, B_free = model.hydraulic_system()
    largest = 0.0
    for _ in range(fine):
        key = tuple(int(h) for h in held)
        if key not in systems:
            A, B = model.hydraulic_system(key)
            systems[key] = zoh(A, B, dt / fine)
        Ad, Bd = systems[key]
        x = Ad @ x + Bd @ v
        p = x[PRESSURE_INDEX]
        largest = max(largest, float(np.abs(p[held == 0]).max(initial=0.0)))
        rate = (A_free @ x + B_free @ v)[PRESSURE_INDEX]
        opens = (held == 0) & (np.abs(p) > P_s)
        shuts = (held != 0) & (held * rate < 0)
        held = np.where(opens, np.sign(p), np.where(shuts, 0.0, held))
        x[PRESSURE_INDEX] = np.where(held != 0, held * P_s, p)
    return x, largest


def test_no_instant_of_a_step_passes_the_relief_setting() -> None:
    """On an episode of strong currents, every control step of the env (4 sub-steps, events
    found to 2**-10 of one) ends where a brute-force step of 512 sub-steps, the valves acting at
    each, ends: within 1e-3 of the range of each state. The end-of-step clip of earlier versions,
    under which an actuator pushed past ``A_p P_s`` for a whole step, misses that by far. No
    actuator force ever passes ``A_p P_s``, and the relief valves opened and shut many times."""
    env = gym.make("TruckRoll-v0")
    env.reset(seed=0, options=QUIET)
    core = env.unwrapped.core
    model = core.episodes[0].plant.model
    trace, forces, relief = [], [], 0
    for k in range(150):
        x0 = core.state[0].copy()
        delta = float(core._steering[0, k])
        _, _, terminated, _, info = env.step(push(k))
        v = np.concatenate([[delta], info["currents"], np.zeros(4), [1.0]])
        trace.append((x0, v, core.state[0].copy(), info["travel_violation"]))
        forces.append(np.abs(info["F_act"]).max())
        relief += info["relief_active"]
        assert not terminated
    assert max(forces) <= ACT.max_force * (1 + 1e-12) and relief > 50
    scale = np.abs([t[2] for t in trace]).max(axis=0) + 1e-30
    clip_error = 0.0
    for x0, v, x1, on_stop in trace:
        if on_stop:  # the reference knows no contact mode
            continue
        ref, _ = reference_step(model, x0, v, env.unwrapped.dt, 512)
        np.testing.assert_array_less(np.abs(x1 - ref) / scale, 1e-3)
        Ad, Bd = zoh(*model.hydraulic_system(), env.unwrapped.dt)
        clipped = Ad @ x0 + Bd @ v  # the earlier version: the shut-valve step, clipped at its end
        clipped[PRESSURE_INDEX] = np.clip(clipped[PRESSURE_INDEX], -ACT.P_s, ACT.P_s)
        clip_error = max(clip_error, float(np.max(np.abs(clipped - ref) / scale)))
    assert clip_error > 0.05


def test_a_step_that_opens_no_valve_is_the_one_exact_product() -> None:
    """Where no pressure reaches the setting, the sub-stepped step with its event search and the
    one fused product of the step agree to 1e-12 of each column's range (the env is unchanged
    where no relief opens)."""
    config = EnvConfig()
    core = TruckBatch(config, 8)
    core.reset(rngs=[np.random.default_rng(s) for s in range(8)],
               options={"manoeuvre": "dlc", "speed_kmh": 70, "amplitude_deg": 1.5})  # fmt: skip
    rng = np.random.default_rng(1)
    for _ in range(150):
        core.step(0.05 * rng.uniform(-1, 1, (8, 4)))
        assert np.abs(core.state[:, PRESSURE_INDEX]).max() < 0.9 * ACT.P_s
    core._load(0.05 * rng.uniform(-1, 1, (8, 4)))
    product = core._product()
    free = np.zeros((8, 2), dtype=np.int64)
    stepped, relieved = finish_step(np, core.z, product, lambda idx: core._entries(idx, free),
                                    core.tables, np.ones(8, dtype=bool))  # fmt: skip
    assert not relieved.any()
    scale = np.abs(product[:, :N_OUT]).max(axis=0) + 1e-30
    np.testing.assert_array_less(np.abs(stepped[:, :N_OUT] - product[:, :N_OUT]) / scale, 1e-12)


def test_the_relief_converges_in_the_resolution() -> None:
    """The peak and the relief steps of strong currents on a lane change do not move when the
    sub-steps go from 4 to 16 (the events' times are found to 2.4 us either way)."""
    results = []
    for substeps in (4, 16):
        env = gym.make("TruckRoll-v0", valve_substeps=substeps)
        env.reset(seed=0, options=QUIET)
        relief = 0
        for k in range(120):
            *_, info = env.step(push(k))
            relief += info["relief_active"]
        results.append((info["episode_peak_R"], relief, env.unwrapped.core.state[0].copy()))
    (peak4, relief4, x4), (peak16, relief16, x16) = results
    assert relief4 == relief16 > 40
    assert peak16 == pytest.approx(peak4, rel=1e-7)
    np.testing.assert_allclose(x16, x4, rtol=1e-6, atol=1e-6 * np.abs(x4).max())


def sinusoid(y: np.ndarray, omega: float, t: np.ndarray) -> complex:
    """The complex amplitude ``a + i b`` of ``y ~ a sin(omega t) + b cos(omega t)``, fitted by
    least squares beside a constant and a slope (the slow hydraulic mode's decaying transient)."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), t])
    a, b, _, _ = np.linalg.lstsq(basis, y, rcond=None)[0]
    return complex(a, b)


def test_the_orifice_law_is_the_linear_law_at_the_null() -> None:
    """Small currents at 2 Hz, no steering: the linear law's response of the load transfer is
    the linear model's frequency response (the ZOH plant's, at 2 Hz) to 1e-5; the orifice law's
    differs from it by a fraction proportional to the amplitude (measured 0.18 % at 0.1 % of
    ``i_max``, where the pressures reach 0.5 % of ``P_s``; 1.8 % at 1 %): the two laws agree to
    first order at the null."""
    f, dt = 2.0, 0.02
    speed = 80 / 3.6
    model = TruckModel(speed)
    Ad, _, Bd2 = model.discretize(dt)
    C, _, D2 = model.output_matrix(["R_f"])
    z = np.exp(2j * np.pi * f * dt)
    direction = np.array([-1.0, 1.0, -1.0, 1.0])
    assert np.all(D2 == 0)  # R_f has no feedthrough: the output after step j is C x_(j+1)
    H = complex((C @ np.linalg.solve(z * np.eye(Ad.shape[0]) - Ad, Bd2 @ direction))[0])
    gaps = []
    for amplitude in (0.001, 0.01):
        responses = {}
        for law in ("linear", "orifice"):
            env = gym.make("TruckRoll-v0", valve_flow=law, max_episode_steps=600)
            env.reset(seed=0, options=QUIET)
            r = []
            for k in range(500):  # the body's 1.9 Hz mode decays by e^-21 in 10 s
                current = amplitude * np.sin(2 * np.pi * f * k * dt)
                *_, info = env.step((direction * current).astype(np.float32))
                r.append(info["R_f"])
            responses[law] = np.array(r)
        t = np.arange(401, 501) * dt  # after steps 401-500: the last two seconds, steady
        expected = H * amplitude * ACT.i_max  # Im(H A e^(i w t)) = A (Re H sin + Im H cos)
        linear = sinusoid(responses["linear"][-100:], 2 * np.pi * f, t)
        assert abs(linear - expected) < 1e-5 * abs(expected)
        orifice = sinusoid(responses["orifice"][-100:], 2 * np.pi * f, t)
        gaps.append(abs(orifice - expected) / abs(expected))
    assert gaps[0] < 3e-3
    assert 8 < gaps[1] / gaps[0] < 12  # the gap, relative, grows as the amplitude



def test_the_orifice_law_passes_no_flow_at_the_supply_pressure() -> None:
    """``Q_L = K_x Xv sqrt(1 - sign(Xv) dP / P_s) - K_p dP``: at the null the linear law, no
    flow into a chamber at ``P_s``, sqrt(2) times the linear flow out of one at ``-P_s``."""
    from truckroll_env.actuators import orifice_flow_excess

    xv = np.array([1e-3, 1e-3, 1e-3, -1e-3])
    dP = np.array([0.0, ACT.P_s, -ACT.P_s, ACT.P_s])
    q_linear = ACT.K_x * xv - ACT.K_p * dP
    q = q_linear + orifice_flow_excess(np, xv, dP, ACT)
    np.testing.assert_allclose(q + ACT.K_p * dP, ACT.K_x * xv * np.array([1, 0, np.sqrt(2),
                                                                          np.sqrt(2)]),
                               rtol=1e-12, atol=2 * ACT.K_x * 1e-3 * 1e-6)  # fmt: skip
    with pytest.raises(ValueError, match="unknown valve_flow 'turbulent'; valid: linear, orifice"):
        gym.make("TruckRoll-v0", valve_flow="turbulent")
    with pytest.raises(ValueError, match=r"valve_substeps must be None .* got 0"):
        gym.make("TruckRoll-v0", valve_substeps=0)


def test_a_held_pressure_keeps_the_body_feeling_the_setting() -> None:
    """With a relief valve open the pressure's equation is ``dP' = 0``: the held pressure stays
    at the setting exactly, and the rest of the truck moves as the free model does with that
    pressure (the hold changes no other row of the descriptor system)."""
    model = TruckModel(80 / 3.6)
    A, B = model.hydraulic_system((1, -1, 0, 0))
    A_free, B_free = model.hydraulic_system()
    p_fl, p_fr = PRESSURE_INDEX[:2]
    assert np.all(A[[p_fl, p_fr]] == 0) and np.all(B[[p_fl, p_fr]] == 0)
    others = [i for i in range(N_STATES) if i not in (p_fl, p_fr)]
    x = np.random.default_rng(0).normal(size=N_STATES) * np.where(
        np.isin(np.arange(N_STATES), PRESSURE_INDEX), ACT.P_s, 0.01)
    v = np.zeros(10)
    held_rates = A @ x + B @ v
    free_rates = A_free @ x + B_free @ v
    # pressures' rates feed no other state's equation through E: a held pressure changes none
    np.testing.assert_allclose(held_rates[others], free_rates[others], rtol=1e-10,
                               atol=1e-10 * np.abs(free_rates[others]).max())  # fmt: skip


def test_a_relief_mode_is_which_valves_are_open_not_at_which_side() -> None:
    """A held pressure's equation is dP' = 0 at +P_s and at -P_s alike: one mode for both."""
    from truckroll_env.dynamics import StepTables
    from truckroll_env.hydraulics import mode_transitions

    config = EnvConfig()
    core = TruckBatch(config, 1)
    core.reset(rngs=[np.random.default_rng(0)])
    tables = StepTables(config)
    entry = tables.entry(core.episodes[0].plant, (0, 0))
    held = np.array([[1, 0, -1, 0], [-1, 0, 1, 0], [-1, 0, -1, 0], [0, 1, 0, 0]], dtype=float)
    modes = tables.modes.lookup(np.full(4, entry), held)
    assert modes[0] == modes[1] == modes[2] != modes[3] and len(tables.modes) == 2
    # the hashable-key path agrees with the integer gather
    assert tables.modes.lookup([entry] * 4, held).tolist() == modes.tolist()
    model, offset, dt = tables._mode_source(entry)
    plus = mode_transitions(model, (1, 0, 1, 0), offset, dt / 4)
    minus = mode_transitions(model, (-1, 0, -1, 0), offset, dt / 4)
    assert all(np.array_equal(a, b) for a, b in zip(plus, minus, strict=True))
