"""The continuous tandem plant: what it must equal, and the laws it must keep."""

from __future__ import annotations

import numpy as np
import pytest

from truckroll_env.actuators import esvh_law
from truckroll_env.model import TruckModel
from truckroll_env.params import ActuatorParams
from truckroll_env.ride.analyses import arb_study, state_modes, steady_turn
from truckroll_env.ride.model import DOFS, SYMMETRIC_DOFS, WHEEL_PATHS, assemble
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.tandem.plant import (
    ACTUATORS,
    DISTURBANCE_NAMES,
    INPUT_NAMES,
    ROAD_NAMES,
    STATE_NAMES,
    TandemPlant,
)
from truckroll_env.tandem.sizing import roll_centre_height

U80 = 80 / 3.6
STEADY = ["phi", "a_y", "R_1", "R_2", "R_3", "susp_roll_1", "susp_roll_3", "dFz_2L", "M_tyre_1"]


@pytest.fixture(scope="module")
def passive() -> TandemPlant:
    return TandemPlant.passive(U80)


@pytest.fixture(scope="module")
def active() -> TandemPlant:
    return TandemPlant(U80)


@pytest.fixture(scope="module")
def ride():
    return assemble(form="rolling", speed=U80)


def test_names_and_sizes(active: TandemPlant, passive: TandemPlant) -> None:
    assert active.state_names == STATE_NAMES and len(STATE_NAMES) == 40
    assert active.state_names[:14] == DOFS and active.state_names[28:30] == ("dP_1l", "Xv_1l")
    assert active.input_names == INPUT_NAMES == ("i_1l", "i_1r", "i_2l", "i_2r", "i_3l", "i_3r")
    assert active.disturbance_names == DISTURBANCE_NAMES and len(DISTURBANCE_NAMES) == 13
    assert (active.A.shape, active.B1.shape, active.B2.shape) == ((40, 40), (40, 13), (40, 6))
    assert passive.n_states == 28 and passive.n_inputs == 0
    assert [active.state_names[k] for k in active.pressure_index] == [f"dP_{j}" for j in ACTUATORS]
    assert [active.state_names[k] for k in active.spool_index] == [f"Xv_{j}" for j in ACTUATORS]
    # the road rates drive no state: the change of variable of the ride model absorbs them
    assert not active.B1[:, 7:].any()


def test_passive_plant_is_the_ride_models_rolling_form(passive: TandemPlant, ride) -> None:
    sm = ride.state_matrices()
    assert np.array_equal(passive.A, sm["A"])
    assert np.array_equal(passive.B1[:, 1:7], sm["Bw"])
    assert np.array_equal(passive.B1[:, 0], sm["Bd"][:, 0])
    Cy, Dy = ride.seat_output()
    C, D1, _ = passive.output_matrix(["seat_x", "seat_y", "seat_z"])
    assert np.allclose(C, Cy, rtol=0, atol=1e-12 * np.abs(Cy).max())
    assert np.allclose(D1[:, 1:7], Dy, rtol=0, atol=1e-12 * np.abs(Dy).max())
    ours = [(m.omega, m.zeta) for m in state_modes(ride, passive.A)]
    theirs = [(m.omega, m.zeta) for m in state_modes(ride)]
    assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-9)


def test_passive_frequency_response_equals_the_receptance(passive: TandemPlant, ride) -> None:
    """The state-space route (named outputs, road elevations and their rates) against the
    second-order solve ``(K - w^2 M + j w C)^-1 (Bk + j w Bc)`` of the ride model."""
    w = np.array([0.5, 7.0, 70.0])
    H = ride.receptance(w)  # (f, 14, 6)
    C, D1, _ = passive.output_matrix(list(DOFS))
    for k, wk in enumerate(w):
        X = np.linalg.solve(1j * wk * np.eye(28) - passive.A, passive.B1)
        G = C @ X + D1  # per unit of each disturbance
        ours = G[:, 1:7] + 1j * wk * G[:, 7:13]  # a sinusoidal road: w' = j w w
        assert np.allclose(ours, H[k], rtol=1e-9, atol=1e-12 * np.abs(H[k]).max())


