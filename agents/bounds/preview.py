"""The causal and preview bounds: the least mean peak any policy with ``T`` seconds of preview reaches.

For a set of ``S`` steering scenarios at one speed (:mod:`agents.bounds.scenarios`),
:func:`preview_bound` solves one linear program over all of them: minimise the mean over the
scenarios of each scenario's peak ``max_k max(|R_f,k|, |R_r,k|)``, on the env's antisymmetric
10-state plant from ``x_0 = 0``, within the env's current, relief and travel limits (as
:func:`agents.bounds.clairvoyant.clairvoyant_bound`, on the same LP builder,
:mod:`agents.bounds.lp`), subject to non-anticipativity: the currents of two scenarios are equal
at step ``k`` whenever what a policy has seen by then is equal, that is their steering agrees on
steps ``[0, k + P]`` (``P = T / dt`` steps of preview) and, because the env's ``"state"``
observation also holds the steering rate, their steering rates agree on ``[0, k]``. ``T = 0`` is
the causal bound, ``T = inf`` the mean of the per-scenario clairvoyant bounds. It is a lower
bound, on that scenario set, for every policy that sees no more than that.

It is built as a scenario tree: at step ``k`` one node per group of scenarios with equal observed
prefix holds the current ``u_k``, the state ``x_{k+1}`` (equal within a group: it depends only on
past steering and currents) and the running peak ``m_{k+1} >= max(m_k, |R(x_{k+1})|)``; the
objective is the scenario-weighted sum of the last nodes' running peaks. See ``docs/oracle.md``.

Every node's step keeps the pressures below ``P_s`` at its end and at the env's interior sub-step
instants (:func:`agents.bounds.lp.step_rows`), so each scenario's optimum replays in the env with
the relief valves shut; ``relax_relief=True`` is the floor for every policy, relief valves open
or shut (:func:`agents.bounds.lp.force_source_rows`).

Run ``python -m agents.bounds preview --set tree --branches 8 --preview-s 0 1 inf --form strict
--out DIR`` (a tree of 8 futures of one first turn and their mirror images: the causal track's
reference, docs/oracle.md), or ``--scenarios 8 --seed 10000`` for 16 drawn scenarios.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from agents.bounds.lp import (
    FORCE_SUBSTEPS,
    PRESSURES,
    TIE_BREAK,
    LPStats,
    block_bounds,
    block_columns,
    block_cuts,
    block_equalities,
    check_options,
    force_source_plant,
    force_source_rows,
    output_rows,
    scaled_plant,
    solve,
    step_rows,
)
from agents.bounds.scenarios import EQUAL_TOL, ScenarioSet
from truckroll_env import simulation as sim
from truckroll_env.units import KMH

#: The preview lengths of the value-of-preview table (s).
DEFAULT_PREVIEWS_S = (0.0, 0.5, 1.0, 2.0, math.inf)


# ----------------------------------------------------------------------------- the tree


def _refine(labels: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """Split each group of ``labels`` by the values of ``columns`` ``(S, m)``; contiguous ids."""
    for c in columns.T:
        order = np.lexsort((c, labels))
        ls, cs = labels[order], c[order]
        new_group = np.concatenate([[True], (ls[1:] != ls[:-1]) | (np.diff(cs) > EQUAL_TOL)])
        labels = np.empty_like(labels)
        labels[order] = np.cumsum(new_group) - 1
    return labels


@dataclass(frozen=True, eq=False)
class ScenarioTree:
    """Non-anticipativity groups: ``node_of[s, k]`` is the node of scenario ``s`` at step ``k``.

    :param node_of: ``(S, N)`` global node index (nodes of step ``k`` are
        ``offsets[k] .. offsets[k+1]-1``).
    :param offsets: ``(N + 1,)`` first node of each step.
    :param parent: ``(M,)`` the node of step ``k - 1`` each node descends from (-1 at step 0).
    :param unseen: ``(M,)`` True where every value observed so far is zero (no steering yet).
    """

    node_of: np.ndarray
    offsets: np.ndarray
    parent: np.ndarray
    unseen: np.ndarray

    @property
    def n_nodes(self) -> int:
        """Number of nodes ``M``."""
        return int(self.offsets[-1])


def build_tree(
    steering: np.ndarray, preview_steps: int | None, steering_rate: np.ndarray | None = None
) -> ScenarioTree:
    """The scenario tree of ``(S, N)`` steering with ``preview_steps`` of preview (None: all).

    At step ``k`` a policy has seen the steering of steps ``0 .. min(k + P, N - 1)`` and, if
    ``steering_rate`` is given, the rates of steps ``0 .. k``; scenarios that agree on all of it
    (to :data:`EQUAL_TOL`) share a node. Steering past the horizon is left out: scenarios that
    agree on the whole horizon have the same cost, so splitting them cannot lower the bound.
    """
    S, N = steering.shape
    P = N if preview_steps is None else int(preview_steps)
    labels = np.zeros(S, dtype=np.int64)
    seen = np.zeros(S, dtype=bool)
    node_of = np.zeros((S, N), dtype=np.int64)
    offsets = np.zeros(N + 1, dtype=np.int64)
    parents: list[np.ndarray] = []
    unseen: list[np.ndarray] = []
    end = -1  # last steering step already observed
    for k in range(N):
        new_end = min(k + P, N - 1)
        cols = [steering[:, end + 1 : new_end + 1]]
        if steering_rate is not None:
            cols.append(steering_rate[:, k : k + 1])
        block = np.hstack(cols)
        labels = _refine(labels, block)
        seen |= np.any(np.abs(block) > EQUAL_TOL, axis=1)
        end = new_end
        n_k = int(labels.max()) + 1
        offsets[k + 1] = offsets[k] + n_k
        node_of[:, k] = offsets[k] + labels
        first = np.zeros(n_k, dtype=np.int64)
        first[labels] = np.arange(S)  # any member of each group
        parents.append(np.full(n_k, -1) if k == 0 else node_of[first, k - 1])
        unseen.append(~seen[first])
    return ScenarioTree(node_of, offsets, np.concatenate(parents), np.concatenate(unseen))


# ----------------------------------------------------------------------------- the LP


@dataclass(frozen=True, eq=False)
class PreviewBoundResult(LPStats):
    """The optimum of :func:`preview_bound` (SI units).

    :param preview_s: the preview ``T`` (s; ``inf``: clairvoyant); ``preview_steps`` it in steps
        (None for ``inf``).
    :param mean_peak: the bound: the mean over the scenarios of ``peaks`` (-).
    :param peaks: ``(S,)`` each scenario's predicted ``max_k max(|R_f,k|, |R_r,k|)`` (-).
    :param actions: ``(S, N, 4)`` normalised env actions per scenario (equal where the tree says).
    :param R: ``(S, N + 1, 2)`` predicted ``R_f, R_r``; ``susp_roll`` the same for ``phi - phi_u``
        (rad); ``pressures`` ``(S, N + 1, 2)`` the reduced ``dP_f, dP_r`` (Pa).
    :param relax_relief: whether this is the relaxed-relief form (force sources; its actions are
        zeros and its pressures past ``k = 0`` NaN: not variables of that form).
    :param n_nodes: tree nodes.
    :param symmetry: ``"none"``, or ``"mirror"`` if only one direction was solved and mirrored.
    :param n_subtrees: independent LPs solved (scenarios apart from step 0 on share nothing);
        sizes and times are their sums.

    The LP's size, times and status are :class:`~agents.bounds.lp.LPStats`'s fields (the build
    time includes the tree's).
    """

    preview_s: float
    preview_steps: int | None
    mean_peak: float
    peaks: np.ndarray
    actions: np.ndarray
    R: np.ndarray
    susp_roll: np.ndarray
    pressures: np.ndarray
    relax_relief: bool
    n_nodes: int
    symmetry: str
    n_subtrees: int

    @property
    def n_scenarios(self) -> int:
        """Number of scenarios."""
        return int(self.peaks.size)


def preview_steps_of(preview_s: float, dt: float) -> int | None:
    """Whole steps of a preview of ``preview_s`` seconds (None for ``inf``); ValueError if < 0."""
    try:
        T = float(preview_s)
    except (TypeError, ValueError):
        raise ValueError(f"preview_s must be a number of seconds >= 0 or inf, got {preview_s!r}") from None
    if math.isnan(T) or T < 0:
        raise ValueError(f"preview_s must be >= 0 s or inf, got {preview_s!r}")
    if math.isinf(T):
        return None
    steps = T / dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ValueError(f"preview_s = {T} s is not a whole number of steps of dt = {dt} s")
    return int(round(steps))


def _mirror_pairs(steering: np.ndarray) -> np.ndarray | None:
    """``partner[s]``: the scenario whose steering is ``-steering[s]`` (None if some have none)."""
    S = steering.shape[0]
    partner = np.full(S, -1)
    for s in range(S):
        match = np.flatnonzero(np.all(np.abs(steering + steering[s]) <= EQUAL_TOL, axis=1))
        if match.size == 0:
            return None
        partner[s] = match[0]
    return partner


def _first_sign(values: np.ndarray) -> np.ndarray:
    """Per row, the sign of its first value beyond :data:`EQUAL_TOL` (0 if none)."""
    nonzero = np.abs(values) > EQUAL_TOL
    first = np.argmax(nonzero, axis=1)
    return np.where(nonzero.any(axis=1), np.sign(values[np.arange(values.shape[0]), first]), 0.0)


def preview_bound(
    scenarios: ScenarioSet,
    config: sim.EnvConfig,
    preview_s: float = 0.0,
    *,
    relax_relief: bool = False,
    travel_limit: bool = True,
    tie_break: float = TIE_BREAK,
    zero_until_seen: bool = False,
    use_mirror: bool = False,
    method: str = "highs-ipm",
    force_substeps: int = FORCE_SUBSTEPS,
) -> PreviewBoundResult:
    """The least mean peak ``max|R|`` over ``scenarios`` of any policy with ``preview_s`` of preview.

    One LP over the scenario tree (:func:`build_tree`), the env's limits from ``config`` as in
    :func:`agents.bounds.clairvoyant.clairvoyant_bound` (whose scaling and tie-break it shares, so that at
    ``preview_s = inf`` it is exactly the mean of the per-scenario clairvoyant LPs).

    :param scenarios: the scenario set (one plant); its steering must cover the horizon.
    :param config: the env configuration (dt and limits) the scenarios were drawn with.
    :param preview_s: preview ``T`` (s), a whole number of steps, or ``math.inf``.
    :param relax_relief: the floor for every policy, relief valves open or shut: the actuators as
        force sources (``|dP(t)| <= P_s`` at every instant), as
        ``clairvoyant_bound(relax_relief=True)`` (see ``docs/oracle.md``); no currents.
    :param force_substeps: its resolution (:func:`agents.bounds.lp.force_source_plant`).
    :param travel_limit: impose ``|phi - phi_u| <= susp_roll_max`` per axle.
    :param tie_break: weight of the scenario-weighted L1 norm of the normalised currents.
    :param zero_until_seen: force zero current at every node that has observed only zeros (no
        steering yet): the LP of the symmetry check.
    :param use_mirror: if the set holds the mirror image of every scenario, solve only one
        direction with ``zero_until_seen`` (a symmetric optimum exists, and it is zero on the nodes
        both directions share) and mirror it: the same optimum from a half-size LP.
    :param method: HiGHS solver of ``linprog`` (``"highs-ipm"``, ``"highs-ds"``, ``"highs"``).
    :raises ValueError: on a bad argument; ``RuntimeError`` if HiGHS finds no optimum.
    """
    if not isinstance(scenarios, ScenarioSet):
        raise ValueError(f"scenarios must be a ScenarioSet, got {scenarios!r}")
    if not isinstance(config, sim.EnvConfig):
        raise ValueError(f"config must be a truckroll_env.simulation.EnvConfig, got {config!r}")
    if not math.isclose(scenarios.dt, config.dt, rel_tol=1e-12):
        raise ValueError(
            f"the scenarios' dt = {scenarios.dt} s differs from config.dt = {config.dt} s"
        )
    check_options(tie_break, method)
    P = preview_steps_of(preview_s, config.dt)
    steering, rates = scenarios.steering, scenarios.steering_rate
    S_all = steering.shape[0]
    if use_mirror:
        partner = _mirror_pairs(steering)
        if partner is None:
            raise ValueError("use_mirror needs the mirror image of every scenario in the set")
        direction = _first_sign(steering)
        if rates is not None and np.any(direction * _first_sign(rates) < 0):
            raise ValueError("use_mirror: a scenario's steering and rate start in opposite senses")
        keep = np.flatnonzero((direction > 0) | ((direction == 0) & (partner >= np.arange(S_all))))
        solved = _solve(steering[keep], None if rates is None else rates[keep], scenarios.plant,
                        config, P, relax_relief, force_substeps, travel_limit, tie_break, True,
                        method)  # fmt: skip
        index = np.zeros(S_all, dtype=np.int64)
        sign = np.ones(S_all)
        index[keep] = np.arange(keep.size)
        for s in np.setdiff1d(np.arange(S_all), keep):
            index[s], sign[s] = index[partner[s]], -1.0
        arrays = {k: v[index] * (sign[:, None, None] if k != "peaks" else 1.0)
                  for k, v in solved["arrays"].items()}  # fmt: skip
        symmetry = "mirror"
    else:
        solved = _solve(steering, rates, scenarios.plant, config, P, relax_relief, force_substeps,
                        travel_limit, tie_break, zero_until_seen, method)  # fmt: skip
        arrays = solved["arrays"]
        symmetry = "none"
    return PreviewBoundResult(
        preview_s=math.inf if P is None else P * config.dt,
        preview_steps=P,
        mean_peak=float(arrays["peaks"].mean()),
        peaks=arrays["peaks"],
        actions=arrays["actions"],
        R=arrays["R"],
        susp_roll=arrays["susp_roll"],
        pressures=arrays["pressures"],
        relax_relief=bool(relax_relief),
        symmetry=symmetry,
        **solved["stats"],
    )


def _solve(
    steering: np.ndarray,
    rates: np.ndarray | None,
    plant: sim.Plant,
    config: sim.EnvConfig,
    P: int | None,
    relax_relief: bool,
    force_substeps: int,
    travel_limit: bool,
    tie_break: float,
    zero_until_seen: bool,
    method: str,
) -> dict[str, Any]:
    """Solve the tree LP, one LP per subtree: scenarios that differ at step 0 share no variable.

    At ``T = inf`` every scenario is its own subtree (the clairvoyant LPs one by one); with a short
    preview before every onset there is one. Splitting is exact (the objective is a weighted sum).
    """
    roots = build_tree(steering, P, rates).node_of[:, 0]
    if np.all(roots == roots[0]):
        return _solve_tree(steering, rates, plant, config, P, relax_relief, force_substeps,
                           travel_limit, tie_break, zero_until_seen, method)  # fmt: skip
    parts = []
    for root in np.unique(roots):
        members = np.flatnonzero(roots == root)
        sub_rates = None if rates is None else rates[members]
        parts.append((members, _solve_tree(steering[members], sub_rates, plant, config, P,
                                           relax_relief, force_substeps, travel_limit, tie_break,
                                           zero_until_seen, method)))  # fmt: skip
    arrays: dict[str, np.ndarray] = {}
    for key, value in parts[0][1]["arrays"].items():
        arrays[key] = np.zeros((steering.shape[0], *value.shape[1:]))
        for members, part in parts:
            arrays[key][members] = part["arrays"][key]
    stats = {key: sum(part["stats"][key] for _, part in parts) for key in
             ("n_nodes", "n_variables", "n_equalities", "n_inequalities", "build_time",
              "solve_time")}  # fmt: skip
    stats["status"] = 0
    stats["message"] = "; ".join(sorted({part["stats"]["message"] for _, part in parts}))
    stats["n_subtrees"] = len(parts)
    return {"arrays": arrays, "stats": stats}


def _solve_tree(
    steering: np.ndarray,
    rates: np.ndarray | None,
    plant: sim.Plant,
    config: sim.EnvConfig,
    P: int | None,
    relax_relief: bool,
    force_substeps: int,
    travel_limit: bool,
    tie_break: float,
    zero_until_seen: bool,
    method: str,
) -> dict[str, Any]:
    t0 = time.perf_counter()
    S_n, N = steering.shape
    tree = build_tree(steering, P, rates)
    M = tree.n_nodes
    limit = config.vehicle.susp_roll_max if travel_limit else None

    # steering of each node at its own step (equal within the node)
    step_of = np.repeat(np.arange(N), np.diff(tree.offsets))
    member = np.zeros(M, dtype=np.int64)
    member[tree.node_of.T.reshape(-1)] = np.tile(np.arange(S_n), N)
    w_node = steering[member, step_of]
    # each node's step from its parent's state, in the form asked (agents.bounds.lp)
    vehicle = plant.model.vehicle
    if relax_relief:
        forces = force_source_plant(plant.model, config, force_substeps, vehicle=vehicle)
        rows = force_source_rows(forces, tree.parent, w_node)
    else:
        m = scaled_plant(plant.model, config, vehicle=vehicle)
        rows = step_rows(m, tree.parent, w_node)
    n = rows.n_state

    # columns: m (M running peaks) | states | a+ | a- (strict) | the form's extra groups
    cols = block_columns(rows, M, M)
    n_var = cols["end"].start
    A_eq = block_equalities(rows, sp.csr_matrix((rows.n_rows, M)))
    b_eq = rows.b

    # per node: +-R_{f,r}(xs) - m <= 0, +-s_{f,r}(xs) <= limit; per child: m_parent - m <= 0
    child = np.flatnonzero(tree.parent >= 0)
    G, z_col, b_row = output_rows(rows.Cs, limit, M)
    Z = sp.kron(sp.eye(M), sp.csr_matrix(z_col), format="csr")  # each node its running peak m
    per_node = sp.hstack([Z, G, sp.csr_matrix((G.shape[0], n_var - M - M * n))], format="csr")
    run = sp.csr_matrix(
        (np.r_[np.ones(child.size), -np.ones(child.size)],
         (np.r_[np.arange(child.size), np.arange(child.size)],
          np.r_[tree.parent[child], child])),
        shape=(child.size, n_var),
    )  # fmt: skip
    C_ub, c_ub = block_cuts(rows, cols, n_var)  # the form's own rows (the moments' tangents)
    A_ub = sp.vstack([per_node, run, C_ub], format="csr")
    b_ub = np.r_[np.tile(b_row, M), np.zeros(child.size), c_ub]

    lower = np.full(n_var, -np.inf)
    upper = np.full(n_var, np.inf)
    lower[:M] = 0.0
    block_bounds(rows, cols, lower, upper)
    if zero_until_seen:
        unseen = np.flatnonzero(tree.unseen)
        if relax_relief:  # nothing seen: no pressure, no moment, no slack (by the symmetry)
            for key, width in (("mean_pressures", 2 * forces.substeps),
                               ("pressure_moments", 2 * forces.substeps), ("slack", n)):  # fmt: skip
                if key in cols:
                    at = cols[key].start + (unseen[:, None] * width + np.arange(width)).ravel()
                    lower[at] = upper[at] = 0.0
        else:
            for key in ("a+", "a-"):
                for c in range(2):
                    upper[cols[key].start + 2 * unseen + c] = 0.0
    weight = np.bincount(tree.node_of.reshape(-1), minlength=M) / S_n  # scenarios per node / S
    cost = np.zeros(n_var)
    last = np.arange(tree.offsets[N - 1], M)
    cost[last] = weight[last]
    if not relax_relief:
        cost[cols["a+"]] = cost[cols["a-"]] = 2.0 * tie_break * np.repeat(weight, 2)
    build_time = time.perf_counter() - t0

    res, solve_time = solve(cost, A_ub, b_ub, A_eq, b_eq, lower, upper, method)
    if res.status != 0 or res.x is None:
        raise RuntimeError(
            f"HiGHS found no optimum for the preview bound (status {res.status}: {res.message}) "
            f"on {S_n} scenarios at {plant.model.speed / KMH:.1f} km/h, preview "
            f"{'inf' if P is None else P} steps"
        )

    y = res.x[cols["states"]].reshape(M, n)
    y_scn = np.zeros((S_n, N + 1, n))
    y_scn[:, 1:] = y[tree.node_of]
    out = y_scn @ rows.Cs.T  # (S, N+1, 4): R_f, R_r, s_f, s_r
    if relax_relief:
        a = np.zeros((M, 2))
        pressures = np.full((S_n, N + 1, 2), np.nan)
        pressures[:, 0] = 0.0
    else:
        a = res.x[cols["a+"]].reshape(M, 2) - res.x[cols["a-"]].reshape(M, 2)
        x_scn = y_scn * m.S[None, None, :]
        pressures = x_scn[..., list(PRESSURES)].copy()
    a_scn = np.clip(a[tree.node_of], -1.0, 1.0)
    actions = np.stack([-a_scn[..., 0], a_scn[..., 0], -a_scn[..., 1], a_scn[..., 1]], axis=-1)
    return {
        "arrays": {
            "peaks": np.abs(out[..., :2]).max(axis=(1, 2)),
            "actions": actions,
            "R": out[..., :2].copy(),
            "susp_roll": out[..., 2:].copy(),
            "pressures": pressures,
        },
        "stats": {
            "n_nodes": M,
            "n_variables": n_var,
            "n_equalities": A_eq.shape[0],
            "n_inequalities": A_ub.shape[0],
            "build_time": build_time,
            "solve_time": solve_time,
            "status": int(res.status),
            "message": str(res.message),
            "n_subtrees": 1,
        },
    }


# ----------------------------------------------------------------------------- table, figure, CLI


def value_of_preview(
    scenarios: ScenarioSet,
    config: sim.EnvConfig,
    previews_s: Sequence[float] = DEFAULT_PREVIEWS_S,
    **kwargs: Any,
) -> list[PreviewBoundResult]:
    """:func:`preview_bound` at each preview of ``previews_s`` (s), same keyword arguments."""
    return [preview_bound(scenarios, config, T, **kwargs) for T in previews_s]


def format_table(
    strict: Sequence[PreviewBoundResult], relaxed: Sequence[PreviewBoundResult] | None = None
) -> str:
    """The value-of-preview table (markdown), the relaxed-relief form beside the strict one.

    Sizes are the first form's; the ratio is to its ``T = inf`` row if it has one. Pass the
    relaxed results alone as ``strict`` to tabulate only them (the header says which).
    """
    clair = strict[-1].mean_peak if math.isinf(strict[-1].preview_s) else None
    first = "relaxed relief" if strict[0].relax_relief else "relief shut"
    rows = [
        f"| preview T (s) | bound, {first} | / clairvoyant | bound, relaxed relief | "
        "nodes | columns | rows (eq + ineq) | solve (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, r in enumerate(strict):
        rel = relaxed[k] if relaxed else None
        ratio = f"{r.mean_peak / clair:.3f}" if clair else "-"
        solve = f"{r.solve_time:.1f}" + (f" + {rel.solve_time:.1f}" if rel else "")
        rows.append(
            f"| {'inf' if math.isinf(r.preview_s) else f'{r.preview_s:g}'} | {r.mean_peak:.4f} | "
            f"{ratio} | {f'{rel.mean_peak:.4f}' if rel else '-'} | {r.n_nodes} | "
            f"{r.n_variables} | {r.n_equalities} + {r.n_inequalities} | {solve} |"
        )
    return "\n".join(rows)


def plot_bounds(
    strict: Sequence[PreviewBoundResult],
    relaxed: Sequence[PreviewBoundResult] | None,
    path: Path,
    title: str = "",
) -> None:
    """The bound against the preview ``T`` (the ``inf`` point drawn at the right, labelled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finite = [r.preview_s for r in strict if math.isfinite(r.preview_s)]
    x_inf = (max(finite) if finite else 1.0) * 1.25 + 0.25
    xs = [x_inf if math.isinf(r.preview_s) else r.preview_s for r in strict]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(xs, [r.mean_peak for r in strict], "o-", label="relief valves shut")
    if relaxed:
        ax.plot(xs, [r.mean_peak for r in relaxed], "s--", label="relaxed relief (valid for all)")
    ax.set_xticks(xs, ["inf" if math.isinf(r.preview_s) else f"{r.preview_s:g}" for r in strict])
    ax.set_xlabel("preview T (s)")
    ax.set_ylabel("bound on the mean peak max|R| (-), lower is better")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


