"""Modes and the anti-roll bar study."""

from __future__ import annotations

import numpy as np
import pytest

from truckroll_env.ride.analyses import (
    SEED_TABLE2,
    arb_study,
    lowest_sway_frequency,
    road_frf,
    roll_gradient,
    state_modes,
    undamped_modes,
)
from truckroll_env.ride.model import DOFS, SYMMETRIC_DOFS, assemble
from truckroll_env.ride.params import TandemTruckParams

U80 = 80 / 3.6


@pytest.fixture(scope="module")
def arb():
    return arb_study(TandemTruckParams(), U80)


def test_fourteen_modes_within_spec_factor_of_table2() -> None:
    w = np.array([m.omega for m in undamped_modes(assemble())])
    assert len(w) == 14 and np.all(np.diff(w) > 0) and w[0] > 0
    ratio = np.array(SEED_TABLE2) / w
    assert np.all((ratio < 2.7) & (ratio > 1 / 2.7))


def test_mode_bands_stated_by_the_spec() -> None:
    modes = undamped_modes(assemble())
    hz = np.array([m.hz for m in modes])
    assert hz[0] > 0.75 and hz[4] < 2.95  # body modes 0.8-2.9 Hz
    assert modes[5].dominant()[0][0] == "z_1" and hz[5] == pytest.approx(8.5, abs=0.05)
    assert hz[6] > 11.0 and hz[10] < 13.5  # tandem hop and tramp
    assert hz[11] > 16.0 and hz[13] < 18.5  # axle lateral modes


def test_rolling_form_has_rigid_lateral_and_first_order_modes() -> None:
    modes = state_modes(assemble(form="rolling", speed=U80))
    rigid = [m for m in modes if not m.oscillatory and m.omega == 0]
    real = [m for m in modes if not m.oscillatory and m.omega > 0]
    assert len(rigid) == 2 and len(real) == 2
    assert all(m.zeta > 0 for m in modes if m.oscillatory)


def test_bars_removed_lower_sway_raise_roll_gradient(arb) -> None:
    assert arb.sway_standing[1] < arb.sway_standing[0]
    assert arb.sway_rolling[1] < arb.sway_rolling[0]
    assert arb.roll_gradient_rolling[1] > arb.roll_gradient_rolling[0] > 0
    assert arb.roll_gradient_standing[1] > arb.roll_gradient_standing[0] > 0


def test_bars_leave_bounce_and_pitch_modes_unchanged() -> None:
    def sym(p):
        return sorted(
            m.omega for m in undamped_modes(assemble(p)) if m.fraction(SYMMETRIC_DOFS) > 0.5
        )

    a, b = sym(TandemTruckParams()), sym(TandemTruckParams().without_bars())
    assert len(a) == 5
    assert np.allclose(a, b, rtol=1e-12)


def test_roll_gradient_forms_agree_and_match_the_roll_stiffness_law() -> None:
    # steady cornering (rolling) and a static lateral load (standing) share the lateral load
    # among the axles differently, but the body roll is set by the suspension: nearly equal
    p = TandemTruckParams()
    g_roll = roll_gradient(assemble(p, "rolling", U80))
    g_stand = roll_gradient(assemble(p))
    assert g_roll == pytest.approx(g_stand, rel=0.02)
    # stiffer bars lower the gradient
    stiff = p.replace(k_A_f=2 * p.k_A_f, k_A_r=2 * p.k_A_r)
    assert roll_gradient(assemble(stiff, "rolling", U80)) < g_roll


def test_in_phase_road_excites_no_roll_and_anti_phase_no_bounce() -> None:
    m = assemble(form="rolling", speed=U80)
    w = 2 * np.pi * np.geomspace(0.3, 20, 30)
    X_in, X_anti = road_frf(m, w, "in"), road_frf(m, w, "anti")
    for d in ("phi", "y_s", "psi", "phi_1", "y_2"):
        assert np.abs(X_in[:, DOFS.index(d)]).max() < 1e-12
    for d in SYMMETRIC_DOFS:
        assert np.abs(X_anti[:, DOFS.index(d)]).max() < 1e-12
    # quasi-static in-phase: the truck follows the road
    X0 = road_frf(m, np.array([1e-3]), "in")[0]
    assert X0[DOFS.index("z_s")].real == pytest.approx(1.0, abs=1e-4)


def test_lowest_sway_is_roll_lurch() -> None:
    m = assemble()
    w = lowest_sway_frequency(m)
    mode = next(md for md in undamped_modes(m) if md.omega == w)
    assert mode.fraction(("phi", "y_s")) > 0.9