def test_zero_current_dc_gains_equal_the_passive_plants(active, passive) -> None:
    """Leakage bleeds the pressures at DC (law 3 of docs/model.md s.6, on this truck)."""
    for dist in ("delta_f", "w_1L", "w_2R", "w_3L"):
        a = active.dc_gain(STEADY, dist)
        p = passive.dc_gain(STEADY, dist)
        assert np.allclose(a, p, rtol=1e-8, atol=1e-10 * np.abs(p).max()), dist
    st = active.steady_state(np.eye(13)[0])
    assert np.abs(st.x[active.pressure_index]).max() < 1e-6  # Pa per rad of steer


def test_steady_turn_equals_the_ride_analysis(active, ride) -> None:
    ref = steady_turn(ride, 1.0)
    st = active.steady_state(np.eye(13)[0])
    assert st.yaw_rate == pytest.approx(ref.r, rel=1e-10)
    assert st.a_y == pytest.approx(ref.a_y, rel=1e-10)
    assert np.allclose(st.x[:14], ref.a, rtol=1e-8, atol=1e-12)
    with pytest.raises(ValueError, match="psi"):
        active.steady_outputs(["psi"], np.eye(13)[0])  # the heading grows in a turn


def test_actuator_block_is_the_two_axle_models() -> None:
    """Same parameters, same coefficients: the pressure and spool rows of the plant against
    the two-axle model's descriptor rows (docs/model.md s.4) and the stated formulas."""
    act = ActuatorParams()
    plant = TandemPlant(U80, actuators=(act,) * 3)
    two = TruckModel(U80, actuator=act)
    i2 = {n: k for k, n in enumerate(two.state_names)}
    i3 = {n: k for k, n in enumerate(plant.state_names)}
    p2, x2, p3, x3 = i2["dP_fl"], i2["Xv_fl"], i3["dP_1l"], i3["Xv_1l"]
    c = two.E[p2, p2]
    assert c == pytest.approx(act.V_t / (4 * act.beta_e), rel=1e-15)
    assert c * plant.A[p3, p3] == pytest.approx(two.A0[p2, p2], rel=1e-14)
    assert c * plant.A[p3, x3] == pytest.approx(two.A0[p2, x2], rel=1e-14)
    assert plant.A[x3, x3] == pytest.approx(two.A0[x2, x2] / two.E[x2, x2], rel=1e-14)
    assert plant.B2[x3, 0] == pytest.approx(two.B02[x2, 0] / two.E[x2, x2], rel=1e-14)
    # the body-roll coupling: extension per unit roll is l_act for the left actuator
    v_phi = i3["phi_dot"]
    assert c * plant.A[p3, v_phi] == pytest.approx(two.A0[p2, i2["phi_dot"]], rel=1e-14)
    # and the moment of its pressure on the body roll
    I_xx = plant.truck.I_xx
    assert I_xx * plant.A[v_phi, p3] == pytest.approx(two.A0[2, p2], rel=1e-14)
    law = esvh_law(act)
    assert law.leakage == pytest.approx(act.K_p + act.C_tp, rel=1e-15)
    assert law.spool_gain == pytest.approx(act.K_v / act.tau, rel=1e-15)
    assert law.area == pytest.approx(act.A_p, rel=1e-15)
    assert law.flow_pressure == -act.K_p and law.flow_spool == act.K_x
    # the actuator acts on bounce and pitch too: a vertical force at (x_i, +-l_act)
    assert plant.A[i3["z_s_dot"], p3] != 0 and plant.A[i3["theta_dot"], p3] != 0


