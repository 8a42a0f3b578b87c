"""Command line of the tandem plant: ``python -m truckroll_env.tandem VERB`` (docs/tandem.md).

Verbs (SI inside; km/h, Hz, degrees and g only here):

- ``sizing``: the actuators and bump stops of each axle, by the rules of
  :mod:`~truckroll_env.tandem.sizing`;
- ``modes [--speed-kmh 80] [--no-bars]``: the first-order modes, passive beside closed valves;
- ``steady [--speed-kmh 80]``: roll gradient, load transfer per axle and the first lift-off in
  steady cornering, with and without the anti-roll bars, passive and with zero current;
- ``comfort [--speeds-kmh 60 80 100] [--classes B C] [--correlation 0]``: ISO 2631-1 weighted
  r.m.s. and total value at the seat, frequency domain, passive and closed valves;
- ``hold [--speeds-kmh 60 80 100] [--substeps 1 2 4 8]``: the comfort metric of the 0.02 s step
  against the frequency domain, per road hold and internal step; and the lead-in needed.

Bad arguments raise :class:`ValueError` from :func:`main`; as a script they print ``error: ...``
and exit with status 2.
"""

from __future__ import annotations

import argparse

import numpy as np

from truckroll_env.params import GRAVITY
from truckroll_env.ride.__main__ import _Parser, as_script, run_verb
from truckroll_env.ride.model import DOF_LABELS
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.tandem.analyses import (
    hold_study,
    lead_in_study,
    plant_modes,
    ride_reference,
    steady_cornering,
    steering_response,
)
from truckroll_env.tandem.comfort import AXES, comfort_frequency_domain
from truckroll_env.tandem.discrete import check_substeps
from truckroll_env.tandem.plant import TandemPlant
from truckroll_env.tandem.road import class_range
from truckroll_env.tandem.sizing import bump_stops, reference_lateral_acceleration, size_actuators
from truckroll_env.units import DEG, kmh_to_ms


def _speed(kmh: float) -> float:
    if not np.isfinite(kmh) or not 10.0 <= kmh <= 150.0:
        raise ValueError(f"--speed-kmh must be in [10, 150] km/h, got {kmh!r}")
    return kmh_to_ms(kmh)


def cmd_sizing(args: argparse.Namespace) -> str:
    """The ``sizing`` verb."""
    truck = TandemTruckParams()
    a_ref = reference_lateral_acceleration()
    L = [
        "actuator sizing (assumed): capacity per axle = a_ref x W_s,i (h_cg - h_rc,i), "
        f"a_ref = {a_ref:.3f} m/s^2 ({a_ref / GRAVITY:.3f} g), the two-axle truck's ratio",
        f"{'axle':>4} {'W_s(h-h_rc) kg m':>17} {'capacity kN m':>14} {'scale':>6} "
        f"{'l_act m':>8} {'A_p m^2':>9} {'F(P_s) kN':>9} {'hyd. roll MN m/rad':>18} "
        f"{'hyd. axial MN/m':>15}",
    ]
    for s in size_actuators(truck):
        p = s.params
        L.append(
            f"{s.axle:>4} {s.demand:17.1f} {s.capacity / 1e3:14.2f} {s.scale:6.3f} "
            f"{p.l_act:8.3f} {p.A_p:9.3e} {p.max_force / 1e3:9.2f} "
            f"{s.hydraulic_roll_stiffness / 1e6:18.2f} {s.hydraulic_stiffness / 1e6:15.2f}"
        )
    L.append("bump stops (assumed): travel_max = s_i x susp_roll_max, k = k_stop / (2 s_i^2)")
    L.append(f"{'axle':>4} {'travel_max mm':>13} {'k MN/m':>8} {'c kN s/m':>9}")
    for b in bump_stops(truck):
        L.append(f"{b.axle:>4} {b.travel_max * 1e3:13.1f} {b.k / 1e6:8.2f} {b.c / 1e3:9.2f}")
    return "\n".join(L)


def _mode_lines(plant: TandemPlant) -> list[str]:
    lines = []
    for pm in plant_modes(plant):
        m = pm.mode
        if pm.spool:
            what, kind = "valve spool, -1/tau", f"{'real':>7} {'':6}  tau {1 / m.omega:.3f} s"
        else:
            what = ", ".join(f"{DOF_LABELS[d]} {e:.0%}" for d, e in m.dominant())
            if m.oscillatory:
                kind = f"{m.hz:7.3f} {m.zeta:6.3f}"
            elif m.omega == 0:
                kind = f"{'rigid':>7} {'':6}"
            else:
                kind = f"{'real':>7} {'':6}  tau {1 / m.omega:.3f} s"
        lines.append(f"  {m.omega:10.3f} {kind}  {what}")
    return lines


