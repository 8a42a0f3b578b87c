"""ISO 2631-1 frequency weightings and ride comfort at the driver's seat (docs/ride.md s.5).

Weightings (ISO 2631-1:1997 Annex A): ``W = H_h H_l H_t H_s`` with the band limits
``f1 = 0.4 Hz`` (high-pass) and ``f2 = 100 Hz`` (low-pass), both Butterworth (``Q = 1/sqrt 2``),
the acceleration-velocity transition ``H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)`` and the
upward step ``H_s = (s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2)`` (gain ``(f5/f6)^2``
below the step, 1 above it):

- ``W_k`` (vertical): f3 = f4 = 12.5 Hz, Q4 = 0.63, f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz,
  Q6 = 0.91;
- ``W_d`` (horizontal): f3 = f4 = 2.0 Hz, Q4 = 0.63, no step;
- ``W_e`` (rotational, used by :mod:`truckroll_env.tandem` for roll): f3 = f4 = 1.0 Hz,
  Q4 = 0.63, no step.

Comfort: weighted r.m.s. ``a_w`` per axis at the seat (x, y with ``W_d``, z with ``W_k``,
multiplying factors 1) and the total value ``a_v = sqrt(a_wx^2 + a_wy^2 + a_wz^2)``. The seat
accelerometer is body-fixed: it reads ``a_y + g phi`` and ``a_x - g theta``.

Two independent routes: :func:`comfort_frequency_domain` integrates ``|W|^2`` times the seat
acceleration PSD obtained from the road PSD and the model's frequency response (python-control);
:func:`comfort_time_domain` simulates the model on a synthesised road (exact first-order-hold
discretisation), filters the seat signals with digital (bilinear) weighting filters and takes the
r.m.s.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as sla
import scipy.signal as ss
from numpy.typing import NDArray

from truckroll_env.ride import road as iso8608
from truckroll_env.ride.analyses import road_input_vector
from truckroll_env.ride.model import RideModel, assemble
from truckroll_env.ride.params import AXLES, TandemTruckParams

__all__ = [
    "WEIGHTINGS",
    "weighting_sections",
    "weighting",
    "ComfortResult",
    "comfort_frequency_domain",
    "weighted_rms_frequency_domain",
    "comfort_time_domain",
    "comfort",
]

_Q_BW = 1.0 / np.sqrt(2.0)
WEIGHTINGS: dict[str, dict[str, float | None]] = {
    "k": {
        "f1": 0.4,
        "f2": 100.0,
        "f3": 12.5,
        "f4": 12.5,
        "Q4": 0.63,
        "f5": 2.37,
        "Q5": 0.91,
        "f6": 3.35,
        "Q6": 0.91,
    },
    "d": {
        "f1": 0.4,
        "f2": 100.0,
        "f3": 2.0,
        "f4": 2.0,
        "Q4": 0.63,
        "f5": None,
        "Q5": None,
        "f6": None,
        "Q6": None,
    },
    "e": {
        "f1": 0.4,
        "f2": 100.0,
        "f3": 1.0,
        "f4": 1.0,
        "Q4": 0.63,
        "f5": None,
        "Q5": None,
        "f6": None,
        "Q6": None,
    },
}
"""ISO 2631-1 Annex A parameters (Hz) of ``W_k``, ``W_d`` and ``W_e`` (rotational: roll,
pitch and yaw accelerations in rad/s^2, weighted to rad/s^2)."""

AXIS_WEIGHTING = {"x": "d", "y": "d", "z": "k"}


def _kind(kind: str) -> dict[str, float | None]:
    if kind not in WEIGHTINGS:
        raise ValueError(f"weighting kind must be one of {sorted(WEIGHTINGS)}, got {kind!r}")
    return WEIGHTINGS[kind]


def weighting_sections(kind: str) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Analog second-order sections ``(b, a)`` (polynomials in s, rad/s) of a weighting.

    :param kind: ``"k"``, ``"d"`` or ``"e"``.
    """
    p = _kind(kind)
    w1, w2 = 2 * np.pi * p["f1"], 2 * np.pi * p["f2"]
    w3, w4 = 2 * np.pi * p["f3"], 2 * np.pi * p["f4"]
    secs = [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / _Q_BW, w1**2])),  # high-pass
        (np.array([0.0, 0.0, w2**2]), np.array([1.0, w2 / _Q_BW, w2**2])),  # low-pass
        # (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), scaled to monic denominator
        (np.array([0.0, w4**2 / w3, w4**2]), np.array([1.0, w4 / p["Q4"], w4**2])),
    ]
    if p["f5"] is not None:
        w5, w6 = 2 * np.pi * p["f5"], 2 * np.pi * p["f6"]
        # (s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2): gain (f5/f6)^2 ~ 0.5 below, 1 above
        secs.append((np.array([1.0, w5 / p["Q5"], w5**2]), np.array([1.0, w6 / p["Q6"], w6**2])))
    return secs


