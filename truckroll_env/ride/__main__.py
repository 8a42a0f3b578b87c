"""Command line of the tandem-axle ride model: ``python -m truckroll_env.ride VERB``.

Verbs (SI inside; Hz, km/h and degrees only here):

- ``modes [--form standing|rolling] [--speed-kmh V]``: natural frequencies with dominant DOFs.
  Standing form (default): the 14 undamped frequencies beside the seed's Table 2. Rolling form:
  the first-order eigenvalues at the speed.
- ``frf --out DIR [--speed-kmh 80] [--form rolling|standing]``: responses to a unit sinusoidal
  road, left/right in phase and in anti-phase, wheelbase delay at the speed; PNG and CSV.
  Rolling tyre form by default.
- ``arb [--speed-kmh 80] [--out DIR]``: with/without anti-roll bars: undamped frequencies
  (standing form), sway mode and roll gradient (both forms), roll/yaw/lurch responses (rolling).
- ``comfort --road-class C --speed-kmh 80 [--correlation 0.0] [--seed 0] [--duration 60]``:
  ISO 2631-1 weighted r.m.s. at the driver's seat on an ISO 8608 road, frequency domain beside
  time domain. Rolling tyre form. ``--correlation`` is the coherence of the left and right
  wheel tracks (0: independent, 1: identical).

Bad arguments raise :class:`ValueError` from :func:`main`; run as a script they print
``error: ...`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from truckroll_env.params import GRAVITY
from truckroll_env.ride.analyses import (
    FRF_OUTPUTS,
    SEED_TABLE2,
    arb_study,
    road_frf,
    state_modes,
    undamped_modes,
)
from truckroll_env.ride.model import DOF_LABELS, assemble
from truckroll_env.ride.params import TandemTruckParams
from truckroll_env.units import DEG, kmh_to_ms


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise ValueError(f"{self.prog}: {message}")


def _speed(kmh: float) -> float:
    if not np.isfinite(kmh) or kmh <= 0:
        raise ValueError(f"--speed-kmh must be positive, got {kmh!r}")
    return kmh_to_ms(kmh)


def _dominant(mode) -> str:  # noqa: ANN001
    return ", ".join(f"{DOF_LABELS[d]} {e:.0%}" for d, e in mode.dominant())


def cmd_modes(args: argparse.Namespace) -> str:
    """The ``modes`` verb."""
    p = TandemTruckParams()
    lines = []
    if args.form == "standing":
        modes = undamped_modes(assemble(p))
        lines.append("14 undamped natural frequencies, standing tyre form (as the seed's Table 2)")
        lines.append(
            f"{'#':>2} {'rad/s':>8} {'Hz':>7} {'Table2 rad/s':>12} {'ratio':>6}  "
            "dominant DOFs (kinetic energy)"
        )
        for j, (m, t) in enumerate(zip(modes, SEED_TABLE2, strict=True), 1):
            lines.append(
                f"{j:>2} {m.omega:8.3f} {m.hz:7.3f} {t:12.3f} {t / m.omega:6.2f}  {_dominant(m)}"
            )
        return "\n".join(lines)
    U = _speed(args.speed_kmh)
    modes = state_modes(assemble(p, "rolling", U))
    lines.append(
        f"first-order eigenvalues, rolling tyre form at {args.speed_kmh:g} km/h "
        f"(oscillatory: |lambda| and damping ratio; real: time constant)"
    )
    lines.append(f"{'#':>2} {'|lam| rad/s':>11} {'Hz':>7} {'zeta':>6}  dominant DOFs")
    for j, m in enumerate(modes, 1):
        if m.oscillatory:
            kind = f"{m.omega:11.3f} {m.hz:7.3f} {m.zeta:6.3f}"
        elif m.omega == 0:
            kind = f"{'0 (rigid)':>11} {'':7} {'':6}"
        else:
            kind = f"{m.omega:11.3f} {'real':>7} {'':6}  tau {1 / m.omega:.3f} s"
        lines.append(f"{j:>2} {kind}  {_dominant(m)}")
    return "\n".join(lines)


def _frf_grid(fmin: float, fmax: float, n: int = 300) -> np.ndarray:
    if not (0 < fmin < fmax):
        raise ValueError(f"need 0 < --fmin < --fmax, got fmin={fmin!r}, fmax={fmax!r}")
    return np.geomspace(fmin, fmax, n)


def cmd_frf(args: argparse.Namespace) -> str:
    """The ``frf`` verb."""
    from truckroll_env.ride.figures import write_frf

    U = _speed(args.speed_kmh)
    model = assemble(TandemTruckParams(), args.form, U if args.form == "rolling" else None)
    f = _frf_grid(args.fmin, args.fmax)
    resp = {ph: road_frf(model, 2 * np.pi * f, ph, U) for ph in ("in", "anti")}
    resp = {"in phase": resp["in"], "anti-phase": resp["anti"]}
    title = (
        f"Response per m of sinusoidal road, {args.form} tyre form, wheelbase delay at "
        f"{args.speed_kmh:g} km/h"
    )
    csv_path, png_path = write_frf(Path(args.out), f, resp, FRF_OUTPUTS, title)
    peak = f[np.argmax(np.abs(resp["in phase"][:, 0]))]
    return (
        f"frf ({args.form} tyre form, {args.speed_kmh:g} km/h): wrote {csv_path} and "
        f"{png_path}\nbody bounce peak (in phase) at {peak:.3f} Hz"
    )


def cmd_arb(args: argparse.Namespace) -> str:
    """The ``arb`` verb."""
    U = _speed(args.speed_kmh)
    p = TandemTruckParams()
    r = arb_study(p, U)
    L = [
        f"anti-roll bar study (k_A front {p.k_A_f / 1e3:g}, rear {p.k_A_r / 1e3:g} kN m/rad "
        f"each -> 0)"
    ]
    L.append("undamped natural frequencies, standing tyre form (Hz):")
    L.append(f"{'#':>2} {'with':>8} {'without':>8}")
    for j, (a, b) in enumerate(zip(*r.omega_standing, strict=True), 1):
        L.append(f"{j:>2} {a / 2 / np.pi:8.3f} {b / 2 / np.pi:8.3f}")
    L.append(f"{'quantity':58s} {'with':>8} {'without':>8}")
    rows = [
        ("lowest sway frequency, standing form (Hz)", [w / 2 / np.pi for w in r.sway_standing]),
        (
            f"lowest sway |lambda|, rolling form at {args.speed_kmh:g} km/h (Hz)",
            [w / 2 / np.pi for w in r.sway_rolling],
        ),
        ("  its damping ratio", list(r.sway_zeta_rolling)),
        (
            "roll gradient, rolling form, steady cornering (deg/g)",
            [x * GRAVITY / DEG for x in r.roll_gradient_rolling],
        ),
        (
            "roll gradient, standing form, static lateral load (deg/g)",
            [x * GRAVITY / DEG for x in r.roll_gradient_standing],
        ),
    ]
    for name, (a, b) in rows:
        L.append(f"{name:58s} {a:8.3f} {b:8.3f}")
    if args.out:
        from truckroll_env.ride.figures import write_arb

        f = _frf_grid(0.2, 30.0)
        m1 = assemble(p, "rolling", U)
        m0 = assemble(p.without_bars(), "rolling", U)
        X1 = road_frf(m1, 2 * np.pi * f, "anti")
        X0 = road_frf(m0, 2 * np.pi * f, "anti")
        csv_path, png_path = write_arb(
            Path(args.out),
            f,
            X1,
            X0,
            f"Body roll, yaw, lurch per m of anti-phase road, rolling form, "
            f"{args.speed_kmh:g} km/h",
        )
        L.append(f"wrote {csv_path} and {png_path}")
    return "\n".join(L)


def cmd_comfort(args: argparse.Namespace) -> str:
    """The ``comfort`` verb."""
    from truckroll_env.ride.comfort import comfort_frequency_domain, comfort_time_domain
    from truckroll_env.ride.road import class_gd0

    U = _speed(args.speed_kmh)
    gd0 = class_gd0(args.road_class)
    if args.duration <= 0:
        raise ValueError(f"--duration must be positive, got {args.duration!r}")
    fd = comfort_frequency_domain(args.road_class, U, args.correlation)
    td = comfort_time_domain(
        args.road_class, U, args.correlation, seed=args.seed, duration=args.duration
    )
    L = [
        f"ISO 2631-1 comfort at the driver's seat, ISO 8608 class {args.road_class.upper()} "
        f"(G_d(n0) = {gd0 * 1e6:g}e-6 m^3), {args.speed_kmh:g} km/h, left/right correlation "
        f"{args.correlation:g}, rolling tyre form",
        f"time domain: {args.duration:g} s, seed {args.seed}",
        f"{'axis':28s} {'freq-domain':>12} {'time-domain':>12} {'diff':>7}",
    ]
    names = ("a_wx (W_d) m/s^2", "a_wy (W_d) m/s^2", "a_wz (W_k) m/s^2", "a_v total m/s^2")
    for name, a, b in zip(names, fd.as_tuple(), td.as_tuple(), strict=True):
        diff = f"{(b - a) / a:+7.2%}" if a > 1e-12 else f"{'-':>7}"
        L.append(f"{name:28s} {a:12.4f} {b:12.4f} {diff}")
    return "\n".join(L)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (raises ValueError instead of exiting)."""
    ap = _Parser(
        prog="python -m truckroll_env.ride",
        description="14-DOF tandem-axle truck: modes, responses, anti-roll bar, comfort",
    )
    sub = ap.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    m = sub.add_parser("modes", help="natural frequencies and dominant DOFs")
    m.add_argument(
        "--form",
        choices=("standing", "rolling"),
        default="standing",
        help="tyre form: standing (lateral tyre springs, the seed's Table 2) or rolling "
        "(slip forces at --speed-kmh; first-order eigenvalues). Default: standing",
    )
    m.add_argument(
        "--speed-kmh", type=float, default=80.0, help="forward speed, km/h (rolling form; 80)"
    )
    f = sub.add_parser("frf", help="road frequency responses (PNG + CSV)")
    f.add_argument("--out", required=True, help="folder for ride_frf.png and ride_frf.csv")
    f.add_argument(
        "--speed-kmh",
        type=float,
        default=80.0,
        help="forward speed, km/h: sets the wheelbase delay and the rolling tyres (80)",
    )
    f.add_argument(
        "--form", choices=("rolling", "standing"), default="rolling", help="tyre form (rolling)"
    )
    f.add_argument("--fmin", type=float, default=0.2, help="lowest frequency, Hz (0.2)")
    f.add_argument("--fmax", type=float, default=30.0, help="highest frequency, Hz (30)")
    a = sub.add_parser("arb", help="with/without anti-roll bars")
    a.add_argument(
        "--speed-kmh", type=float, default=80.0, help="forward speed, km/h (rolling form; 80)"
    )
    a.add_argument(
        "--out", default=None, help="folder for ride_arb.png and ride_arb.csv (none: print only)"
    )
    c = sub.add_parser("comfort", help="ISO 2631-1 comfort on an ISO 8608 road")
    c.add_argument(
        "--road-class",
        required=True,
        help="ISO 8608 roughness class, A (smoothest) to H (roughest), each 4x the PSD of the last",
    )
    c.add_argument("--speed-kmh", type=float, required=True, help="forward speed, km/h")
    c.add_argument(
        "--correlation",
        type=float,
        default=0.0,
        help="coherence rho of the left and right wheel tracks, 0 to 1: right = rho left + "
        "sqrt(1 - rho^2) independent; 0 (default) independent tracks, 1 identical tracks "
        "(no roll input)",
    )
    c.add_argument(
        "--seed", type=int, default=0, help="seed of the road's random phases (time domain; 0)"
    )
    c.add_argument(
        "--duration",
        type=float,
        default=60.0,
        help="analysed record, s: one period of the synthesised road, after a 15 s lead-in (60)",
    )
    return ap


_VERBS = {"modes": cmd_modes, "frf": cmd_frf, "arb": cmd_arb, "comfort": cmd_comfort}


def main(argv: list[str] | None = None) -> str:
    """Run a verb, print and return its report.

    :param argv: arguments (default: ``sys.argv[1:]``).
    :raises ValueError: on bad arguments or values.
    """
    return run_verb(build_parser(), _VERBS, argv)


def run_verb(
    parser: argparse.ArgumentParser,
    verbs: dict[str, Callable[[argparse.Namespace], str]],
    argv: list[str] | None,
) -> str:
    """Parse ``argv``, run the chosen verb, print and return its report (the command lines of
    :mod:`truckroll_env.ride` and :mod:`truckroll_env.tandem`).

    :param parser: a parser whose subcommand lands in ``args.verb``.
    :param verbs: verb name -> function of the parsed arguments returning the report.
    :param argv: arguments (default: ``sys.argv[1:]``).
    """
    args = parser.parse_args(argv)
    text = verbs[args.verb](args)
    print(text)
    return text


def as_script(main_: Callable[[], object]) -> None:
    """Run ``main_`` as a script: a :class:`ValueError` prints ``error: ...`` and exits 2."""
    try:
        main_()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    as_script(main)
