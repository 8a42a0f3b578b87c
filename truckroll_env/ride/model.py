"""Assembly of the 14-DOF tandem-axle truck from an element list (docs/ride.md s.2).

The model is ``M q'' + C q' + K q = Bk w + Bc w' + B_delta delta_f + B_T T`` with

- ``q``: the 14 DOFs of :data:`DOFS` (body bounce, pitch, roll, lurch, yaw; bounce, roll, lurch
  of each axle), SI units (m, rad);
- ``w``: road elevations under the six wheel paths of :data:`WHEEL_PATHS` (m);
- ``delta_f``: front-wheel steer angle (rad), rolling tyre form only;
- ``T``: active anti-roll torques, one per axle, acting between body and axle roll (N m).

Nothing is typed entry by entry. Each body has a reference point and maps ``q`` to the small
displacement of any of its points, ``u(p) = t + theta x p`` (:meth:`Body.G`). Each element joins
a point of one body to a point of another body or to the road/ground along a unit vector ``n``;
its deflection is ``delta = g q - w_sel . w`` with ``g = n^T [G_1(p_1) - G_2(p_2)]``, and it adds
``k g^T g`` to ``K``, ``c g^T g`` to ``C``, ``k g^T w_sel^T`` to ``Bk`` and ``c g^T w_sel^T`` to
``Bc``. Rotational elements (anti-roll bars, the gravity pendulum) are the same on rotations.

Axes: x forward, y left, z up, origin on the ground under the front axle. Rotations are the
small rotation vector (roll about x, pitch about y, yaw about z), so positive roll moves the
top of the body to the right and positive pitch lowers the nose.

Two tyre forms (docs/ride.md s.2):

- ``"standing"``: lateral tyre springs (``k_ty``); all 14 modes elastically restrained;
  ``K`` and ``C`` symmetric; the seed's Table 2 form.
- ``"rolling"`` at speed ``U``: slip forces ``F_y = -C_alpha (y_c'/U - psi - delta_f)`` which add
  ``C_alpha/U g^T g`` to ``C``, ``-C_alpha g^T e_psi^T`` to ``K`` and ``C_alpha g^T`` to
  ``B_delta`` (front tyres). Lateral position and heading have no stiffness (``q`` is measured in a
  ground-fixed frame), so use the first-order eigenvalues of :meth:`RideModel.state_matrices`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from truckroll_env.ride.params import AXLES, TandemTruckParams

__all__ = [
    "DOFS",
    "WHEEL_PATHS",
    "SYMMETRIC_DOFS",
    "Body",
    "Element",
    "RideModel",
    "bodies",
    "elements",
    "assemble",
]

DOFS: tuple[str, ...] = (
    "z_s",
    "theta",
    "phi",
    "y_s",
    "psi",
    "z_1",
    "phi_1",
    "y_1",
    "z_2",
    "phi_2",
    "y_2",
    "z_3",
    "phi_3",
    "y_3",
)
"""Degrees of freedom, in this order (m or rad)."""

DOF_LABELS: dict[str, str] = {
    "z_s": "body bounce",
    "theta": "body pitch",
    "phi": "body roll",
    "y_s": "body lurch",
    "psi": "body yaw",
    **{f"z_{i}": f"axle {i} bounce" for i in AXLES},
    **{f"phi_{i}": f"axle {i} roll" for i in AXLES},
    **{f"y_{i}": f"axle {i} lurch" for i in AXLES},
}

SYMMETRIC_DOFS: tuple[str, ...] = ("z_s", "theta", "z_1", "z_2", "z_3")
"""DOFs that a left/right symmetric truck decouples from the others (bounce and pitch)."""

WHEEL_PATHS: tuple[str, ...] = ("1L", "1R", "2L", "2R", "3L", "3R")
"""Road wheel paths: axle number and side."""

FORMS = ("standing", "rolling")

Vec = tuple[float, float, float]
_X: Vec = (1.0, 0.0, 0.0)
_Y: Vec = (0.0, 1.0, 0.0)
_Z: Vec = (0.0, 0.0, 1.0)


def _skew(p: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


@dataclass(frozen=True)
class Body:
    """A rigid body: reference point (global, m), inertia and the DOFs of its motion.

    :param name: body name.
    :param origin: reference point (the CG) in vehicle axes (m).
    :param mass: mass (kg).
    :param inertia: principal moments about x, y, z through the reference (kg m^2).
    :param translation: DOF names of the x, y, z translations (``None`` = not a DOF).
    :param rotation: DOF names of the rotations about x, y, z (``None`` = not a DOF).
    """

    name: str
    origin: Vec
    mass: float
    inertia: Vec
    translation: tuple[str | None, str | None, str | None]
    rotation: tuple[str | None, str | None, str | None]

    def _select(self, names: tuple[str | None, ...]) -> NDArray[np.float64]:
        S = np.zeros((3, len(DOFS)))
        for row, dof in enumerate(names):
            if dof is not None:
                S[row, DOFS.index(dof)] = 1.0
        return S

    @property
    def T(self) -> NDArray[np.float64]:
        """3 x 14 map from ``q`` to the translation of the reference point."""
        return self._select(self.translation)

    @property
    def R(self) -> NDArray[np.float64]:
        """3 x 14 map from ``q`` to the small rotation vector."""
        return self._select(self.rotation)

    def G(self, point: Vec) -> NDArray[np.float64]:
        """3 x 14 map from ``q`` to the displacement of a body point, ``t + theta x p``.

        :param point: the point in vehicle axes (m), at static equilibrium.
        """
        p = np.asarray(point, float) - np.asarray(self.origin, float)
        return self.T - _skew(p) @ self.R


@dataclass(frozen=True)
class Element:
    """A spring/damper (or tyre slip) element between two bodies or a body and the road.

    :param name: element name.
    :param group: family (``spring``, ``damper``, ``tyre``, ``tyre_lateral``, ``link``, ``bar``,
        ``gravity``, ``slip``).
    :param kind: ``"translational"``, ``"rotational"`` or ``"slip"`` (rolling tyre).
    :param body1: first body.
    :param p1: point on ``body1`` (m, vehicle axes); ignored for rotational elements.
    :param body2: second body, or ``None`` for the road/ground.
    :param p2: point on ``body2`` (m).
    :param n: unit vector of the element (translation direction or rotation axis).
    :param k: rate (N/m, N m/rad); for ``slip``: cornering stiffness (N/rad).
    :param c: damping rate (N s/m, N m s/rad).
    :param road: index into :data:`WHEEL_PATHS` of the road under the ground end, or ``None``.
    :param steered: ``slip`` elements only: the tyre is steered by ``delta_f``.
    :param torque: rotational body-to-body elements only: index of the active torque input.
    """

    name: str
    group: str
    kind: str
    body1: str
    p1: Vec
    body2: str | None
    p2: Vec
    n: Vec
    k: float = 0.0
    c: float = 0.0
    road: int | None = None
    steered: bool = False
    torque: int | None = None

    def g(self, bodies_: dict[str, Body]) -> NDArray[np.float64]:
        """The 14-row ``g`` of the element: its deflection per unit ``q``."""
        n = np.asarray(self.n, float)
        b1 = bodies_[self.body1]
        if self.kind == "rotational":
            G1 = b1.R
            G2 = bodies_[self.body2].R if self.body2 is not None else 0.0
        else:
            G1 = b1.G(self.p1)
            G2 = bodies_[self.body2].G(self.p2) if self.body2 is not None else 0.0
        return n @ (G1 - G2)


def bodies(p: TandemTruckParams) -> dict[str, Body]:
    """The four bodies: ``"sprung"`` and ``"axle1"``..``"axle3"``.

    :param p: truck parameters.
    """
    out = {
        "sprung": Body(
            "sprung",
            (-p.x_cg, 0.0, p.h_cg),
            p.m_s,
            (p.I_xx, p.I_yy, p.I_zz),
            (None, "y_s", "z_s"),
            ("phi", "theta", "psi"),
        )
    }
    for i in AXLES:
        out[f"axle{i}"] = Body(
            f"axle{i}",
            (-p.axle_x(i), 0.0, p.r_tyre),
            p.unsprung_mass(i),
            (float(getattr(p, f"I_r{i}")), 0.0, 0.0),
            (None, f"y_{i}", f"z_{i}"),
            (f"phi_{i}", None, None),
        )
    return out


def elements(
    p: TandemTruckParams,
    form: str = "standing",
    *,
    tyres: bool = True,
    gravity: bool = True,
) -> list[Element]:
    """The element list of the truck (docs/ride.md s.2).

    :param p: truck parameters.
    :param form: tyre form, ``"standing"`` (lateral tyre springs) or ``"rolling"`` (slip).
    :param tyres: include the tyres (vertical and lateral); ``False`` for the free-free check.
    :param gravity: include the gravity pendulum term on body roll.
    :raises ValueError: on an unknown form.
    """
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    els: list[Element] = []
    r = p.r_tyre
    for i in AXLES:
        x = -p.axle_x(i)
        ax = f"axle{i}"
        front = i == 1
        s = p.s_f if front else p.s_r
        ks, cs = (p.k_s_f, p.c_s_f) if front else (p.k_s_r, p.c_s_r)
        kA = p.k_A_f if front else p.k_A_r
        h_rc = p.h_rc_f if front else p.h_rc_r
        for side, sgn in (("L", 1.0), ("R", -1.0)):
            pt = (x, sgn * s, r)
            els.append(
                Element(
                    f"spring {i}{side}", "spring", "translational", "sprung", pt, ax, pt, _Z, k=ks
                )
            )
            els.append(
                Element(
                    f"damper {i}{side}", "damper", "translational", "sprung", pt, ax, pt, _Z, c=cs
                )
            )
        if tyres:
            for j, (yt, side_sgn) in enumerate(p.tyre_offsets(i)):
                contact = (x, yt, 0.0)
                path = 2 * (i - 1) + (0 if side_sgn > 0 else 1)
                els.append(
                    Element(
                        f"tyre {i}.{j} vertical",
                        "tyre",
                        "translational",
                        ax,
                        contact,
                        None,
                        contact,
                        _Z,
                        k=p.k_t,
                        c=p.c_t,
                        road=path,
                    )
                )
                if form == "standing":
                    els.append(
                        Element(
                            f"tyre {i}.{j} lateral",
                            "tyre_lateral",
                            "translational",
                            ax,
                            contact,
                            None,
                            contact,
                            _Y,
                            k=p.k_ty,
                            c=p.c_ty,
                        )
                    )
                else:
                    els.append(
                        Element(
                            f"tyre {i}.{j} slip",
                            "slip",
                            "slip",
                            ax,
                            contact,
                            None,
                            contact,
                            _Y,
                            k=p.cornering_stiffness(i),
                            steered=front,
                        )
                    )
        rc = (x, 0.0, h_rc)
        els.append(
            Element(
                f"link {i}",
                "link",
                "translational",
                "sprung",
                rc,
                ax,
                rc,
                _Y,
                k=p.k_link,
                c=p.c_link,
            )
        )
        els.append(
            Element(f"bar {i}", "bar", "rotational", "sprung", rc, ax, rc, _X, k=kA, torque=i - 1)
        )
        if gravity:
            # static sprung load through the roll centre: K_phiphi -= W_s,i (h_cg - h_rc,i)
            k_g = -p.sprung_share(i) * p.g * (p.h_cg - h_rc)
            els.append(
                Element(f"gravity {i}", "gravity", "rotational", "sprung", rc, None, rc, _X, k=k_g)
            )
    return els


@dataclass
class RideModel:
    """The assembled matrices of one tyre form (SI units).

    :param params: the truck.
    :param form: ``"standing"`` or ``"rolling"``.
    :param speed: forward speed ``U`` (m/s) of the rolling form; ``None`` for standing.
    """

    params: TandemTruckParams
    form: str
    speed: float | None
    M: NDArray[np.float64]
    C: NDArray[np.float64]
    K: NDArray[np.float64]
    Bk: NDArray[np.float64]
    Bc: NDArray[np.float64]
    B_delta: NDArray[np.float64]
    B_T: NDArray[np.float64]
    bodies: dict[str, Body]
    elements: list[Element] = field(repr=False)

    @property
    def n(self) -> int:
        """Number of DOFs (14)."""
        return len(DOFS)

    # ------------------------------------------------------------------ state space
    def state_matrices(self) -> dict[str, NDArray[np.float64]]:
        """First-order form with state ``x = [q, v]``, ``v = q' - M^-1 Bc w``.

        The change of variable absorbs the road-rate input ``Bc w'`` so that the state equation
        ``x' = A x + Bw w + Bd delta + BT T`` needs only ``w``.

        :returns: ``A`` (28x28), ``Bw`` (28x6), ``Bd`` (28x1), ``BT`` (28x3), and the pieces of
            the acceleration output ``q'' = Cacc x + Dacc_w w + Dacc_wdot w' + Dacc_d delta``.
        """
        n = self.n
        Mi = np.linalg.inv(self.M)
        MiBc = Mi @ self.Bc
        Z, I = np.zeros((n, n)), np.eye(n)
        A = np.block([[Z, I], [-Mi @ self.K, -Mi @ self.C]])
        Bw = np.vstack([MiBc, Mi @ (self.Bk - self.C @ MiBc)])
        Bd = np.vstack([np.zeros((n, 1)), Mi @ self.B_delta])
        BT = np.vstack([np.zeros((n, self.B_T.shape[1])), Mi @ self.B_T])
        return {
            "A": A,
            "Bw": Bw,
            "Bd": Bd,
            "BT": BT,
            "Cq": np.hstack([I, Z]),
            "Cv": np.hstack([Z, I]),
            "Dv_w": MiBc,
            "Cacc": np.hstack([-Mi @ self.K, -Mi @ self.C]),
            "Dacc_w": Mi @ (self.Bk - self.C @ MiBc),
            "Dacc_wdot": MiBc,
            "Dacc_d": Mi @ self.B_delta,
        }

    def seat_output(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Body-fixed accelerometer at the driver's seat, ``f = a + g tilt`` (m/s^2).

        Rows x, y, z: ``a_x - g theta``, ``a_y + g phi``, ``a_z``. Returns ``(Cy, Dy)`` with
        ``f = Cy x + Dy w``; the seat has no road-rate feedthrough (checked).
        """
        sm = self.state_matrices()
        S, tilt = self.seat_maps()
        if np.abs(S @ sm["Dacc_wdot"]).max() > 0:
            raise AssertionError("seat acceleration must not feed through the road rate")
        Cy = S @ sm["Cacc"] + tilt @ sm["Cq"]
        Dy = S @ sm["Dacc_w"]
        return Cy, Dy

    def seat_maps(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The driver's seat on the rigid body: ``(S, tilt)``, both 3 x 14 (rows x, y, z).

        ``S q''`` is the seat point's acceleration and ``tilt q`` the gravity components that a
        body-fixed accelerometer adds to it (``-g theta`` on x, ``+g phi`` on y), so the seat
        reads ``f = S q'' + tilt q`` (m/s^2).
        """
        p = self.params
        S = self.bodies["sprung"].G((-p.x_seat, p.y_seat, p.z_seat))
        Rb = self.bodies["sprung"].R
        tilt = p.g * np.vstack([-Rb[1], Rb[0], np.zeros(self.n)])
        return S, tilt

    def rigid_motion(self, translation: Vec, rotation: Vec) -> NDArray[np.float64]:
        """``q`` of a rigid motion of the whole vehicle about the sprung CG.

        :param translation: translation of the sprung CG (m).
        :param rotation: small rotation vector (rad).
        """
        q = np.zeros(self.n)
        O = np.asarray(self.bodies["sprung"].origin, float)
        th = np.asarray(rotation, float)
        for b in self.bodies.values():
            t = np.asarray(translation, float) + np.cross(th, np.asarray(b.origin, float) - O)
            for names, vals in ((b.translation, t), (b.rotation, th)):
                for dof, v in zip(names, vals, strict=True):
                    if dof is not None:
                        q[DOFS.index(dof)] = v
        return q

    # ------------------------------------------------------------------ frequency response
    def receptance(self, omega: NDArray[np.float64] | float) -> NDArray[np.complex128]:
        """``H(j w) = (K - w^2 M + j w C)^-1 (Bk + j w Bc)``: q per unit road amplitude.

        :param omega: angular frequencies (rad/s), positive.
        :returns: array (len(omega), 14, 6).
        """
        w = np.atleast_1d(np.asarray(omega, float))
        D = self.K[None] - (w**2)[:, None, None] * self.M[None] + 1j * w[:, None, None] * self.C
        return np.linalg.solve(D, self.Bk[None] + 1j * w[:, None, None] * self.Bc[None])

    def steer_receptance(self, omega: NDArray[np.float64] | float) -> NDArray[np.complex128]:
        """``q`` per unit front steer angle, (len(omega), 14); rolling form only.

        :param omega: angular frequencies (rad/s), positive.
        """
        w = np.atleast_1d(np.asarray(omega, float))
        D = self.K[None] - (w**2)[:, None, None] * self.M[None] + 1j * w[:, None, None] * self.C
        rhs = np.broadcast_to(self.B_delta.astype(complex), (len(w), self.n, 1))
        return np.linalg.solve(D, rhs)[:, :, 0]


def assemble(
    params: TandemTruckParams | None = None,
    form: str = "standing",
    speed: float | None = None,
    *,
    tyres: bool = True,
    gravity: bool = True,
) -> RideModel:
    """Assemble ``M, C, K, Bk, Bc, B_delta, B_T`` from the bodies and the element list.

    :param params: truck parameters (default: the reference truck of docs/ride.md s.4).
    :param form: ``"standing"`` or ``"rolling"``.
    :param speed: forward speed (m/s), required and positive for ``"rolling"``.
    :param tyres: include the tyres.
    :param gravity: include the gravity pendulum term.
    :raises ValueError: on an unknown form or a missing/non-positive speed.
    """
    p = params if params is not None else TandemTruckParams()
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    if form == "rolling":
        if speed is None or not np.isfinite(speed) or speed <= 0:
            raise ValueError(
                f"speed must be a positive finite value (m/s) for the rolling form, got {speed!r}"
            )
        speed = float(speed)
    else:
        speed = None
    bd = bodies(p)
    els = elements(p, form, tyres=tyres, gravity=gravity)
    n = len(DOFS)
    M = np.zeros((n, n))
    for b in bd.values():
        M += b.mass * b.T.T @ b.T + b.R.T @ np.diag(b.inertia) @ b.R
    K, C = np.zeros((n, n)), np.zeros((n, n))
    Bk, Bc = np.zeros((n, len(WHEEL_PATHS))), np.zeros((n, len(WHEEL_PATHS)))
    Bd, BT = np.zeros((n, 1)), np.zeros((n, len(AXLES)))
    e_psi = np.zeros(n)
    e_psi[DOFS.index("psi")] = 1.0
    for el in els:
        g = el.g(bd)
        if el.kind == "slip":
            assert speed is not None
            C += el.k / speed * np.outer(g, g)
            K -= el.k * np.outer(g, e_psi)
            if el.steered:
                Bd[:, 0] += el.k * g
            continue
        K += el.k * np.outer(g, g)
        C += el.c * np.outer(g, g)
        if el.road is not None:
            sel = np.zeros(len(WHEEL_PATHS))
            sel[el.road] = 1.0
            Bk += el.k * np.outer(g, sel)
            Bc += el.c * np.outer(g, sel)
        if el.torque is not None:
            # active torque T_i on the body about +x, reacted on axle i: generalized force g T
            BT[:, el.torque] += g
    return RideModel(p, form, speed, M, C, K, Bk, Bc, Bd, BT, bd, els)
