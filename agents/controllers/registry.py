"""The one registry of baselines: every controller by name, for the evaluation, the residual
agents and the command lines.

:func:`make_baseline` builds ``"zero"``, ``"lqr"``, ``"lqr_ff"``, ``"lqg_ff"``, ``"mpc"``,
``"mpc_preview"`` or ``"lqr_preview"`` for an env. This module imports each controller; no
controller imports it. A new controller is a module of :mod:`agents.controllers` and one entry in
:data:`BASELINES`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.controllers.lqg import LQGFeedforwardPolicy
from agents.controllers.lqr import LQRFeedforwardPolicy, LQRPolicy
from agents.controllers.lqr_preview import LQRPreviewPolicy
from agents.controllers.mpc import make_mpc
from agents.controllers.policy import BasePolicy, ZeroCurrentPolicy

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


def make_baseline(name: str, env: Any) -> BasePolicy:
    """The baseline policy ``name`` for ``env``, with its default settings.

    :param name: ``"zero"``, ``"lqr"``, ``"lqr_ff"``, ``"lqg_ff"``, ``"mpc"``, ``"mpc_preview"`` or
        ``"lqr_preview"`` (the last two need an env made with ``steering_preview > 0``).
    :param env: the env it will act in.
    :raises ValueError: on an unknown name, listing the valid ones.
    """
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; valid baselines: {', '.join(BASELINES)}")
    return BASELINES[name](env)
