"""The integrated model against the laws and reference figures of the spec (section 6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from truckroll_env.model import (
    INPUT_NAMES,
    STATE_NAMES,
    VARIANTS,
    TruckModel,
    is_statically_roll_stable,
    main,
    simulate,
)
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.units import DEG, kmh_to_ms

SPEEDS_KMH = [10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 150.0]
ROUND_OFF = 1e-10


def bicycle_yaw_gain(veh: VehicleParams, speed: float) -> float:
    """(v/L) / (1 + K v^2), spec s.6 law 1."""
    return (speed / veh.wheelbase) / (1.0 + veh.understeer_gradient * speed**2)


def steady_state(model: TruckModel) -> np.ndarray:
    return -np.linalg.solve(model.A, model.B1)[:, 0]


def overturning_residual(model: TruckModel) -> float:
    """Relative residual of the rigid-body overturning balance, spec s.6 law 2."""
    veh = model.vehicle
    x = steady_state(model)
    a_y = model.dc_gain(["a_y"])[0]
    phi, phi_uf, phi_ur = x[2], x[4], x[5]
    tyres = veh.k_tf * phi_uf + veh.k_tr * phi_ur
    cg = (
        veh.m_s * a_y * (veh.h + veh.r)
        + veh.m_uf * a_y * veh.h_uf
        + veh.m_ur * a_y * veh.h_ur
        + veh.g
        * (veh.m_s * veh.h * phi + veh.m_uf * veh.h_uf * phi_uf + veh.m_ur * veh.h_ur * phi_ur)
    )
    return float((tyres - cg) / cg)


# -- structure and API ------------------------------------------------------------------------


def test_shapes_and_names(model_60: TruckModel, passive_60: TruckModel) -> None:
    assert model_60.A.shape == (14, 14) and model_60.B2.shape == (14, 4)
    assert model_60.state_names == STATE_NAMES and len(STATE_NAMES) == 14
    assert STATE_NAMES[6:8] == ("dP_fl", "Xv_fl") and STATE_NAMES[-1] == "Xv_rr"
    assert model_60.input_names == INPUT_NAMES == ("i_fl", "i_fr", "i_rl", "i_rr")
    assert passive_60.A.shape == (6, 6) and passive_60.B2.shape == (6, 0)
    assert passive_60.input_names == ()


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_continuous_matrices_solve_the_descriptor_form(variant: str) -> None:
    m = TruckModel(kmh_to_ms(60), variant=variant)
    scale = np.abs(m.A0).max()
    np.testing.assert_allclose(m.E @ m.A, m.A0, atol=ROUND_OFF * scale)
    np.testing.assert_allclose(m.E @ m.B1, m.B01, atol=ROUND_OFF * np.abs(m.B01).max())
    np.testing.assert_allclose(m.E @ m.B2, m.B02, atol=ROUND_OFF * np.abs(m.B02).max())


def test_passive_is_the_vehicle_block_of_the_full_model(model_60, passive_60) -> None:
    np.testing.assert_array_equal(passive_60.E, model_60.E[:6, :6])
    np.testing.assert_array_equal(passive_60.A0, model_60.A0[:6, :6])
    np.testing.assert_array_equal(passive_60.B01, model_60.B01[:6])


def test_output_matrix_rows(model_60: TruckModel) -> None:
    veh, act = model_60.vehicle, model_60.actuator
    F_zf, _ = veh.static_axle_loads
    C, D1, D2 = model_60.output_matrix(["R_f", "F_fr", "QL_rl", "i_rr", "M_f", "susp_roll_r"])
    assert C.shape == (6, 14) and D1.shape == (6, 1) and D2.shape == (6, 4)
    assert C[0, 4] == pytest.approx(veh.k_tf / (veh.l_w * F_zf), rel=1e-15)
    assert C[1, STATE_NAMES.index("dP_fr")] == act.A_p
    assert C[2, STATE_NAMES.index("Xv_rl")] == act.K_x
    assert C[2, STATE_NAMES.index("dP_rl")] == -act.K_p
    np.testing.assert_array_equal(D2[3], [0, 0, 0, 1])
    a = act.l_act * act.A_p
    assert C[4, STATE_NAMES.index("dP_fr")] == a and C[4, STATE_NAMES.index("dP_fl")] == -a
    assert C[5, 2] == 1 and C[5, 5] == -1


def test_lateral_acceleration_is_speed_times_course_rate(model_60: TruckModel) -> None:
    # a_y = v (beta' + psi_dot): at steady state beta' = 0, so a_y = v psi_dot
    a_y, psi_dot = model_60.dc_gain(["a_y", "psi_dot"])
    assert a_y == pytest.approx(model_60.speed * psi_dot, rel=ROUND_OFF)
    # and in transients it follows the first state equation
    x = np.linspace(-1, 1, 14)
    C, D1, D2 = model_60.output_matrix(["a_y"])
    u = np.array([0.01, -0.02, 0.003, 0.0])
    beta_dot = model_60.A[0] @ x + model_60.B1[0, 0] * 0.05 + model_60.B2[0] @ u
    expected = model_60.speed * (beta_dot + x[1])
    assert (C @ x + D1[:, 0] * 0.05 + D2 @ u)[0] == pytest.approx(expected, rel=ROUND_OFF)


def test_unknown_output_lists_the_valid_ones(model_60, passive_60) -> None:
    with pytest.raises(ValueError, match="unknown output 'R_front'; valid outputs: .*R_f, R_r"):
        model_60.output_matrix(["R_front"])
    with pytest.raises(ValueError, match="unknown output 'F_fl'"):
        passive_60.output_matrix(["F_fl"])


@pytest.mark.parametrize("speed", [0.0, 0.99, -10.0, float("nan"), float("inf"), "fast"])
def test_bad_speed_is_rejected(speed: object) -> None:
    with pytest.raises(ValueError, match="speed must"):
        TruckModel(speed)  # type: ignore[arg-type]


def test_unknown_variant_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown variant 'clean'; valid variants: consistent"):
        TruckModel(20.0, variant="clean")


def test_wrong_parameter_types_are_rejected() -> None:
    with pytest.raises(ValueError, match="vehicle must be a VehicleParams"):
        TruckModel(20.0, vehicle=ActuatorParams())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="actuator must be an ActuatorParams"):
        TruckModel(20.0, actuator=VehicleParams())  # type: ignore[arg-type]


# -- discretisation -----------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_dt_is_rejected(model_60: TruckModel, dt: float) -> None:
    with pytest.raises(ValueError, match="dt must be positive"):
        model_60.discretize(dt)


def test_zero_order_hold_is_exact(model_60: TruckModel) -> None:
    dt = 0.02
    Ad, Bd1, Bd2 = model_60.discretize(dt)
    assert model_60.discretize(dt)[0] is Ad  # cached
    # compare in scaled coordinates: states range from ~1e-3 m (spool) to ~1e7 Pa (pressure)
    scale = np.abs(np.linalg.solve(model_60.A, model_60.B2)).max(axis=1) + np.abs(
        np.linalg.solve(model_60.A, model_60.B1)[:, 0]
    )

    def scaled(M: np.ndarray) -> np.ndarray:
        return M / scale[:, None]

    # semigroup: two steps of dt are one step of 2 dt, states and held inputs alike
    Ad2, Bd12, Bd22 = model_60.discretize(2 * dt)
    np.testing.assert_allclose(
        scaled(Ad2 @ np.diag(scale)), scaled(Ad @ Ad @ np.diag(scale)), atol=1e-12
    )
    np.testing.assert_allclose(scaled(Bd12), scaled(Ad @ Bd1 + Bd1), atol=1e-12)
    np.testing.assert_allclose(scaled(Bd22), scaled(Ad @ Bd2 + Bd2), atol=1e-12)
    # a held input: x(dt) = A^-1 (e^{A dt} - I) B, and e^{A dt} itself
    A = model_60.A
    np.testing.assert_allclose(scaled(A @ Bd1), scaled((Ad - np.eye(14)) @ model_60.B1), atol=1e-10)
    np.testing.assert_allclose(scaled(A @ Bd2), scaled((Ad - np.eye(14)) @ model_60.B2), atol=1e-10)
    # the spool is first order and decoupled: its rows are known in closed form
    act = model_60.actuator
    decay = np.exp(-dt / act.tau)
    for k, j in enumerate(("fl", "fr", "rl", "rr")):
        xv = STATE_NAMES.index(f"Xv_{j}")
        expected_row = np.zeros(14)
        expected_row[xv] = decay
        np.testing.assert_allclose(Ad[xv], expected_row, rtol=1e-13, atol=1e-13)
        assert Bd2[xv, k] == pytest.approx(act.K_v * (1 - decay), rel=1e-13)


def test_simulation_of_a_held_step_reaches_the_steady_state(passive_60: TruckModel) -> None:
    x = simulate(passive_60, 0.05, np.full(400, 1.0 * DEG))  # 20 s of a 1 deg step
    np.testing.assert_allclose(x[-1], steady_state(passive_60) * DEG, rtol=1e-6, atol=1e-12)


# -- spec s.6, law 1: yaw-rate gain of the bicycle model ------------------------------------------


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("speed_kmh", SPEEDS_KMH)
def test_law1_yaw_rate_gain_is_the_bicycle_models(variant: str, speed_kmh: float) -> None:
    v = kmh_to_ms(speed_kmh)
    expected = bicycle_yaw_gain(VehicleParams(), v)
    for model in (TruckModel(v, variant=variant), TruckModel.passive(v, variant=variant)):
        assert model.dc_gain(["psi_dot"])[0] == pytest.approx(expected, rel=ROUND_OFF)


def test_reference_yaw_rate_gain_at_60_kmh(model_60: TruckModel) -> None:
    assert model_60.dc_gain(["psi_dot"])[0] == pytest.approx(4.5465, abs=5e-5)


# -- law 2: overturning balance (consistent variant only) ----------------------------------------


@pytest.mark.parametrize("speed_kmh", SPEEDS_KMH)
def test_law2_overturning_balance_holds_in_the_consistent_variant(speed_kmh: float) -> None:
    v = kmh_to_ms(speed_kmh)
    assert abs(overturning_residual(TruckModel(v))) < ROUND_OFF
    assert abs(overturning_residual(TruckModel.passive(v))) < ROUND_OFF


def test_law2_published_variant_misses_the_balance_by_about_3_percent() -> None:
    # spec s.3: off by 3.4 %; the published signs give 3.36 % at every speed
    for speed_kmh in (20.0, 60.0, 120.0):
        residual = overturning_residual(TruckModel(kmh_to_ms(speed_kmh), variant="published"))
        assert residual == pytest.approx(0.0336, abs=0.0005)


# -- law 3: zero current has the passive truck's steady state -------------------------------------


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("speed_kmh", [20.0, 60.0, 100.0])
def test_law3_zero_current_dc_gains_equal_the_passive_trucks(variant: str, speed_kmh: float):
    v = kmh_to_ms(speed_kmh)
    names = ["beta", "psi_dot", "phi", "phi_uf", "phi_ur", "R_f", "R_r", "a_y"]
    full = TruckModel(v, variant=variant).dc_gain(names)
    passive = TruckModel.passive(v, variant=variant).dc_gain(names)
    np.testing.assert_allclose(full, passive, rtol=1e-9)
    pressures = TruckModel(v, variant=variant).dc_gain(["dP_fl", "dP_fr", "dP_rl", "dP_rr"])
    # leakage bleeds the pressure: zero to round-off against the supply pressure (Pa per rad)
    assert np.abs(pressures).max() < ROUND_OFF * ActuatorParams().P_s


# -- law 4: consistent variant stable at zero current ---------------------------------------------


@pytest.mark.parametrize("speed_kmh", SPEEDS_KMH)
@pytest.mark.parametrize("actuator", [ActuatorParams(), ActuatorParams.alleyne_hedrick()])
def test_law4_consistent_is_stable_at_zero_current(speed_kmh: float, actuator) -> None:
    model = TruckModel(kmh_to_ms(speed_kmh), actuator=actuator)
    assert model.eigenvalues()[0].real < 0


_scale = st.floats(min_value=0.5, max_value=2.0)
_leak_scale = st.floats(min_value=1e-3, max_value=1e3)


@settings(max_examples=60, deadline=None)
@given(
    speed_kmh=st.floats(min_value=10.0, max_value=150.0),
    mass=_scale,
    height=_scale,
    stiffness=_scale,
    damping=_scale,
    cornering=_scale,
    leakage=_leak_scale,
    bulk=_leak_scale,
)
def test_law4_stability_over_physical_parameters(
    speed_kmh, mass, height, stiffness, damping, cornering, leakage, bulk
) -> None:
    p = VehicleParams()
    veh = p.replace(
        m_s=p.m_s * mass,
        I_xx=p.I_xx * mass,
        I_zz=p.I_zz * mass,
        h=p.h * height,
        k_f=p.k_f * stiffness,
        k_r=p.k_r * stiffness,
        b_f=p.b_f * damping,
        b_r=p.b_r * damping,
        C_f=p.C_f * cornering,
        C_r=p.C_r * cornering,
    )
    # "any physical parameters" means a truck that stands up: with a sprung gravity moment
    # m_s g h beyond its roll stiffness it falls over at rest (see the test below)
    assume(is_statically_roll_stable(veh))
    a = ActuatorParams()
    act = a.replace(K_p=a.K_p * leakage, C_tp=a.C_tp * leakage, beta_e=a.beta_e * bulk)
    model = TruckModel(kmh_to_ms(speed_kmh), vehicle=veh, actuator=act)
    assert model.eigenvalues()[0].real < 0


def test_law4_needs_a_statically_roll_stable_truck() -> None:
    # found by hypothesis: twice the payload, twice the CG height, half the roll stiffness
    p = VehicleParams()
    top_heavy = p.replace(m_s=2 * p.m_s, I_xx=2 * p.I_xx, I_zz=2 * p.I_zz, h=2 * p.h,
                          k_f=p.k_f / 2, k_r=p.k_r / 2)  # fmt: skip
    assert is_statically_roll_stable(p) and not is_statically_roll_stable(top_heavy)
    for speed_kmh in (10.0, 80.0):
        lam = TruckModel(kmh_to_ms(speed_kmh), vehicle=top_heavy).eigenvalues()
        assert lam[0].real > 0 and abs(lam[0].imag) < 1e-9  # it falls over: a real unstable root


# -- the published variant's instability with low-leakage actuators ------------------------------


def test_published_variant_is_unstable_with_low_leakage_actuators() -> None:
    v = kmh_to_ms(60)
    # literature actuators: a growing 2-3 Hz mode (spec s.3)
    lam = TruckModel(
        v, actuator=ActuatorParams.alleyne_hedrick(), variant="published"
    ).eigenvalues()
    assert lam[0].real > 1.0
    assert 2.0 < abs(lam[0].imag) / (2 * np.pi) < 3.0
    # truck actuators: the hydraulic bar (2 a^2 / c = 2e7 N m/rad per axle) overpowers the tyres
    lam = TruckModel(v, variant="published").eigenvalues()
    assert lam[0].real > 100.0
    # much more leakage bleeds the bar and restores stability: the instability is the sign s_a
    leaky = ActuatorParams.alleyne_hedrick().replace(C_tp=2.215e-12)
    assert TruckModel(v, actuator=leaky, variant="published").eigenvalues()[0].real < 0


def test_actuator_authority_over_overturning_moment() -> None:
    # spec s.3: per N m of steady actuator moment the tyre overturning moment changes by about 0.16
    # (consistent: only the CG shift) and by about 2.2 in the published variant
    for variant, expected in (("consistent", 0.16), ("published", 2.2)):
        m = TruckModel(kmh_to_ms(60), variant=variant).antisymmetric()
        veh = m.vehicle
        x = -np.linalg.solve(m.A, m.B2[:, 0])  # steady state per unit front current
        M_f = (m.output_matrix(["M_f"])[0] @ x)[0]
        tyres = veh.k_tf * x[4] + veh.k_tr * x[5]
        assert tyres / M_f == pytest.approx(expected, rel=0.02)
        if variant == "consistent":  # exactly the CG shift (law 2 with a_y = 0)
            cg = veh.g * (
                veh.m_s * veh.h * x[2] + veh.m_uf * veh.h_uf * x[4] + veh.m_ur * veh.h_ur * x[5]
            )
            assert tyres == pytest.approx(cg, rel=ROUND_OFF)


# -- law 5: left/right structure -------------------------------------------------------------------


def common_differential_basis() -> np.ndarray:
    """Rows: the 6 vehicle states, 4 differential ``(r - l)/2``, 4 common ``(l + r)/2``."""
    Q = np.zeros((14, 14))
    Q[:6, :6] = np.eye(6)
    for k, (left, right) in enumerate([(6, 8), (7, 9), (10, 12), (11, 13)]):
        Q[6 + k, left], Q[6 + k, right] = -0.5, 0.5
        Q[10 + k, left], Q[10 + k, right] = 0.5, 0.5
    return Q


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_law5_common_mode_decouples_exactly(variant: str) -> None:
    m = TruckModel(kmh_to_ms(80), variant=variant)
    Q = common_differential_basis()
    A = Q @ m.A @ np.linalg.inv(Q)
    B1 = Q @ m.B1
    U = np.array([[-1, 1, 0, 0], [0, 0, -1, 1], [1, 1, 0, 0], [0, 0, 1, 1]], float).T / 2
    B2 = Q @ m.B2 @ np.linalg.inv(U.T @ U) @ U.T @ np.eye(4)  # any current
    scale = np.abs(A).max()
    assert np.abs(A[10:, :10]).max() < ROUND_OFF * scale  # vehicle/differential -> common: none
    assert np.abs(A[:10, 10:]).max() < ROUND_OFF * scale  # common -> vehicle: none
    assert np.abs(B1[10:]).max() < ROUND_OFF * np.abs(B1).max()  # steering drives no common mode
    common_currents = np.array([[1, 1, 0, 0], [0, 0, 1, 1]], float).T
    assert np.abs((Q @ m.B2 @ common_currents)[:10]).max() < ROUND_OFF * np.abs(B2).max()


def test_law5_steering_gives_equal_and_opposite_forces(model_60: TruckModel) -> None:
    t = np.arange(0, 6, 0.01)
    steering = 2 * DEG * np.sin(2 * np.pi * t / 2.5) * (t < 2.5)
    x = simulate(model_60, 0.01, steering)
    C, _, _ = model_60.output_matrix(["F_fl", "F_fr", "F_rl", "F_rr"])
    F = x @ C.T
    peak = np.abs(F).max()
    assert peak > 1e3  # the actuators do carry load (N)
    assert np.abs(F[:, 0] + F[:, 1]).max() < ROUND_OFF * peak
    assert np.abs(F[:, 2] + F[:, 3]).max() < ROUND_OFF * peak


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_law5_antisymmetric_model_equals_the_full_one(variant: str) -> None:
    full = TruckModel(kmh_to_ms(70), variant=variant)
    reduced = full.antisymmetric()
    assert reduced.A.shape == (10, 10) and reduced.input_names == ("i_f", "i_r")
    rng = np.random.default_rng(0)
    n = 300
    steering = 1.5 * DEG * np.sin(np.linspace(0, 12, n))
    i2 = rng.uniform(-0.02, 0.02, (n, 2))
    i4 = np.column_stack([-i2[:, 0], i2[:, 0], -i2[:, 1], i2[:, 1]])
    names = ["R_f", "R_r", "phi", "a_y", "F_fl", "F_fr", "F_rr", "M_f", "M_r"]
    dt = 0.01
    x4, x2 = simulate(full, dt, steering, i4), simulate(reduced, dt, steering, i2)
    C4, D14, D24 = full.output_matrix(names)
    C2, D12, D22 = reduced.output_matrix(names)
    y4 = x4[:-1] @ C4.T + np.outer(steering, D14) + i4 @ D24.T
    y2 = x2[:-1] @ C2.T + np.outer(steering, D12) + i2 @ D22.T
    if variant == "consistent":
        scale = np.abs(y4).max(axis=0)
        np.testing.assert_allclose(y2, y4, rtol=0, atol=1e-9 * scale.max())
        np.testing.assert_allclose(y2 / scale, y4 / scale, atol=1e-9)
    else:  # unstable: compare the first 0.3 s, before the growth swamps the round-off
        np.testing.assert_allclose(y2[:30], y4[:30], rtol=1e-7, atol=1e-12)


# -- reference figures of section 6 ---------------------------------------------------------------


def test_reference_roll_gradient_and_liftoff(model_60: TruckModel) -> None:
    g = model_60.vehicle.g
    assert model_60.roll_gradient() * g / DEG == pytest.approx(12.19, abs=0.005)
    a_lift, axle = model_60.liftoff_acceleration()
    assert axle == "rear"
    assert a_lift / g == pytest.approx(0.423, abs=0.0005)
    # steady-state quantities do not depend on speed through roll: the same at 100 km/h
    fast = TruckModel(kmh_to_ms(100))
    assert fast.roll_gradient() == pytest.approx(model_60.roll_gradient(), rel=ROUND_OFF)


def test_reference_passive_roll_mode(passive_60: TruckModel) -> None:
    lam = passive_60.eigenvalues()
    osc = lam[lam.imag > 0]
    assert osc.size == 1
    freq_hz = abs(osc[0]) / (2 * np.pi)
    zeta = -osc[0].real / abs(osc[0])
    assert freq_hz == pytest.approx(0.72, abs=0.01)  # spec: near 0.7 Hz
    assert zeta == pytest.approx(0.505, abs=0.01)  # spec: near 0.5


def test_summary_cli(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--speed-kmh", "60"])
    out = capsys.readouterr().out
    assert "12.190 deg/g" in out and "(0.423 g)" in out
    assert "variant 'published'" in out and "+0.079352 rad/s" in out
    with pytest.raises(SystemExit):
        main(["--speed-kmh", "0"])
