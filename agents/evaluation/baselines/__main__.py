"""``python -m agents.evaluation.baselines VERB ...``: the baselines' sweeps and measurements.

Verbs: ``lqr`` (``lqr sweep``: the LQR weight sweep), ``lqr_preview``, ``lqg``, ``mpc``,
``bound`` (the clairvoyant bound on the suite's cases); each takes its module's own flags (``python -m agents.evaluation.baselines lqg --help``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: python-control's lqr is steadier

import sys  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402

from agents.evaluation.baselines import bound, lqg, lqr, lqr_preview, mpc  # noqa: E402

#: each verb's command
VERBS: dict[str, Callable[[Sequence[str] | None], int]] = {
    "lqr": lqr.main, "lqr_preview": lqr_preview.main, "lqg": lqg.main, "mpc": mpc.main,
    "bound": bound.main,
}  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """Run the verb's ``main`` with the remaining arguments; exit status 2 on a missing or
    unknown verb."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in VERBS:
        got = repr(argv[0]) if argv else "none"
        print(f"usage: python -m agents.evaluation.baselines {{{','.join(VERBS)}}} ...\n"
              f"error: unknown verb {got}; valid: {', '.join(VERBS)}", file=sys.stderr)  # fmt: skip
        return 2
    return int(VERBS[argv[0]](argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
