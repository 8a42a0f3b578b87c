"""The exact bound with the env's relief clip, as a mixed-integer program (short cases only).

:func:`relief_clip_bound` allows sequences that open the relief valves, modelling the clip
exactly; it shows whether :func:`agents.bounds.clairvoyant.clairvoyant_bound` (relief valves shut)
is a lower bound of the env (it is not: see ``docs/oracle.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse as sp

from agents.bounds.clairvoyant import check_inputs, simulate_actions, steering_sequence
from agents.bounds.lp import N_STATES, PRESSURES, RELIEF_MARGIN, check_positive, scaled_plant
from truckroll_env import simulation as sim


@dataclass(frozen=True, eq=False)
class ClipResult:
    """The optimum over sequences that may open the relief valves (:func:`relief_clip_bound`).

    :param peak: peak |R| of the best sequence found, replayed on the env's plant (-).
    :param dual_bound: HiGHS's proven lower bound of that optimum (-).
    :param actions: the sequence, normalised env actions ``(steps, 4)``.
    :param relief_steps: steps on which its replay opens a relief valve.
    :param status: ``milp`` status (0 optimal, 1 time limit); ``message``; ``solve_time`` (s).
    """

    peak: float
    dual_bound: float
    actions: np.ndarray
    relief_steps: int
    status: int
    message: str
    solve_time: float


def relief_clip_bound(
    episode: sim.Episode, config: sim.EnvConfig, steps: int, time_limit: float = 60.0
) -> ClipResult:
    """The exact bound on the env's plant *with* its relief clip, as a mixed-integer program.

    The clip ``dP_{k+1} = clip(v_k, -P_s, P_s)`` (``v_k`` the linear pressure) is modelled exactly
    with two binaries per axle and step (big-M, ``|v| <= 4 P_s``), so sequences that open the
    relief valves are allowed. Exponential in ``steps``: use short, coarse cases (dt = 0.1 s,
    30-40 steps solve in 10-40 s). It shows whether :func:`clairvoyant_bound` is a lower bound of
    the env (it is not: see ``docs/oracle.md``).

    :param episode: the episode; ``config``: its env configuration; ``steps``: horizon (steps).
    :param time_limit: HiGHS time limit (s); on reaching it the best sequence so far is returned.
    """
    steps = check_inputs(episode, config, steps)
    time_limit = check_positive("time_limit", time_limit)
    veh = episode.plant.model.vehicle
    # the travel limit with the bound's margin: the sequence never touches the bump stop
    smax = veh.susp_roll_max * (1.0 - RELIEF_MARGIN)
    plant = scaled_plant(episode.plant.model, config)
    As, Bs, ws, Cs = plant.As, plant.Bs, plant.ws, plant.Cs
    delta = steering_sequence(episode, steps)
    N, n = steps, N_STATES
    nx = N * n
    ix, ia = 1, 1 + nx
    iv, ih = ia + 2 * N, ia + 4 * N
    il = ih + 2 * N
    n_var = il + 2 * N  # z | xs | a | v (pre-clip dP) | b_hi | b_lo
    eq: list[tuple[int, int, float]] = []
    b_eq = np.zeros(nx)
    for k in range(N):
        for i in range(n):
            r = k * n + i
            b_eq[r] = ws[i] * delta[k]
            eq.append((r, iv + 2 * k + PRESSURES.index(i), 1.0) if i in PRESSURES else (r, ix + r, 1.0))
            if k > 0:
                eq += [(r, ix + (k - 1) * n + j, -As[i, j]) for j in range(n)]
            eq += [(r, ia + 2 * k + j, -Bs[i, j]) for j in range(2)]
    ub: list[float] = []
    ineq: list[tuple[int, int, float]] = []

    def add(terms: list[tuple[int, float]], bound: float) -> None:
        ineq.extend((len(ub), c, v) for c, v in terms)
        ub.append(bound)

    big = 6.0
    for k in range(N):
        x = ix + k * n
        for sign in (1.0, -1.0):
            for o in range(2):
                add([(0, -1.0)] + [(x + j, sign * Cs[o, j]) for j in range(n)], 0.0)
                add([(x + j, sign * Cs[2 + o, j]) for j in range(n)], smax)
        for axle in range(2):
            y, v = x + PRESSURES[axle], iv + 2 * k + axle
            h, lo = ih + 2 * k + axle, il + 2 * k + axle
            add([(y, 1), (v, -1), (h, -big), (lo, -big)], 0)  # no relief: y = v
            add([(v, 1), (y, -1), (h, -big), (lo, -big)], 0)
            add([(y, -1), (h, big)], big - 1)  # b_hi: y = P_s and v >= P_s
            add([(v, -1), (h, big)], big - 1)
            add([(y, 1), (lo, big)], big - 1)  # b_lo: y = -P_s and v <= -P_s
            add([(v, 1), (lo, big)], big - 1)
            add([(h, 1), (lo, 1)], 1)

    def matrix(entries: list[tuple[int, int, float]], n_rows: int) -> sp.csr_matrix:
        r, c, v = zip(*entries, strict=True)
        return sp.csr_matrix((v, (r, c)), shape=(n_rows, n_var))

    lower, upper = np.full(n_var, -np.inf), np.full(n_var, np.inf)
    lower[0] = 0.0
    for j in PRESSURES:
        lower[ix + j : ix + nx : n], upper[ix + j : ix + nx : n] = -1.0, 1.0
    lower[ia:iv], upper[ia:iv] = -1.0, 1.0
    lower[iv:ih], upper[iv:ih] = -4.0, 4.0
    lower[ih:], upper[ih:] = 0.0, 1.0
    cost = np.zeros(n_var)
    cost[0] = 1.0
    integrality = np.zeros(n_var)
    integrality[ih:] = 1
    t0 = time.perf_counter()
    res = scipy.optimize.milp(
        cost,
        constraints=[
            scipy.optimize.LinearConstraint(matrix(eq, nx), b_eq, b_eq),
            scipy.optimize.LinearConstraint(matrix(ineq, len(ub)), -np.inf, np.array(ub)),
        ],
        bounds=scipy.optimize.Bounds(lower, upper),
        integrality=integrality,
        options={"time_limit": time_limit},
    )
    solve_time = time.perf_counter() - t0
    if res.x is None:
        raise RuntimeError(f"HiGHS found no sequence (status {res.status}: {res.message})")
    a = np.clip(res.x[ia:iv].reshape(N, 2), -1.0, 1.0)
    actions = np.column_stack([-a[:, 0], a[:, 0], -a[:, 1], a[:, 1]])
    run = simulate_actions(episode, config, actions, steps)
    return ClipResult(
        peak=run.peak,
        dual_bound=float(getattr(res, "mip_dual_bound", np.nan)),
        actions=actions,
        relief_steps=int(run.relief.sum()),
        status=int(res.status),
        message=str(res.message),
        solve_time=solve_time,
    )