def weighting(kind: str, f: NDArray[np.float64] | float) -> NDArray[np.complex128]:
    """Complex weighting ``W(j 2 pi f)`` (band-limited, as tabulated in ISO 2631-1).

    :param kind: ``"k"`` (vertical), ``"d"`` (horizontal) or ``"e"`` (rotational).
    :param f: frequency (Hz).
    """
    s = 2j * np.pi * np.asarray(f, float)
    out = np.ones_like(s)
    for b, a in weighting_sections(kind):
        out = out * np.polyval(b, s) / np.polyval(a, s)
    return out


def _digital_weighting(kind: str, fs: float) -> NDArray[np.float64]:
    sos = []
    for b, a in weighting_sections(kind):
        bd, ad = ss.bilinear(b, a, fs)
        sos.append(np.concatenate([bd / ad[0], ad / ad[0]]))
    return np.array(sos)


@dataclass(frozen=True)
class ComfortResult:
    """Weighted r.m.s. accelerations at the driver's seat (m/s^2).

    :param a_wx: longitudinal (W_d).
    :param a_wy: lateral (W_d).
    :param a_wz: vertical (W_k).
    :param method: ``"frequency"`` or ``"time"``.
    """

    a_wx: float
    a_wy: float
    a_wz: float
    method: str

    @property
    def a_v(self) -> float:
        """Total value ``sqrt(a_wx^2 + a_wy^2 + a_wz^2)`` (m/s^2)."""
        return float(np.sqrt(self.a_wx**2 + self.a_wy**2 + self.a_wz**2))

    def as_tuple(self) -> tuple[float, float, float, float]:
        """``(a_wx, a_wy, a_wz, a_v)`` (m/s^2)."""
        return (self.a_wx, self.a_wy, self.a_wz, self.a_v)


def _check_speed(speed: float) -> float:
    if (
        isinstance(speed, bool)
        or not isinstance(speed, (int, float))
        or not (np.isfinite(speed) and speed > 0)
    ):
        raise ValueError(f"speed must be a positive number (m/s), got {speed!r}")
    return float(speed)


def _model(params: TandemTruckParams | None, speed: float) -> RideModel:
    return assemble(params, "rolling", speed)


def _seat_system(model: RideModel) -> control.StateSpace:
    sm = model.state_matrices()
    Cy, Dy = model.seat_output()
    return control.ss(sm["A"], sm["Bw"], Cy, Dy)


