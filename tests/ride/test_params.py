"""Reference truck parameters: spec values, source tags, validation."""

from __future__ import annotations

import dataclasses
import math

import pytest

from truckroll_env.ride.params import TandemTruckParams


def test_lever_rule_reproduces_spec_sprung_mass_and_cg() -> None:
    p = TandemTruckParams()
    assert p.m_s == pytest.approx(21540.0, abs=1e-9)
    assert p.x_cg == pytest.approx(3.449, abs=5e-4)
    assert p.total_mass == pytest.approx(25000.0)


def test_every_field_has_unit_and_spec_tag_or_assumed() -> None:
    for f in dataclasses.fields(TandemTruckParams):
        src = f.metadata["source"]
        assert f.metadata["unit"]
        assert src.startswith(("V ", "L ", "A ", "L/A ")) or "assumed" in src or "gravity" in src, (
            f.name,
            src,
        )


def test_cornering_coefficient_is_0p12_per_degree_in_si() -> None:
    p = TandemTruckParams()
    assert p.cornering_coeff * math.pi / 180 == pytest.approx(0.12, rel=1e-12)
    # front tyre: 7 t over two tyres
    assert p.cornering_stiffness(1) == pytest.approx(0.12 * 180 / math.pi * 3500 * 9.81)
    assert p.axle_cornering_stiffness(2) == pytest.approx(0.12 * 180 / math.pi * 9000 * 9.81)


@pytest.mark.parametrize(
    ("field", "value"),
    [("k_t", 0.0), ("m_s_bad", 1.0), ("I_xx", -1.0), ("k_s_r", float("nan")), ("k_A_f", -5.0)],
)
def test_bad_values_raise_naming_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field.split("_bad")[0]):
        TandemTruckParams().replace(**{field: value})


def test_bars_may_be_zero_and_consistency_checks() -> None:
    assert TandemTruckParams().without_bars().k_A_r == 0.0
    with pytest.raises(ValueError, match="l_3"):
        TandemTruckParams(l_3=4.0)
    with pytest.raises(ValueError, match="W_2"):
        TandemTruckParams(W_2=1000.0)
    with pytest.raises(ValueError, match="b_r"):
        TandemTruckParams(b_r=0.1)
