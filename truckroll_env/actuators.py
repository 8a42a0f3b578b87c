"""Actuator models of the assembly: each adds its states, inputs and outputs to the truck.

:class:`truckroll_env.model.TruckModel` assembles the yaw-roll truck and hands its equations to
an actuator model, which appends its own states and writes its coupling into them. A new actuator
model (another valve, an electric actuator) is one new class with the same three members:
``state_names``, ``input_names`` and :meth:`assemble`, plus :meth:`output_rows`.

:class:`ESVHActuators` is the electro-hydraulic servo-valve actuator of the seed paper, four of
them, two per axle, between body and axle (``docs/model.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from truckroll_env.params import ActuatorParams

#: Actuator positions: front-left, front-right, rear-left, rear-right.
ACTUATORS: tuple[str, ...] = ("fl", "fr", "rl", "rr")
#: sigma_j: +1 for the left actuators, -1 for the right ones.
ACTUATOR_SIGN: dict[str, int] = {"fl": 1, "fr": -1, "rl": 1, "rr": -1}

#: the rows of the vehicle equations an actuator writes into (0-based, see ``model._assemble``)
SPRUNG_ROLL_ROW = 2
AXLE_ROW = {"f": 3, "r": 4}


class ESVHActuators:
    """Four ESVH actuators: per actuator the pressure difference ``dP`` (Pa) and spool travel
    ``Xv`` (m), driven by the valve current ``i`` (A).

    Pressure: ``c dP' + sigma a phi_u' = -(K_p + C_tp) dP + K_x Xv + sigma a phi'``; spool:
    ``tau Xv' = -Xv + K_v i``; the actuator pair of an axle puts the moment
    ``M = a (dP_right - dP_left)`` between body and axle, ``a = l_act A_p``.

    :param params: the actuator parameters (all four alike).
    """

    state_names: tuple[str, ...] = tuple(name for j in ACTUATORS for name in (f"dP_{j}", f"Xv_{j}"))
    input_names: tuple[str, ...] = tuple(f"i_{j}" for j in ACTUATORS)

    def __init__(self, params: ActuatorParams) -> None:
        if not isinstance(params, ActuatorParams):
            raise ValueError(f"actuator must be an ActuatorParams, got {type(params).__name__}")
        self.params = params

    def assemble(
        self,
        E: np.ndarray,
        A0: np.ndarray,
        B02: np.ndarray,
        state_index: dict[str, int],
        s_a: int,
    ) -> None:
        """Write the actuator equations and their coupling into ``E, A0, B02`` in place.

        :param E: the full descriptor matrix, vehicle rows first.
        :param A0: the full state matrix.
        :param B02: the input matrix, one column per entry of :attr:`input_names`.
        :param state_index: index of every state name in the full state vector.
        :param s_a: the sign of the actuator moment on the axle (the model variant's ``s_a``).
        """
        act = self.params
        a = act.l_act * act.A_p
        body_rate = state_index["phi_dot"]
        for k, j in enumerate(ACTUATORS):
            p, xv = state_index[f"dP_{j}"], state_index[f"Xv_{j}"]
            sigma = ACTUATOR_SIGN[j]
            axle = j[0]
            # body-axle moment M = a (dP_right - dP_left): -sigma a per actuator
            A0[SPRUNG_ROLL_ROW, p] = -sigma * a
            A0[AXLE_ROW[axle], p] = -s_a * sigma * a
            E[p, p] = act.compliance
            E[p, state_index[f"phi_u{axle}"]] = sigma * a
            A0[p, body_rate] = sigma * a
            A0[p, p], A0[p, xv] = -act.leakage, act.K_x
            E[xv, xv] = 1.0
            A0[xv, xv] = -1.0 / act.tau
            B02[xv, k] = act.K_v / act.tau

    def output_rows(
        self, row: Callable[..., Any], n_inputs: int
    ) -> dict[str, tuple[np.ndarray, float, np.ndarray]]:
        """The actuator's named outputs: axle moments ``M_f, M_r`` (N m), forces ``F_j`` (N),
        load flows ``QL_j`` (m^3/s) and the currents ``i_j`` (A)."""
        act = self.params
        a = act.l_act * act.A_p
        out = {
            "M_f": row({"dP_fl": -a, "dP_fr": a}),
            "M_r": row({"dP_rl": -a, "dP_rr": a}),
        }
        for k, j in enumerate(ACTUATORS):
            out[f"F_{j}"] = row({f"dP_{j}": act.A_p})
            out[f"QL_{j}"] = row({f"Xv_{j}": act.K_x, f"dP_{j}": -act.K_p})
            out[f"i_{j}"] = row({}, d2=np.eye(n_inputs)[k])
        return out


# ---- the valve's flow law ------------------------------------------------------------------------

#: the servo-valve flow laws: ``"linear"``, the seed paper's linearisation at the null (the default,
#: exact where ``|dP| << P_s``), and ``"orifice"``, the critical-centre valve's orifice law it
#: linearises (Merritt, "Hydraulic Control Systems", 1967, ch. 5)
VALVE_FLOWS: tuple[str, ...] = ("linear", "orifice")

#: the orifice law's square-root argument is kept at least this (-): its slope is infinite at zero
#: (the load pressure at the supply pressure), which a gradient through the step cannot carry
ORIFICE_FLOOR = 1e-12


def check_valve_flow(valve_flow: Any) -> str:
    """A name of :data:`VALVE_FLOWS`, else a ``ValueError`` naming the value."""
    if valve_flow not in VALVE_FLOWS:
        raise ValueError(f"unknown valve_flow {valve_flow!r}; valid: {', '.join(VALVE_FLOWS)}")
    return str(valve_flow)


def orifice_flow_excess(xp: Any, spool: Any, pressure: Any, params: ActuatorParams) -> Any:
    """The orifice law's load flow minus the linear law's, per actuator (m^3/s).

    The orifice law of a critical-centre servo-valve (Merritt 1967) is
    ``Q_L = K_x Xv sqrt(1 - sign(Xv) dP / P_s) - K_p dP``: a spool opened towards a chamber
    whose load pressure nears the supply pressure passes less and less flow (none at
    ``dP = P_s``), one opened against it more (up to ``sqrt 2`` times). Its linearisation at the
    null (``Xv = dP = 0``) is the linear law ``K_x Xv - K_p dP``, with the same null gains; this
    function returns the difference, ``K_x Xv (sqrt(1 - sign(Xv) dP / P_s) - 1)``, which the
    pressure equation takes as an extra inflow.

    :param xp: the array namespace (``numpy`` or ``torch``): the law is written once for both.
    :param spool: spool travels ``Xv`` (m), any shape.
    :param pressure: load pressures ``dP`` (Pa), the same shape.
    :param params: the actuator parameters (``K_x``, ``P_s``).
    """
    argument = 1.0 - xp.sign(spool) * pressure / params.P_s
    factor = xp.sqrt(xp.where(argument > ORIFICE_FLOOR, argument, ORIFICE_FLOOR + 0.0 * argument))
    return params.K_x * spool * (factor - 1.0)

# ---- the law of one actuator, for plants other than the two-axle truck -------------------------


class ESVHLaw:
    """The linear law of one ESVH actuator in explicit first-order form (SI units).

    With ``e`` the actuator's extension (m, positive when body and axle move apart) and ``i`` its
    valve current (A)::

        dP' = (-leakage dP + K_x Xv + area e') / compliance
        Xv' = -spool_rate Xv + spool_gain i
        force along e = tension_sign * area * dP     (the actuator pulls when dP > 0)
        F = force_gain dP,   Q_L = flow_spool Xv + flow_pressure dP

    The coefficients are not typed here: :func:`esvh_law` reads them from
    :meth:`ESVHActuators.assemble` and :meth:`ESVHActuators.output_rows`, the two-axle model's
    statement of the law (``docs/model.md`` s.2), so every plant built on it shares one statement.

    :param params: the actuator parameters the coefficients were read for.
    :param coefficients: name -> value, the fields listed above.
    """

    FIELDS: tuple[str, ...] = (
        "compliance", "leakage", "K_x", "area", "tension_sign", "spool_rate", "spool_gain",
        "force_gain", "flow_spool", "flow_pressure",
    )  # fmt: skip

    def __init__(self, params: ActuatorParams, coefficients: dict[str, float]) -> None:
        missing = sorted(set(self.FIELDS) - set(coefficients))
        if missing:
            raise ValueError(f"ESVHLaw needs {', '.join(missing)}")
        self.params = params
        for name in self.FIELDS:
            value = float(coefficients[name])
            if not np.isfinite(value):
                raise ValueError(f"ESVHLaw.{name} must be finite, got {value!r}")
            setattr(self, name, value)

    def as_dict(self) -> dict[str, float]:
        """The coefficients by name (SI units)."""
        return {name: getattr(self, name) for name in self.FIELDS}

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v:.6g}" for k, v in self.as_dict().items())
        return f"ESVHLaw({body})"


def esvh_law(params: ActuatorParams) -> ESVHLaw:
    """The law of one ESVH actuator with ``params``, read from the two-axle assembly.

    :meth:`ESVHActuators.assemble` is applied to an empty descriptor system that holds only the
    states it writes (the body and axle roll rows are placeholders), and the coefficients of the
    front-left actuator are read off: ``E[dP, dP]`` is the compliance, ``-A0[dP, dP]`` the
    leakage, ``A0[dP, Xv]`` the flow gain; the coupling to the body roll rate, divided by the
    actuator's lever ``sigma l_act`` (its extension per unit of ``phi - phi_u``), is the area;
    the spool row gives the spool's rate and gain. The force and load-flow outputs come from
    :meth:`ESVHActuators.output_rows`. The reaction on the axle is checked to be the action's.

    :param params: the actuator parameters.
    :raises ValueError: if ``params`` is not an :class:`ActuatorParams`.
    """
    model = ESVHActuators(params)
    reserved = {SPRUNG_ROLL_ROW, *AXLE_ROW.values()}
    names = ("phi_dot", "phi_uf", "phi_ur", *ESVHActuators.state_names)
    n = len(reserved) + len(names)
    free = [k for k in range(n) if k not in reserved]
    index = dict(zip(names, free, strict=True))
    E, A0 = np.zeros((n, n)), np.zeros((n, n))
    B02 = np.zeros((n, len(ESVHActuators.input_names)))
    model.assemble(E, A0, B02, index, -1)  # the consistent variant's reaction sign
    j = ACTUATORS[0]
    p, xv, axle = index[f"dP_{j}"], index[f"Xv_{j}"], j[0]
    lever = ACTUATOR_SIGN[j] * params.l_act  # extension per unit of (phi - phi_u)
    area = A0[p, index["phi_dot"]] / lever
    body_force = A0[SPRUNG_ROLL_ROW, p] / lever  # force along the extension per unit dP
    if not (
        np.isclose(E[p, index[f"phi_u{axle}"]] / lever, area, rtol=1e-12)
        and np.isclose(A0[AXLE_ROW[axle], p] / -lever, body_force, rtol=1e-12)
    ):
        raise AssertionError("the two-axle actuator rows are not one extension law")
    recorded = model.output_rows(lambda coeffs, d1=0.0, d2=None: coeffs, B02.shape[1])
    flow = recorded[f"QL_{j}"]
    return ESVHLaw(
        params,
        {
            "compliance": E[p, p],
            "leakage": -A0[p, p],
            "K_x": A0[p, xv],
            "area": area,
            "tension_sign": np.sign(body_force),
            "spool_rate": -A0[xv, xv] / E[xv, xv],
            "spool_gain": B02[xv, 0] / E[xv, xv],
            "force_gain": recorded[f"F_{j}"][f"dP_{j}"],
            "flow_spool": flow.get(f"Xv_{j}", 0.0),
            "flow_pressure": flow.get(f"dP_{j}", 0.0),
        },
    )
