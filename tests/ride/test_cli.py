"""The command line: every verb, its files and its errors."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from truckroll_env.ride.__main__ import main

PNG = b"\x89PNG\r\n\x1a\n"


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+", text)]


def test_modes_prints_14_with_table2(capsys) -> None:
    out = main(["modes"])
    rows = [ln for ln in out.splitlines() if re.match(r"\s*\d+\s+\d", ln)]
    assert len(rows) == 14
    assert "292.850" in out and "4.989" in out
    assert capsys.readouterr().out.strip()


def test_modes_rolling() -> None:
    out = main(["modes", "--form", "rolling", "--speed-kmh", "60"])
    assert "rigid" in out and "body roll" in out


def test_frf_writes_png_and_csv(tmp_path: Path) -> None:
    main(["frf", "--out", str(tmp_path), "--speed-kmh", "70"])
    png, csv = tmp_path / "ride_frf.png", tmp_path / "ride_frf.csv"
    assert png.read_bytes()[:8] == PNG and png.stat().st_size < 150_000
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("freq_hz") and len(lines) > 100


def test_arb_prints_and_writes(tmp_path: Path) -> None:
    out = main(["arb", "--out", str(tmp_path)])
    assert "roll gradient" in out and _numbers(out)
    assert (tmp_path / "ride_arb.png").read_bytes()[:8] == PNG


def test_comfort_prints_both_domains() -> None:
    out = main(
        [
            "comfort",
            "--road-class",
            "C",
            "--speed-kmh",
            "80",
            "--correlation",
            "0.2",
            "--seed",
            "3",
            "--duration",
            "20",
        ]
    )
    total = next(ln for ln in out.splitlines() if ln.startswith("a_v"))
    a, b = _numbers(total)[:2]
    assert a > 0 and b == pytest.approx(a, rel=0.05)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["comfort", "--road-class", "Q", "--speed-kmh", "80"], "road_class"),
        (["comfort", "--road-class", "C", "--speed-kmh", "0"], "speed"),
        (
            ["comfort", "--road-class", "C", "--speed-kmh", "80", "--correlation", "2"],
            "correlation",
        ),
        (["modes", "--bogus"], "unrecognized"),
        (["frf"], "--out"),
        (["fly"], "invalid choice"),
        (["arb", "--speed-kmh", "-5"], "speed"),
    ],
)
def test_bad_arguments_raise(argv: list[str], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        main(argv)