def comfort_frequency_domain(
    road_class: str,
    speed: float,
    correlation: float = 0.0,
    params: TandemTruckParams | None = None,
    *,
    band: tuple[float, float] = iso8608.ISO_BAND,
    n_freq: int = 4000,
) -> ComfortResult:
    """Weighted r.m.s. at the seat from the road PSD and the frequency response (rolling form).

    The road is two independent ISO 8608 sources, ``L`` (left track) and ``I``; the right track
    is ``rho L + sqrt(1 - rho^2) I``; each axle sees the front profile delayed by ``x_i/U``.
    ``S_a(f) = (|h_L|^2 + |h_I|^2) G_d(f/U)/U`` and ``a_w^2 = int |W|^2 S_a df`` over the
    temporal band ``U n_lo .. U n_hi``.

    :param road_class: ISO 8608 class ``"A"``-``"H"``.
    :param speed: forward speed (m/s), positive.
    :param correlation: left/right correlation ``rho`` in [0, 1].
    :param params: truck parameters (default: reference truck).
    :param band: spatial-frequency band of the road (cycle/m).
    :param n_freq: points of the logarithmic frequency grid.
    """
    U = _check_speed(speed)
    rho = iso8608.check_correlation(correlation)
    iso8608.class_gd0(road_class)
    model = _model(params, U)
    kinds = [AXIS_WEIGHTING[axis] for axis in "xyz"]
    out = weighted_rms_frequency_domain(
        _seat_system(model), model.params, U, road_class, rho, kinds, band=band, n_freq=n_freq
    )
    return ComfortResult(*out, method="frequency")


def weighted_rms_frequency_domain(
    system: control.StateSpace,
    params: TandemTruckParams,
    speed: float,
    road_class: str,
    correlation: float,
    kinds: list[str],
    *,
    band: tuple[float, float] = iso8608.ISO_BAND,
    n_freq: int = 4000,
) -> list[float]:
    """Weighted r.m.s. of each output of a linear system driven by the six wheel paths.

    The road model of :func:`comfort_frequency_domain`: two independent ISO 8608 sources, the
    left track and an independent one, the right track ``rho L + sqrt(1 - rho^2) I``, each axle
    delayed by ``x_i / U``; output ``k`` weighted by ``kinds[k]``.

    :param system: inputs the elevations of :data:`~truckroll_env.ride.model.WHEEL_PATHS` (m),
        outputs in SI units.
    :param params: the truck (axle positions for the delays).
    :param speed: forward speed (m/s), positive.
    :param road_class: ISO 8608 class ``"A"``-``"H"``.
    :param correlation: left/right correlation ``rho`` in [0, 1].
    :param kinds: weighting of each output, ``"k"``, ``"d"`` or ``"e"``.
    :param band: spatial-frequency band of the road (cycle/m).
    :param n_freq: points of the logarithmic frequency grid.
    :returns: the weighted r.m.s. of each output (output units).
    """
    U = _check_speed(speed)
    rho = iso8608.check_correlation(correlation)
    if system.ninputs != 6 or system.noutputs != len(kinds):
        raise ValueError(
            f"system must have 6 road inputs and {len(kinds)} outputs, got "
            f"{system.ninputs} inputs and {system.noutputs} outputs"
        )
    f = np.geomspace(U * band[0], U * band[1], n_freq)
    w = 2 * np.pi * f
    resp = control.frequency_response(system, w)
    H = np.moveaxis(np.asarray(resp.complex).reshape(len(kinds), 6, n_freq), -1, 0)
    d = road_input_vector(params, w, U, "in")  # delays, left = right = 1
    left = d[:, 0::2]  # (nf, 3 axles)
    HL, HR = H[:, :, 0::2], H[:, :, 1::2]
    h_left = np.einsum("fai,fi->fa", HL + rho * HR, left)
    h_ind = np.sqrt(1 - rho**2) * np.einsum("fai,fi->fa", HR, left)
    G = iso8608.psd(f / U, road_class) / U
    out = []
    for a, kind in enumerate(kinds):
        Wf = np.abs(weighting(kind, f)) ** 2
        S = (np.abs(h_left[:, a]) ** 2 + np.abs(h_ind[:, a]) ** 2) * G
        out.append(float(np.sqrt(np.trapezoid(Wf * S, f))))
    return out


