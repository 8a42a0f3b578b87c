"""The few array operations the one step needs beyond what numpy and torch spell alike."""

from __future__ import annotations

from typing import Any

import numpy as np


def to_numpy(a: Any) -> np.ndarray:
    """``a`` as a numpy array (a torch tensor detached and copied to the CPU)."""
    return a.detach().cpu().numpy() if hasattr(a, "detach") else np.asarray(a)


def as_array(xp: Any, a: np.ndarray, like: Any) -> Any:
    """``a`` as an array of ``xp``: for torch on ``like``'s device, floats in ``like``'s dtype."""
    if xp is np:
        return a
    if not a.flags.writeable:  # the step tables are read-only; torch would share them writable
        a = a.copy()
    if a.dtype.kind == "f":
        return xp.as_tensor(a, device=like.device, dtype=like.dtype)
    return xp.as_tensor(a, device=like.device)


def scatter_rows(xp: Any, base: Any, rows: Any, values: Any) -> Any:
    """``base`` with its rows ``rows`` replaced by ``values``: a new array, so that a gradient
    flows through both (torch's ``index_copy``; numpy copies)."""
    if xp is np:
        out = base.copy()
        out[rows] = values
        return out
    return base.index_copy(0, rows, values.to(base.dtype))
