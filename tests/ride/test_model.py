"""Assembly from the element list: the laws of spec s.3 that hold exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from truckroll_env.ride.analyses import bicycle_yaw_rate_gain, steady_turn, yaw_rate_gain
from truckroll_env.ride.model import DOFS, SYMMETRIC_DOFS, assemble
from truckroll_env.ride.params import TandemTruckParams

U80 = 80 / 3.6


@pytest.fixture(scope="module")
def standing():
    return assemble()


@pytest.fixture(scope="module")
def rolling():
    return assemble(form="rolling", speed=U80)


def test_mass_matrix_is_the_corrected_seed_diagonal(standing) -> None:
    p = standing.params
    expect = {
        "z_s": p.m_s,
        "theta": p.I_yy,
        "phi": p.I_xx,
        "y_s": p.m_s,
        "psi": p.I_zz,
        "z_2": p.m_2,
        "y_2": p.m_2,
        "phi_2": p.I_r2,
        "z_3": p.m_3,
        "phi_3": p.I_r3,
    }
    M = standing.M
    assert np.count_nonzero(M - np.diag(np.diag(M))) == 0
    for d, v in expect.items():
        assert M[DOFS.index(d), DOFS.index(d)] == pytest.approx(v, rel=1e-15)


def test_standing_K_C_symmetric(standing) -> None:
    for A in (standing.K, standing.C):
        assert np.abs(A - A.T).max() <= 1e-12 * np.abs(A).max()


def test_without_tyres_exactly_five_rigid_modes() -> None:
    m = assemble(tyres=False, gravity=False)
    ev = np.linalg.eigvalsh(m.K)
    scale = np.abs(ev).max()
    assert np.sum(np.abs(ev) < 1e-12 * scale) == 5
    assert np.sort(np.abs(ev))[5] > 1e-3 * scale
    # and the five are the rigid heave, lateral, roll, pitch, yaw
    for t, r in [
        ((0, 0, 1), (0, 0, 0)),
        ((0, 1, 0), (0, 0, 0)),
        ((0, 0, 0), (1, 0, 0)),
        ((0, 0, 0), (0, 1, 0)),
        ((0, 0, 0), (0, 0, 1)),
    ]:
        q = m.rigid_motion(t, r)
        assert np.abs(m.K @ q).max() <= 1e-9 * scale * np.abs(q).max()


def test_uniform_lift_is_pure_heave(standing) -> None:
    q = np.linalg.solve(standing.K, standing.Bk @ np.ones(6))
    heave = np.array([1.0 if d in ("z_s", "z_1", "z_2", "z_3") else 0.0 for d in DOFS])
    assert np.abs(q - heave).max() < 1e-12


def test_left_right_symmetry_decouples_bounce_pitch(standing) -> None:
    s = [DOFS.index(d) for d in SYMMETRIC_DOFS]
    a = [j for j in range(14) if j not in s]
    for A in (standing.K, standing.C, standing.M):
        assert np.abs(A[np.ix_(s, a)]).max() == 0.0


def test_rolling_form_structure(rolling, standing) -> None:
    ipsi = DOFS.index("psi")
    e_lat = rolling.rigid_motion((0, 1, 0), (0, 0, 0))
    assert np.abs(rolling.K @ e_lat).max() < 1e-6  # no lateral stiffness
    # the slip term is the only non-symmetric part, and it sits in the psi column
    asym = rolling.K - rolling.K.T
    cols = np.where(np.abs(asym).max(axis=0) > 0)[0]
    assert ipsi in cols
    # the vertical part is unchanged from the standing form
    s = [DOFS.index(d) for d in SYMMETRIC_DOFS]
    assert np.array_equal(rolling.K[np.ix_(s, s)], standing.K[np.ix_(s, s)])
    p = rolling.params
    Bd = rolling.B_delta[:, 0]
    assert Bd[DOFS.index("y_1")] == pytest.approx(p.axle_cornering_stiffness(1), rel=1e-12)
    # the slip force acts at the contact patch, r below the axle centre
    assert Bd[DOFS.index("phi_1")] == pytest.approx(p.r_tyre * p.axle_cornering_stiffness(1))
    assert np.count_nonzero(Bd) == 2


@pytest.mark.parametrize("kmh", [30.0, 80.0, 110.0])
def test_yaw_rate_gain_equals_multi_axle_bicycle(kmh: float) -> None:
    U = kmh / 3.6
    m = assemble(form="rolling", speed=U)
    assert yaw_rate_gain(m) == pytest.approx(bicycle_yaw_rate_gain(m.params, U), rel=1e-10)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    W1=st.floats(5000, 9000),
    l2=st.floats(3.0, 5.0),
    coeff=st.floats(4.0, 9.0),
    hrc=st.floats(0.4, 1.0),
    kmh=st.floats(20, 120),
)
def test_yaw_rate_gain_bicycle_property(W1, l2, coeff, hrc, kmh) -> None:
    p = TandemTruckParams(W_1=W1, l_2=l2, cornering_coeff=coeff, h_rc_r=hrc)
    U = kmh / 3.6
    m = assemble(p, "rolling", U)
    assert yaw_rate_gain(m) == pytest.approx(bicycle_yaw_rate_gain(p, U), rel=1e-9)


def test_steady_turn_is_the_low_frequency_limit(rolling) -> None:
    st_ = steady_turn(rolling)
    w = 1e-3
    q = rolling.steer_receptance(w)[0]
    assert (1j * w * q[DOFS.index("psi")]).real == pytest.approx(st_.r, rel=1e-5)
    assert q[DOFS.index("phi")].real == pytest.approx(st_.a[DOFS.index("phi")], rel=1e-5)


def test_state_space_matches_receptance(rolling) -> None:
    sm = rolling.state_matrices()
    w = np.array([0.7, 6.0, 60.0])
    H = rolling.receptance(w)
    for k, wk in enumerate(w):
        X = np.linalg.solve(1j * wk * np.eye(28) - sm["A"], sm["Bw"])
        assert np.allclose(sm["Cq"] @ X, H[k], rtol=1e-9, atol=1e-12)


def test_bad_form_and_speed() -> None:
    with pytest.raises(ValueError, match="speed"):
        assemble(form="rolling", speed=0.0)
    with pytest.raises(ValueError, match="speed"):
        assemble(form="rolling", speed=-3.0)
    with pytest.raises(ValueError, match="form"):
        assemble(form="sliding")
