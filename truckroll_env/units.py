"""Unit conversions for the user-facing edges (CLI flags, tables, plots). Inside, all is SI."""

from __future__ import annotations

import math

KMH = 1.0 / 3.6  # m/s per km/h
DEG = math.pi / 180.0  # rad per degree


def kmh_to_ms(speed_kmh: float) -> float:
    """Convert a speed from km/h to m/s."""
    return speed_kmh * KMH


def ms_to_kmh(speed_ms: float) -> float:
    """Convert a speed from m/s to km/h."""
    return speed_ms / KMH