def _simulate_foh(
    A: NDArray[np.float64], B: NDArray[np.float64], u: NDArray[np.float64], dt: float
) -> NDArray[np.float64]:
    """States of ``x' = A x + B u`` from rest, ``u`` piecewise linear (exact FOH)."""
    n, m = B.shape
    E = np.zeros((n + 2 * m, n + 2 * m))
    E[:n, :n] = A * dt
    E[:n, n : n + m] = B * dt
    E[n : n + m, n + m :] = np.eye(m)
    F = sla.expm(E)
    Ad, G1, G2 = F[:n, :n], F[:n, n : n + m], F[:n, n + m :]
    # x_{k+1} = Ad x_k + (G1 - G2) u_k + G2 u_{k+1}
    drive = u[:-1] @ (G1 - G2).T + u[1:] @ G2.T
    x = np.zeros((len(u), n))
    AdT = Ad.T
    for k in range(len(u) - 1):
        x[k + 1] = x[k] @ AdT + drive[k]
    return x


def comfort_time_domain(
    road_class: str,
    speed: float,
    correlation: float = 0.0,
    params: TandemTruckParams | None = None,
    *,
    seed: int = 0,
    duration: float = 60.0,
    warmup: float = 15.0,
    fs: float = 1000.0,
    band: tuple[float, float] = iso8608.ISO_BAND,
) -> ComfortResult:
    """Weighted r.m.s. at the seat from a time-domain simulation on a synthesised road.

    The road (length ``U duration``, periodic) is driven over for ``warmup + duration``; the
    first ``warmup`` seconds are discarded. Seat signals are filtered by bilinear digital
    versions of ``W_d``/``W_k``.

    :param road_class: ISO 8608 class ``"A"``-``"H"``.
    :param speed: forward speed (m/s), positive.
    :param correlation: left/right correlation in [0, 1].
    :param params: truck parameters.
    :param seed: seed of the ``numpy.random.Generator`` drawing the phases.
    :param duration: analysed time (s), one period of the road.
    :param warmup: discarded lead-in (s).
    :param fs: sample rate (Hz).
    :param band: spatial-frequency band of the road (cycle/m).
    """
    U = _check_speed(speed)
    rho = iso8608.check_correlation(correlation)
    iso8608.class_gd0(road_class)
    for name, v in (("duration", duration), ("warmup", warmup), ("fs", fs)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive, got {v!r}")
    model = _model(params, U)
    rng = np.random.default_rng(seed)
    dx = U / fs
    shifts = tuple(model.params.axle_x(i) for i in AXLES)
    _, left, right = iso8608.profile_pair(
        U * duration, dx, road_class, rho, rng, shifts=shifts, band=band
    )
    N = left.shape[1]
    nw = int(round(warmup * fs))
    idx = np.arange(-nw, N) % N  # periodic road: the lead-in is the end of the period
    w = np.empty((len(idx), 6))
    w[:, 0::2] = left[:, idx].T
    w[:, 1::2] = right[:, idx].T
    sm = model.state_matrices()
    x = _simulate_foh(sm["A"], sm["Bw"], w, 1.0 / fs)
    Cy, Dy = model.seat_output()
    y = x @ Cy.T + w @ Dy.T
    out = []
    for axis, a in zip("xyz", range(3), strict=True):
        yw = ss.sosfilt(_digital_weighting(AXIS_WEIGHTING[axis], fs), y[:, a])
        out.append(float(np.sqrt(np.mean(yw[nw:] ** 2))))
    return ComfortResult(*out, method="time")


def comfort(
    road_class: str,
    speed: float,
    correlation: float = 0.0,
    params: TandemTruckParams | None = None,
    *,
    seed: int = 0,
    duration: float = 60.0,
) -> tuple[ComfortResult, ComfortResult]:
    """Both routes: ``(frequency-domain, time-domain)`` results.

    :param road_class: ISO 8608 class.
    :param speed: forward speed (m/s).
    :param correlation: left/right correlation in [0, 1].
    :param params: truck parameters.
    :param seed: road-phase seed.
    :param duration: simulated time (s).
    """
    return (
        comfort_frequency_domain(road_class, speed, correlation, params),
        comfort_time_domain(road_class, speed, correlation, params, seed=seed, duration=duration),
    )