def cmd_modes(args: argparse.Namespace) -> str:
    """The ``modes`` verb."""
    U = _speed(args.speed_kmh)
    bars = not args.no_bars
    L = [
        f"first-order modes, rolling tyres at {args.speed_kmh:g} km/h, anti-roll bars "
        f"{'kept' if bars else 'removed'} (|lambda| rad/s, Hz, zeta; real: time constant)"
    ]
    for title, plant in (
        ("passive (no actuators)", TandemPlant.passive(U, bars=bars)),
        ("six actuators, valves closed (zero current)", TandemPlant(U, bars=bars)),
    ):
        L.append(f"{title}: {plant.n_states} states")
        L.extend(_mode_lines(plant))
        L.append(f"  largest real part {plant.eigenvalues()[0].real:+.3e} 1/s")
    return "\n".join(L)


def cmd_steady(args: argparse.Namespace) -> str:
    """The ``steady`` verb."""
    U = _speed(args.speed_kmh)
    L = [
        f"steady cornering at {args.speed_kmh:g} km/h (exact steady state, zero current)",
        f"{'case':38s} {'deg/g':>7} {'R_1/g':>7} {'R_2/g':>7} {'R_3/g':>7} "
        f"{'lift-off g':>10} {'first':>5}",
    ]
    for bars in (True, False):
        for closed in (False, True):
            plant = TandemPlant(U, bars=bars) if closed else TandemPlant.passive(U, bars=bars)
            s = steady_cornering(plant)
            case = f"{'passive' if not closed else 'closed valves'}, bars {'kept' if bars else 'removed'}"
            R = [r * GRAVITY for r in s.load_transfer]
            L.append(
                f"{case:38s} {s.roll_gradient * GRAVITY / DEG:7.3f} {R[0]:7.4f} {R[1]:7.4f} "
                f"{R[2]:7.4f} {s.liftoff_acceleration / GRAVITY:10.4f} {s.first_axle:>5}"
            )
    L.append(
        "sinusoidal steering, bars kept: |phi| / |a_y| (deg/g) and |R_i| / |a_y| (per g) at "
        "the steering frequency"
    )
    names = ["phi", "a_y", *(f"R_{i}" for i in AXLES)]
    for f in (0.1, 0.25, 0.5, 1.0):
        for closed in (False, True):
            plant = TandemPlant(U) if closed else TandemPlant.passive(U)
            h = np.abs(steering_response(plant, f, names))
            per_g = h[2:] / h[1] * GRAVITY
            L.append(
                f"  {f:4.2f} Hz {'closed valves' if closed else 'passive':>13} "
                f"{h[0] / h[1] * GRAVITY / DEG:7.3f} " + " ".join(f"{r:7.4f}" for r in per_g)
            )
    return "\n".join(L)


def cmd_comfort(args: argparse.Namespace) -> str:
    """The ``comfort`` verb."""
    classes = class_range((args.classes[0], args.classes[-1]))
    axes = tuple(AXES)
    L = [
        f"ISO 2631-1 at the driver's seat, frequency domain, left/right correlation "
        f"{args.correlation:g}, zero current (roll: W_e, k = {AXES['roll'].factor} m/rad)",
        f"{'class':>5} {'km/h':>5} {'plant':>13} "
        + " ".join(f"{'a_w' + a:>8}" for a in axes)
        + f" {'a_v':>7}",
    ]
    for c in classes:
        for kmh in args.speeds_kmh:
            U = _speed(kmh)
            for name, plant in (
                ("passive", TandemPlant.passive(U)),
                ("closed valves", TandemPlant(U)),
            ):
                r = comfort_frequency_domain(plant, c, args.correlation, axes)
                L.append(
                    f"{c:>5} {kmh:5g} {name:>13} "
                    + " ".join(f"{r[a]:8.4f}" for a in axes)
                    + f" {r['a_v']:7.4f}"
                )
    return "\n".join(L)


