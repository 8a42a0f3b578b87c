"""The command line of the reference figures: each verb runs and reports; bad input names itself."""

from __future__ import annotations

import re

import pytest

from truckroll_env.tandem.__main__ import main


def test_sizing_and_steady() -> None:
    out = main(["sizing"])
    assert "a_ref = 8.774 m/s^2" in out and re.search(r"^\s+3\s+6604\.5", out, re.M)
    out = main(["steady", "--speed-kmh", "80"])
    rows = [ln for ln in out.splitlines() if ln.startswith(("passive", "closed"))]
    assert len(rows) == 4 and all(ln.split()[-1] == "3" for ln in rows)  # axle 3 lifts first
    assert "10.404" in out and "17.771" in out


def test_modes_lists_both_plants() -> None:
    out = main(["modes", "--speed-kmh", "60", "--no-bars"])
    assert "passive (no actuators): 28 states" in out and "valve spool" in out
    assert "removed" in out and out.count("rigid") >= 2


def test_comfort_and_hold() -> None:
    out = main(["comfort", "--speeds-kmh", "80", "--classes", "C", "C"])
    passive = next(ln for ln in out.splitlines() if "passive" in ln).split()
    assert float(passive[5]) == pytest.approx(0.8600, abs=2e-4)  # a_wz as truckroll_env.ride
    out = main(["hold", "--speeds-kmh", "80", "--substeps", "4", "--road-class", "B",
                "--period", "20"])  # fmt: skip
    errors = [float(ln.split()[-1]) for ln in out.splitlines() if re.match(r"\s+80 ", ln)]
    assert len(errors) == 4 and max(abs(e) for e in errors) < 1.0  # per cent


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["steady", "--speed-kmh", "5"], "speed"),
        (["comfort", "--classes", "D", "B"], "low <= high"),
        (["comfort", "--correlation", "2"], "correlation"),
        (["hold", "--substeps", "0", "--speeds-kmh", "80"], "substeps"),
        (["hold", "--period", "0"], "period"),
        (["fly"], "invalid choice"),
    ],
)
def test_bad_arguments_raise(argv: list[str], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        main(argv)