def test_overturning_balance_is_exact_in_steady_state(active) -> None:
    """Sum of the tyres' roll moments = the masses' lateral inertia at their heights plus the
    model's gravity moment, with zero current and with a steady antisymmetric current (the
    actuators' forces are internal)."""
    t = active.truck
    mz = t.m_s * t.h_cg + sum(t.unsprung_mass(i) * t.r_tyre for i in AXLES)
    gravity = sum(t.sprung_share(i) * t.g * (t.h_cg - roll_centre_height(t, i)) for i in AXLES)
    names = ["M_tyre_1", "M_tyre_2", "M_tyre_3", "a_y", "phi"]
    current = active.axle_expansion @ np.array([0.004, -0.002, 0.003])
    for u in (None, current):
        m1, m2, m3, a_y, phi = active.steady_outputs(names, np.eye(13)[0] * 0.01, u)
        lhs, rhs = m1 + m2 + m3, mz * a_y + gravity * phi
        assert lhs == pytest.approx(rhs, rel=1e-12)
    # the current moves the tyre moment only through the body's lateral CG shift
    base = active.steady_outputs(names, np.eye(13)[0] * 0.01)
    shifted = active.steady_outputs(names, np.eye(13)[0] * 0.01, current)
    assert shifted[4] != pytest.approx(base[4], rel=1e-3)


def test_load_transfer_sign_agrees_with_the_two_axle_env(active) -> None:
    """A left steer (delta_f > 0): the body rolls outward and every R is positive, as R_f, R_r."""
    R = active.dc_gain(["R_1", "R_2", "R_3", "phi", "a_y"])
    assert np.all(R > 0)
    two = TruckModel(U80)
    assert np.all(two.dc_gain(["R_f", "R_r", "phi", "a_y"]) > 0)
    # the front axle's single tyres: tyre moment = b_f W_1 g R_1 exactly
    m1, r1 = active.dc_gain(["M_tyre_1", "R_1"])
    t = active.truck
    assert m1 == pytest.approx(t.b_f * t.W_1 * t.g * r1, rel=1e-12)


def test_left_right_structure(active) -> None:
    """Antisymmetric currents drive no bounce or pitch, symmetric ones no roll, lurch or yaw."""
    sym_out = [*SYMMETRIC_DOFS, *(f"{d}_dot" for d in SYMMETRIC_DOFS)]
    anti_out = [d for d in DOFS if d not in SYMMETRIC_DOFS]
    anti = active.axle_expansion
    symmetric = np.abs(anti)
    for wk in (0.3, 5.0, 60.0):
        X = np.linalg.solve(1j * wk * np.eye(40) - active.A, active.B2)
        C_sym, _, _ = active.output_matrix(sym_out)
        C_anti, _, _ = active.output_matrix(anti_out)
        driven_anti, driven_sym = (
            np.abs(C_anti @ X @ anti).max(),
            np.abs(C_sym @ X @ symmetric).max(),
        )
        assert np.abs(C_sym @ X @ anti).max() < 1e-12 * driven_sym  # round-off of the solve
        assert np.abs(C_anti @ X @ symmetric).max() < 1e-12 * driven_anti
        assert driven_anti > 0 and driven_sym > 0
    # and a positive axle current rolls the body outward in a left turn, as in the two-axle env
    phi = active.steady_outputs(["phi"], None, anti @ np.array([0.01, 0.0, 0.0]))
    assert phi[0] > 0


def test_closed_valves_stiffen_roll_dynamically(active, passive) -> None:
    """At a lane change's frequency the hydraulic pair holds the body, at DC it has bled away."""
    w = 2 * np.pi * 0.5
    C, D1, _ = active.output_matrix(["phi"])
    Cp, D1p, _ = passive.output_matrix(["phi"])
    a = np.abs(C @ np.linalg.solve(1j * w * np.eye(40) - active.A, active.B1[:, 0]))[0]
    p = np.abs(Cp @ np.linalg.solve(1j * w * np.eye(28) - passive.A, passive.B1[:, 0]))[0]
    assert a < 0.5 * p
    assert max(ev.real for ev in active.eigenvalues()) < 1e-6  # stable but for the rigid pair


