"""The one registry of baselines: every controller by name, for the evaluation, the residual
agents and the command lines.

:func:`make_baseline` builds ``"zero"``, ``"lqr"``, ``"lqr_ff"``, ``"lqg_ff"``, ``"mpc"``,
``"mpc_preview"`` or ``"lqr_preview"`` for a ``TruckRoll-v0`` env (:data:`BASELINES`), and
``"passive"``, ``"zero"``, ``"lqr"`` or ``"lqr_ff"`` for a ``TruckRollTandem-v0`` env
(:data:`TANDEM_BASELINES`, :func:`make_tandem_baseline`, with the design weights by keyword): the
env picks the table. This module imports each controller; no controller imports it. A new
controller is a module of :mod:`agents.controllers` and one entry in :data:`BASELINES` (or
:data:`TANDEM_BASELINES`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.controllers.lqg import LQGFeedforwardPolicy
from agents.controllers.lqr import LQRFeedforwardPolicy, LQRPolicy
from agents.controllers.lqr_preview import LQRPreviewPolicy
from agents.controllers.mpc import make_mpc
from agents.controllers.policy import BasePolicy, ZeroCurrentPolicy
from agents.controllers.tandem_lqr import (
    WEIGHT_FIELDS,
    TandemLQRFeedforwardPolicy,
    TandemLQRPolicy,
    tandem_config,
)

BASELINES: dict[str, Callable[[Any], BasePolicy]] = {
    "zero": ZeroCurrentPolicy,
    "lqr": LQRPolicy,
    "lqr_ff": LQRFeedforwardPolicy,
    "lqg_ff": LQGFeedforwardPolicy,  # the sensors observation: an env made with observation="sensors"
    "mpc": lambda env: make_mpc(env, preview=False),
    # the steering of the next steering_preview seconds, read from the observation: run it in
    # an env made with steering_preview (TruckRollPreview-v0)
    "mpc_preview": lambda env: make_mpc(env, preview=True),
    # the preview LQR reads the same previewed steering (an env made with steering_preview)
    "lqr_preview": LQRPreviewPolicy,
}
#: the baselines that read the steering preview: run them in an env made with steering_preview > 0
PREVIEW_BASELINES: tuple[str, ...] = ("mpc_preview", "lqr_preview")




class PassivePolicy(ZeroCurrentPolicy):
    """The tandem truck without actuators (``TruckRollTandem-v0`` made with ``actuated=False``:
    springs, dampers and anti-roll bars only; the env ignores the action, this sends zeros).

    :param env: a TruckRollTandem env made with ``actuated=False``.
    :raises ValueError: on an env with actuators (that would be closed valves, ``"zero"``).
    """

    name = "passive"

    def __init__(self, env: Any) -> None:
        if tandem_config(env).actuated:
            raise ValueError("passive: the env must be made with actuated=False (with actuators a "
                             "zero current is closed valves, baseline 'zero')")  # fmt: skip
        super().__init__(env)


class TandemZeroCurrentPolicy(ZeroCurrentPolicy):
    """Valves closed on ``TruckRollTandem-v0``: zero current on every actuator.

    :param env: a TruckRollTandem env with actuators.
    :raises ValueError: on an env without actuators (that is ``"passive"``).
    """

    def __init__(self, env: Any) -> None:
        if not tandem_config(env).actuated:
            raise ValueError("zero: the env must have actuators (actuated=True); without them it "
                             "is baseline 'passive'")  # fmt: skip
        super().__init__(env)


#: the baselines of TruckRollTandem-v0; the linear ones take the design weights by keyword
#: (``load_transfer``, ``comfort``, ``suspension``, ``current``: :mod:`agents.controllers.tandem_lqr`)
TANDEM_BASELINES: dict[str, Callable[..., BasePolicy]] = {
    "passive": PassivePolicy,  # in an env made with actuated=False (TANDEM_ENV_KWARGS)
    "zero": TandemZeroCurrentPolicy,
    "lqr": TandemLQRPolicy,
    "lqr_ff": TandemLQRFeedforwardPolicy,
}
#: the env arguments a tandem baseline needs beyond the env's defaults
TANDEM_ENV_KWARGS: dict[str, dict[str, Any]] = {"passive": {"actuated": False}}
#: the tandem baselines with design weights
TANDEM_LINEAR_BASELINES: tuple[str, ...] = ("lqr", "lqr_ff")


def is_tandem(env: Any) -> bool:
    """Whether ``env`` is a TruckRollTandem env (single, wrapped or batched)."""
    try:
        tandem_config(env)
    except ValueError:
        return False
    return True


def make_tandem_baseline(name: str, env: Any, **weights: float | None) -> BasePolicy:
    """The tandem baseline ``name`` for a ``TruckRollTandem-v0`` env.

    :param name: ``"passive"`` (an env made with ``actuated=False``), ``"zero"``, ``"lqr"`` or
        ``"lqr_ff"``.
    :param env: the env it will act in.
    :param weights: for ``"lqr"``, ``"lqr_ff"``: ``load_transfer`` (-), ``comfort`` (s^4/m^2),
        ``suspension`` (-), ``current`` (-), replacing the design's defaults.
    :raises ValueError: on an unknown name (listing the valid ones), weights for a baseline
        without any, or a bad weight (named).
    """
    if name not in TANDEM_BASELINES:
        raise ValueError(f"unknown tandem baseline {name!r}; valid tandem baselines: "
                         f"{', '.join(TANDEM_BASELINES)}")  # fmt: skip
    unknown = sorted(set(weights) - set(WEIGHT_FIELDS))
    if unknown:
        raise ValueError(f"unknown weight {', '.join(map(repr, unknown))}; valid: "
                         f"{', '.join(WEIGHT_FIELDS)}")  # fmt: skip
    given = {k: v for k, v in weights.items() if v is not None}
    if given and name not in TANDEM_LINEAR_BASELINES:
        raise ValueError(f"baseline {name!r} has no design weights, got {', '.join(given)}")
    return TANDEM_BASELINES[name](env, **given)


def make_baseline(name: str, env: Any) -> BasePolicy:
    """The baseline policy ``name`` for ``env``, with its default settings.

    :param name: ``"zero"``, ``"lqr"``, ``"lqr_ff"``, ``"lqg_ff"``, ``"mpc"``, ``"mpc_preview"`` or
        ``"lqr_preview"`` (the last two need an env made with ``steering_preview > 0``); for a
        ``TruckRollTandem-v0`` env one of :data:`TANDEM_BASELINES`.
    :param env: the env it will act in.
    :raises ValueError: on an unknown name, listing the valid ones.
    """
    if is_tandem(env):
        return make_tandem_baseline(name, env)
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; valid baselines: {', '.join(BASELINES)}")
    return BASELINES[name](env)
