"""The physical bump stop: past the travel limit the suspension meets a stiff spring."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from tests.conftest import nominal
from truckroll_env.model import STATE_NAMES, TruckModel
from truckroll_env.params import VehicleParams
from truckroll_env.units import DEG, KMH

NO_STOP = VehicleParams(k_stop_f=0.0, k_stop_r=0.0)
I = {name: k for k, name in enumerate(STATE_NAMES)}


def boundary_state(sign_f: int, sign_r: int, smax: float, rng: np.random.Generator) -> np.ndarray:
    """A random state whose suspension rolls sit exactly on the limits."""
    x = rng.standard_normal(len(STATE_NAMES)) * 0.01
    x[I["phi_uf"]] = x[I["phi"]] - sign_f * smax
    x[I["phi_ur"]] = x[I["phi"]] - sign_r * smax
    return x


@pytest.mark.parametrize("contact", [(1, 0), (0, -1), (1, 1), (-1, 1)])
def test_the_stop_force_is_zero_at_the_limit_and_its_spring_beyond(contact) -> None:
    model = TruckModel(80 * KMH)
    smax = model.vehicle.susp_roll_max
    touching, offset = model.bump_stop_contact(*contact)
    rng = np.random.default_rng(0)
    x = boundary_state(*contact, smax, rng)
    # on the limit the stop's spring is relaxed: the same motion as the free truck
    np.testing.assert_allclose(touching.A @ x + offset, model.A @ x, rtol=1e-9, atol=1e-9)
    # pressed 0.1 deg further in, the body feels -k_stop * 0.1 deg more: E x' changes by that
    deeper = x.copy()
    for axle, sign in zip(("phi_uf", "phi_ur"), contact, strict=True):
        deeper[I[axle]] -= sign * 0.1 * DEG
    moment = touching.E @ (touching.A @ deeper + offset) - model.E @ (model.A @ deeper)
    k = model.vehicle.k_stop_f
    expected_body = -k * 0.1 * DEG * sum(contact)  # each axle pushes the body back
    assert moment[2] == pytest.approx(expected_body, rel=1e-9, abs=1e-9 * k * DEG)


def test_the_body_cannot_lean_past_the_stop() -> None:
    """Full current presses the body to one side: without stops the suspension rolls 9.4 deg
    (the actuators' force held at ``A_p P_s`` by the relief valves against the suspension);
    with them it stays within 0.75 deg of the 6 deg limit (measured 0.18 deg: the static press
    of the actuators' moment on the stop), and the stop then rolls the axles: a wheel lifts."""
    peaks = {}
    for label, vehicle in (("stop", VehicleParams()), ("none", NO_STOP)):
        env = gym.make("TruckRoll-v0", vehicle=vehicle)
        options = nominal({"manoeuvre": "step", "speed_kmh": 60, "target_peak_load_transfer": 0.3})
        env.reset(seed=0, options=options)
        peak, lifted, touched = 0.0, False, False
        for _ in range(300):
            *_, terminated, _, info = env.step(np.array([1, -1, 1, -1], np.float32))
            peak = max(peak, abs(info["susp_roll_f"]), abs(info["susp_roll_r"]))
            touched |= info["travel_violation"]
            if terminated:
                lifted = info["lift_off"]
                break
        peaks[label] = (peak, lifted, touched)
    smax = VehicleParams().susp_roll_max
    peak, lifted, touched = peaks["stop"]
    assert touched and smax < peak < smax + 0.75 * DEG and lifted
    assert peaks["none"][0] > 1.5 * smax  # the linear suspension alone does not hold the body


def test_batched_and_single_envs_meet_the_stop_alike() -> None:
    from truckroll_env.vector import TruckRollVectorEnv

    options = nominal({"manoeuvre": "dlc", "speed_kmh": 70, "target_peak_load_transfer": 0.5})
    single = gym.make("TruckRoll-v0")
    venv = TruckRollVectorEnv(num_envs=1)
    single.reset(seed=3, options=options)
    venv.reset(seed=3, options=options)
    action = np.array([1.0, -1.0, 1.0, -1.0], np.float32)
    contact_steps = 0
    for _ in range(40):
        s_obs, s_rew, s_term, _, s_info = single.step(action)
        v_obs, v_rew, v_term, _, v_info = venv.step(action[None])
        np.testing.assert_allclose(v_obs[0], s_obs, rtol=1e-6, atol=1e-6)
        assert v_rew[0] == pytest.approx(s_rew, rel=1e-9, abs=1e-12)
        contact_steps += int(s_info["travel_violation"])
        if s_term:
            assert v_term[0]
            break
    assert contact_steps > 0
