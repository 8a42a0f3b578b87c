"""Figures and CSV tables of the ride analyses (matplotlib, Agg backend)."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from truckroll_env.ride.model import DOF_LABELS, DOFS  # noqa: E402

__all__ = ["ANGLE_DOFS", "write_frf", "write_arb"]

ANGLE_DOFS = frozenset({"theta", "phi", "psi", "phi_1", "phi_2", "phi_3"})
_DPI = 72


def _unit(dof: str) -> str:
    return "deg/m" if dof in ANGLE_DOFS else "m/m"


def _scale(dof: str) -> float:
    return 180.0 / np.pi if dof in ANGLE_DOFS else 1.0


def write_frf(
    out: Path,
    f_hz: NDArray[np.float64],
    responses: dict[str, NDArray[np.complex128]],
    outputs: tuple[str, ...],
    title: str,
    stem: str = "ride_frf",
) -> tuple[Path, Path]:
    """Write a CSV (SI: m/m, rad/m, phase in rad) and a PNG grid of response magnitudes.

    :param out: output directory (created).
    :param f_hz: frequencies (Hz).
    :param responses: case label -> array (len(f), 14) of complex responses per metre of road.
    :param outputs: DOFs to write and plot.
    :param title: figure title.
    :param stem: file name stem.
    """
    out.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = out / f"{stem}.csv", out / f"{stem}.png"
    with csv_path.open("w", newline="") as fh:
        wr = csv.writer(fh)
        head = ["freq_hz"]
        for case in responses:
            for d in outputs:
                u = "rad_per_m" if d in ANGLE_DOFS else "m_per_m"
                head += [f"{d}_{case}_abs_{u}", f"{d}_{case}_phase_rad"]
        wr.writerow(head)
        for k, f in enumerate(f_hz):
            row = [f"{f:.6g}"]
            for X in responses.values():
                for d in outputs:
                    v = X[k, DOFS.index(d)]
                    row += [f"{abs(v):.6e}", f"{np.angle(v):.6f}"]
            wr.writerow(row)
    ncol = min(4, len(outputs))
    nrow = int(np.ceil(len(outputs) / ncol))
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(3 * ncol, 2.3 * nrow + 0.4), sharex=True, squeeze=False
    )
    for ax, d in zip(axes.flat, outputs, strict=False):
        for case, X in responses.items():
            ax.loglog(f_hz, np.abs(X[:, DOFS.index(d)]) * _scale(d), label=case, lw=1.2)
        ax.set_title(DOF_LABELS[d], fontsize=9)
        ax.set_ylabel(_unit(d), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="major", alpha=0.3)
    for ax in axes.flat[len(outputs) :]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(png_path, dpi=_DPI)
    plt.close(fig)
    return csv_path, png_path


def write_arb(
    out: Path,
    f_hz: NDArray[np.float64],
    with_bars: NDArray[np.complex128],
    without_bars: NDArray[np.complex128],
    title: str,
    stem: str = "ride_arb",
) -> tuple[Path, Path]:
    """Body roll, yaw and lurch per metre of anti-phase road, with and without the bars.

    :param out: output directory (created).
    :param f_hz: frequencies (Hz).
    :param with_bars: responses (len(f), 14) with the bars.
    :param without_bars: responses without the bars.
    :param title: figure title.
    :param stem: file name stem.
    """
    dofs = ("phi", "psi", "y_s")
    return write_frf(
        out, f_hz, {"with bars": with_bars, "without bars": without_bars}, dofs, title, stem
    )