def test_bars_option_matches_the_ride_study() -> None:
    with_bars, without = arb_study(TandemTruckParams(), U80).roll_gradient_rolling
    for bars, ref in ((True, with_bars), (False, without)):
        phi, a_y = TandemPlant(U80, bars=bars).dc_gain(["phi", "a_y"])
        assert phi / a_y == pytest.approx(ref, rel=1e-9)
    with pytest.raises(ValueError, match="bars"):
        TandemPlant(U80, bars=1)


def test_bump_stop_contact_is_continuous_at_the_limit(active) -> None:
    limits = active.travel_limits()
    contact = (1, 0, 0, -1, 0, 0)
    plant, offset = active.bump_stop_contact(contact)
    assert plant.contact == contact and plant.n_states == active.n_states
    C, _, _ = active.output_matrix(["travel_1L", "travel_2R"])
    # a state with path 1L exactly at its rebound limit and 2R at its bump limit
    x = np.linalg.lstsq(C, [limits[0], -limits[3]], rcond=None)[0]
    assert np.allclose(plant.A @ x + offset, active.A @ x, rtol=0, atol=1e-9)
    # past the limit the stop pushes back along the spring
    beyond = 2 * x
    dv = (plant.A @ beyond + offset - active.A @ beyond)[14:28]
    assert dv[DOFS.index("z_1")] > 0  # rebound: the stop pulls the axle up towards the body
    same, zero = active.bump_stop_contact((0,) * 6)
    assert same is active and not zero.any()
    with pytest.raises(ValueError, match="contact"):
        active.bump_stop_contact((2, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="contact"):
        active.bump_stop_contact((1, 0))


def test_outputs_and_bad_input(active) -> None:
    names = active.output_names
    for needed in ("R_1", "R_3", "susp_roll_2", "travel_3R", "F_2r", "QL_1l", "M_3", "a_y",
                   "seat_y", "seat_roll", "dFz_1R", "ext_3l", *ROAD_NAMES):  # fmt: skip
        assert needed in names
    C, D1, D2 = active.output_matrix(["seat_y"])
    assert D2.shape == (1, 6) and np.isfinite(C).all() and np.isfinite(D1).all()
    with pytest.raises(ValueError, match="unknown output 'nope'"):
        active.output_matrix(["nope"])
    with pytest.raises(ValueError, match="speed"):
        TandemPlant(0.5)
    with pytest.raises(ValueError, match="actuators"):
        TandemPlant(U80, actuators=(ActuatorParams(),))
    with pytest.raises(ValueError, match="truck"):
        TandemPlant(U80, truck="big")
    with pytest.raises(ValueError, match="disturbance"):
        active.dc_gain(["phi"], "wind")
    assert len(WHEEL_PATHS) == 6


def test_hydraulic_system_holds_relieved_pressures(active) -> None:
    """The relief modes of the core's valve step: a held pressure does not move, the others
    and the extra inflow follow the pressure equation ``c dP' = ... + q``."""
    A, B = active.hydraulic_system()
    assert np.array_equal(A, active.A)
    assert np.array_equal(B[:, :13], active.B1) and np.array_equal(B[:, 13:19], active.B2)
    assert not B[:, -1].any()
    p = active.pressure_index
    law = active.laws[3]
    assert B[p[3], 19 + 3] == pytest.approx(1.0 / law.compliance)
    held = (0, 0, 0, 1, 0, -1)
    Ah, Bh = active.hydraulic_system(held)
    for k, h in enumerate(held):
        assert (not Ah[p[k]].any() and not Bh[p[k]].any()) == bool(h)
    assert np.array_equal(Ah[:28], active.A[:28])  # the body and axles keep feeling them
    plant, offset = active.bump_stop_contact((0, 1, 0, 0, 0, 0))
    _, Bc = plant.hydraulic_system()
    assert np.array_equal(Bc[:, -1], offset)
    with pytest.raises(ValueError, match="held"):
        active.hydraulic_system((1, 0, 0, 0))
    with pytest.raises(ValueError, match="passive"):
        TandemPlant.passive(U80).hydraulic_system()
