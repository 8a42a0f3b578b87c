"""The frequency analysis: python-control's responses against an independent evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from agents.analysis import frequency as fr
from truckroll_env import simulation as sim
from truckroll_env.model import TruckModel
from truckroll_env.units import KMH

OMEGA_CHECK = np.array([0.1, 0.7, 4.0, 11.0, 100.0])  # rad/s: DC-ish, roll band, resonance, top


def independent_response(
    model: TruckModel, gains: fr.LoopGains, omega: np.ndarray, outputs: tuple[str, ...]
) -> np.ndarray:
    """``C (jwI - A)^-1 B + D`` from the model's own matrices, by numpy solves, per rad of steering.

    Built without :func:`fr.loop_matrices`: the loop is closed here again, from ``u = -K x - K_d w``.
    """
    C, D1, D2 = model.output_matrix(list(outputs))
    A = model.A - model.B2 @ gains.K
    n = A.shape[0]
    H = np.empty((len(outputs), omega.size), dtype=complex)
    for k, w in enumerate(omega):
        s = 1j * w
        u_w = -(gains.K_d[:, 0] + s * gains.K_d[:, 1])  # current per rad of steering, direct part
        b = model.B1[:, 0] + model.B2 @ u_w
        x = np.linalg.solve(s * np.eye(n) - A, b)
        H[:, k] = (C - D2 @ gains.K) @ x + D1[:, 0] + D2 @ u_w
    return H


@pytest.mark.parametrize("case", fr.CASES)
@pytest.mark.parametrize("speed_kmh", [20.0, 60.0])
def test_python_control_equals_resolvent(case: str, speed_kmh: float) -> None:
    speed = speed_kmh * KMH
    config = sim.EnvConfig()
    model = TruckModel(speed)
    gains = fr.lqr_gains(case, speed, config)
    result = fr.frequency_response(speed, case, OMEGA_CHECK, config)
    expected = independent_response(model, gains, OMEGA_CHECK, fr.OUTPUTS)
    for k, name in enumerate(fr.OUTPUTS):
        if case == "open" and name.split("_")[0] in ("Xv", "i"):
            # zero current: exactly zero in the result, round-off (< 1e-15 m/rad) in the solve
            assert np.all(result.H[k] == 0)
            assert np.max(np.abs(expected[k])) < 1e-15
            continue
        scale = np.max(np.abs(expected[k]))
        np.testing.assert_allclose(result.H[k], expected[k], rtol=1e-9, atol=1e-12 * scale,
                                   err_msg=f"{case} {speed_kmh} km/h {name}")  # fmt: skip


def test_named_system() -> None:
    sys_ = fr.loop_system(40 * KMH, "lqr")
    assert sys_.input_labels == list(fr.INPUTS)
    assert sys_.output_labels == list(fr.OUTPUTS)
    assert sys_.state_labels[6] == "dP_fl"
    # without feedforward the rate input is disconnected
    assert np.all(sys_.B[:, 1] == 0) and np.all(sys_.D[:, 1] == 0)


def test_lqr_gain_matches_policy_in_physical_units() -> None:
    """K_phys x14 gives the currents LQRPolicy commands from the same (scaled) observation."""
    import gymnasium as gym

    import truckroll_env  # noqa: F401
    from agents.controllers.lqr import LQRPolicy

    env = gym.make("TruckRoll-v0")
    env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 60, "amplitude_deg": 2.2})
    policy = LQRPolicy(env)
    core = env.unwrapped
    rng = np.random.default_rng(1)
    x = rng.standard_normal(14) * core.observation_scales[:14] * 0.01  # well inside the clip
    obs = np.concatenate([x, [0.0, 0.0, 60 * KMH]]) / core.observation_scales
    action, _ = policy.predict(obs.astype(np.float64))
    gains = fr.lqr_gains("lqr", 60 * KMH, core.config)
    # the policy returns float32 actions: agreement to single precision
    np.testing.assert_allclose(action * core.config.actuator.i_max, -gains.K @ x, rtol=1e-6)
    env.close()


@pytest.mark.parametrize("case", fr.CASES)
def test_left_right_antisymmetry(case: str) -> None:
    omega = fr.check_omega(0.1, 100.0, 50)
    result = fr.frequency_response(60 * KMH, case, omega)
    assert result.left_right_residual() < 1e-10
    for signal in fr.ACTUATOR_SIGNALS:
        for axle in "fr":
            left, right = result.response(f"{signal}_{axle}l"), result.response(f"{signal}_{axle}r")
            np.testing.assert_allclose(left, -right, rtol=1e-9, atol=1e-12 * np.abs(left).max())


def test_loops_stable_and_open_loop_current_zero() -> None:
    results = fr.sweep([20 * KMH, 40 * KMH, 60 * KMH], fr.CASES, fr.check_omega(0.1, 100, 20))
    for rs in results.values():
        for r in rs:
            assert r.max_real_pole < 0
    for r in results["open"]:
        assert not np.any(r.response("i_fl")) and not np.any(r.response("Xv_rr"))
    for r in results["lqr"]:
        assert np.abs(r.response("i_fl")).max() > 0


def test_check_omega_rejects_bad_ranges() -> None:
    with pytest.raises(ValueError, match="less than"):
        fr.check_omega(10.0, 1.0, 10)
    with pytest.raises(ValueError, match="positive"):
        fr.check_omega(0.0, 1.0, 10)
    with pytest.raises(ValueError, match="points"):
        fr.check_omega(0.1, 1.0, 2)