def cmd_hold(args: argparse.Namespace) -> str:
    """The ``hold`` verb."""
    speeds = [_speed(k) for k in args.speeds_kmh]
    for n in args.substeps:
        check_substeps(n)
    if not np.isfinite(args.period) or not 1.0 <= args.period <= 600.0:
        raise ValueError(f"--period must be in [1, 600] s, got {args.period!r}")
    rows = hold_study(
        speeds, args.substeps, ("foh", "zoh"), road_class=args.road_class, period=args.period
    )
    L = [
        f"comfort metric at the 0.02 s step vs the frequency domain, class "
        f"{args.road_class}, seed 0, {args.period:g} s after 15 s of lead-in "
        f"(error of the time domain, %)",
        f"{'km/h':>5} {'plant':>13} {'hold':>4} {'knots/step':>10} {'h ms':>5} "
        f"{'a_wz':>7} {'a_wy':>7} {'a_wroll':>7} {'a_v':>7}",
    ]
    for r in rows:
        errs = " ".join(f"{100 * r.error(a):+7.2f}" for a in ("z", "y", "roll", "a_v"))
        L.append(
            f"{r.speed * 3.6:5.0f} {'closed valves' if r.closed_valves else 'passive':>13} "
            f"{r.hold:>4} {r.substeps:>10} {20 / r.substeps:5.2f} {errs}"
        )
    ref = ride_reference(args.road_class, kmh_to_ms(80.0))
    L.append(
        "truckroll_env.ride at 80 km/h, same class (a_wx, a_wy, a_wz, a_v): "
        + ", ".join(f"{v:.4f}" for v in ref)
    )
    if args.lead:
        L.append(
            "lead-in before a 12.5 s episode (its road's period), 80 km/h, class C, 8 roads: "
            "r.m.s. of each axis relative to 40 s of lead-in"
        )
        L.append(f"{'plant':>13} {'lead s':>6} {'a_wz':>7} {'a_wy':>7} {'a_wroll':>7} {'a_v':>7}")
        for (closed, lead), r in lead_in_study(kmh_to_ms(80.0)).items():
            L.append(
                f"{'closed valves' if closed else 'passive':>13} {lead:6.1f} "
                + " ".join(f"{r[a]:7.4f}" for a in ("z", "y", "roll", "a_v"))
            )
    return "\n".join(L)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (raises ValueError instead of exiting)."""
    ap = _Parser(
        prog="python -m truckroll_env.tandem",
        description="The tandem-axle truck with an ESVH actuator pair per axle: reference figures",
    )
    sub = ap.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    sub.add_parser("sizing", help="actuators and bump stops per axle")
    m = sub.add_parser("modes", help="first-order modes, passive and closed valves")
    m.add_argument("--speed-kmh", type=float, default=80.0, help="forward speed, km/h (80)")
    m.add_argument("--no-bars", action="store_true", help="remove the passive anti-roll bars")
    s = sub.add_parser("steady", help="roll gradient, load transfer, first lift-off")
    s.add_argument("--speed-kmh", type=float, default=80.0, help="forward speed, km/h (80)")
    c = sub.add_parser("comfort", help="ISO 2631-1 comfort, frequency domain")
    c.add_argument("--speeds-kmh", type=float, nargs="+", default=[60.0, 80.0, 100.0],
                   help="forward speeds, km/h (60 80 100)")  # fmt: skip
    c.add_argument("--classes", nargs="+", default=["B", "C"],
                   help="ISO 8608 class range, low and high (B C)")  # fmt: skip
    c.add_argument("--correlation", type=float, default=0.0,
                   help="left/right coherence rho in [0, 1] (0: independent tracks)")  # fmt: skip
    h = sub.add_parser("hold", help="road hold and internal step against the frequency domain")
    h.add_argument("--speeds-kmh", type=float, nargs="+", default=[60.0, 80.0, 100.0],
                   help="forward speeds, km/h (60 80 100)")  # fmt: skip
    h.add_argument("--substeps", type=int, nargs="+", default=[1, 2, 4, 8],
                   help="road knots per 0.02 s step to try (1 2 4 8)")  # fmt: skip
    h.add_argument("--road-class", default="C", help="ISO 8608 class (C)")
    h.add_argument("--period", type=float, default=60.0,
                   help="analysed time, s: one period of the synthesised road (60)")  # fmt: skip
    h.add_argument("--lead", action="store_true", help="also measure the lead-in needed")
    return ap


_VERBS = {
    "sizing": cmd_sizing,
    "modes": cmd_modes,
    "steady": cmd_steady,
    "comfort": cmd_comfort,
    "hold": cmd_hold,
}


def main(argv: list[str] | None = None) -> str:
    """Run a verb, print and return its report.

    :param argv: arguments (default ``sys.argv[1:]``).
    :raises ValueError: on bad arguments or values.
    """
    return run_verb(build_parser(), _VERBS, argv)


if __name__ == "__main__":
    as_script(main)
