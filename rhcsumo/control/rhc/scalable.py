"""The scalable dispatch formulation (``method: scalable``): integral orders for city fleets.

It minimises the paper's objective, mismatch plus beta times idle distance over T steps with
alpha per move and the mobility C (glossary: :mod:`rhcsumo.control.rhc.instance`), but models
taxis as taxis in step 1 and as counts after it, where only counts matter:

- **Step 1 is an assignment.** Each vacant taxi i goes to one region j, at distance
  c_ij = ||P0_i - W_ij||_1 <= alpha^1_i. With y_j the taxis sent to j and [lo_j, hi_j] the
  target share, the step's mismatch is sum_j max(y_j/N - lo_j, hi_j - y_j/N), which is
  sum_j |y_j/N - m_j| + (hi_j - lo_j)/2 with m = (lo + hi)/2: convex and separable in the counts.
  Over integer y its cost per added taxi takes three values, -1/N up to floor(N m_j) taxis,
  (2 floor(N m_j) + 1)/N - 2 m_j for the next one and 1/N beyond. Three parallel arcs per region
  into a sink make the step a min-cost flow (source -> taxi -> region -> sink) whose optimum is
  integral and exact: for T = 1 this is the integer optimum of problem (opt2).
- **Steps 2..T are a transport LP over regions.** The counts z^k = C^{k-1}' y^{k-1} at the start
  of step k move along region pairs (l, m) at the distance D_lm between the regions' mean
  stations (pairs with D_lm <= alpha^k, the taxis' mean alpha), y^k_m = sum_l F^k_lm, with the
  same mismatch. A moved taxi drives to one station; the paper's relaxation charges the distance
  to a blend of stations instead, which is a weak model of any one taxi's move.
- **The two are coupled through y^1.** The later steps' cost V(y^1) is convex; each round
  linearises it at the current y^1 with the LP's duals (dV/dy^1_j = sum_l C^1_jl pi_l), adds that
  price to every arc into region j and solves the flow again. The best total is kept; the rounds
  stop when an assignment repeats, after ``rounds``, or at the time limit.

The result is a :class:`~rhcsumo.control.rhc.lp.Solution` like the exact LP's: ``X1_rounded`` is
the integral X^1, ``X`` the plan with steps 2..T spread over the taxis in proportion to the
region flows (X^k_i = X^{k-1}_i C^{k-1} M^k, M^k_lm = F^k_lm / z^k_l), and ``objective`` that plan
evaluated by the paper's objective (:func:`~rhcsumo.control.rhc.instance.evaluate`), so the two
methods' numbers compare. Measured in ``benchmarks/scale.py``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from ortools.graph.python import min_cost_flow
from scipy.optimize import linprog

from rhcsumo.control.rhc.instance import Instance, evaluate, round_rows
from rhcsumo.control.rhc.lp import Solution, Telemetry, diagnose_infeasible
from rhcsumo.errors import InfeasibleError, SolveError

# Linearisation rounds at most (each one min-cost flow and one region LP).
DEFAULT_ROUNDS = 6
# Integer costs of the flow: the largest total cost that may occur, with room for the solver's
# internal scaling by the number of nodes (OR-tools refuses costs that could overflow).
_COST_BUDGET = 2.0**62
_REACH_TOL = 1e-9


@dataclass(frozen=True)
class LaterSteps:
    """The region LP of steps 2..T for a given y^1."""

    cost: float  # V(y^1): sum_k (mismatch + beta D F) over k >= 2
    gradient: np.ndarray  # (n,) dV/dy^1
    flows: list[np.ndarray]  # per step k >= 2, (n, n) F^k
    starts: list[np.ndarray]  # per step k >= 2, (n,) z^k


def step_one_costs(instance: Instance) -> tuple[np.ndarray, np.ndarray]:
    """c (N, n): each taxi's distance to each station; and which are within alpha^1."""
    c = np.abs(instance.W - instance.P0[:, None, :]).sum(axis=2)
    return c, c <= instance.alpha[0][:, None] + _REACH_TOL


def marginal_mismatch(counts_target: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """The three arcs per region of sum_j |y_j/N - m_j| over integer y: capacities (n, 3) and
    costs per taxi (n, 3), for ``counts_target`` = N m."""
    below = np.floor(counts_target + 1e-12).astype(np.int64)
    below = np.clip(below, 0, N)
    m = counts_target / N
    # a target share of 1 or more (a robust upper end can be) leaves no taxi beyond the first arc
    caps = np.stack([below, (below < N).astype(np.int64), np.full_like(below, N)], axis=1)
    costs = np.stack(
        [np.full(m.shape, -1.0 / N), (2 * below + 1) / N - 2 * m, np.full(m.shape, 1.0 / N)],
        axis=1,
    )
    return caps, costs


def assign_step_one(cost: np.ndarray, reach: np.ndarray, share_target: np.ndarray) -> np.ndarray:
    """Each taxi's region minimising ``sum_i cost[i, j_i] + sum_j |y_j/N - m_j|`` over integral
    assignments to reachable regions (a min-cost flow); ``share_target`` is m (n,)."""
    N, n = cost.shape
    taxi, region = np.nonzero(reach)
    if np.bincount(taxi, minlength=N).min(initial=1) == 0:
        raise InfeasibleError("a taxi can reach no station within alpha^1")
    caps, region_costs = marginal_mismatch(N * share_target, N)
    arc_costs = np.concatenate([cost[taxi, region], region_costs.ravel()])
    source, sink = N + n, N + n + 1
    tails = np.concatenate([np.full(N, source), taxi, np.repeat(N + np.arange(n), 3)])
    heads = np.concatenate([np.arange(N), N + region, np.full(3 * n, sink)])
    capacities = np.concatenate([np.ones(N + taxi.size, np.int64), caps.ravel()])
    unit = np.concatenate([np.zeros(N), arc_costs])
    scale = _cost_scale(unit, N, N + n + 2)
    flow = min_cost_flow.SimpleMinCostFlow()
    flow.add_arcs_with_capacity_and_unit_cost(
        tails.astype(np.int64),
        heads.astype(np.int64),
        capacities,
        np.rint(unit * scale).astype(np.int64),
    )
    supplies = np.zeros(N + n + 2, np.int64)
    supplies[source], supplies[sink] = N, -N
    flow.set_nodes_supplies(np.arange(N + n + 2, dtype=np.int64), supplies)
    status = flow.solve()
    if status != flow.OPTIMAL:
        raise SolveError(f"the step-1 min-cost flow ended with status {status!r}")
    used = flow.flows(np.arange(N, N + taxi.size, dtype=np.int64)) > 0
    chosen = np.full(N, -1, np.int64)
    chosen[taxi[used]] = region[used]
    return chosen


def _cost_scale(unit: np.ndarray, N: int, nodes: int) -> float:
    """Costs are integers in the flow: a scale as fine as the total cost allows."""
    largest = float(np.abs(unit).max(initial=0.0))
    if largest == 0.0:
        return 1.0
    return min(1e12, _COST_BUDGET / (4.0 * nodes * (N + 1) * largest))


def region_distances(station_xy: np.ndarray) -> np.ndarray:
    """D (n, n): L1 distance between the regions' mean stations, from each taxi's station in
    every region (taxis, n, 2); ``mcf`` moves taxis between regions on the same distances."""
    centre = np.asarray(station_xy, dtype=float).mean(axis=0)
    return np.abs(centre[:, None, :] - centre[None, :, :]).sum(axis=2)


def later_steps(
    instance: Instance, y1: np.ndarray, D: np.ndarray, mid: np.ndarray, half: np.ndarray
) -> LaterSteps:
    """Solve the region transport LP of steps 2..T for step-1 counts ``y1``.

    Variables per step k >= 2: the flows F^k on the allowed pairs, the counts y^k after the
    moves and the mismatch slacks t^k. Rows: outflow of each region = z^k (z^2 = C^1' y^1,
    z^k = C^{k-1}' y^{k-1} after), inflow = y^k, and t^k >= |y^k/N - m^k|.
    """
    T, n, N = instance.T, instance.n, instance.N
    if T == 1:
        return LaterSteps(0.0, np.zeros(n), [], [])
    steps = T - 1
    allowed = [np.nonzero(D <= instance.alpha[k].mean() + _REACH_TOL) for k in range(1, T)]
    sizes = [a[0].size for a in allowed]
    offsets = np.concatenate([[0], np.cumsum([size + 2 * n for size in sizes])])
    n_vars = int(offsets[-1])
    cost = np.zeros(n_vars)
    eq: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (rows, cols, values)
    ub: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    b_eq = np.zeros(steps * 2 * n)
    b_ub = np.zeros(steps * 2 * n)
    regions = np.arange(n)
    for s, (tail, head) in enumerate(allowed):
        k = s + 1  # 0-based index of the step
        f0 = offsets[s]
        y0, t0 = f0 + sizes[s], f0 + sizes[s] + n
        arcs = f0 + np.arange(sizes[s])
        cost[arcs] = instance.beta[k] * D[tail, head]
        cost[t0 : t0 + n] = 1.0
        out_row, in_row = s * 2 * n, s * 2 * n + n
        eq.append((out_row + tail, arcs, np.ones(sizes[s])))
        if s == 0:
            b_eq[:n] = instance.C[0].T @ y1
        else:  # outflow of l = sum_m C^{k-1}[m, l] y^{k-1}_m
            previous_y = offsets[s - 1] + sizes[s - 1]
            C = instance.C[k - 1]
            eq.append(
                (
                    out_row + np.repeat(regions, n),
                    previous_y + np.tile(regions, n),
                    -C.T.ravel(),
                )
            )
        eq.append((in_row + head, arcs, np.ones(sizes[s])))
        eq.append((in_row + regions, y0 + regions, -np.ones(n)))
        base = s * 2 * n
        ub.append((base + regions, y0 + regions, np.full(n, 1.0 / N)))
        ub.append((base + regions, t0 + regions, -np.ones(n)))
        ub.append((base + n + regions, y0 + regions, np.full(n, -1.0 / N)))
        ub.append((base + n + regions, t0 + regions, -np.ones(n)))
        b_ub[base : base + n] = mid[k]
        b_ub[base + n : base + 2 * n] = -mid[k]

    def matrix(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]], rows: int) -> sp.csr_matrix:
        r, c, v = (np.concatenate(x) for x in zip(*parts, strict=True))
        return sp.csr_matrix((v, (r, c)), shape=(rows, n_vars))

    result = linprog(
        cost,
        A_ub=matrix(ub, steps * 2 * n),
        b_ub=b_ub,
        A_eq=matrix(eq, steps * 2 * n),
        b_eq=b_eq,
        bounds=(0, None),
        method="highs",
    )
    if result.status != 0:
        raise SolveError(f"the region LP of steps 2..T failed: {result.message}")
    pi = result.eqlin.marginals[:n]  # dV/dz^2
    flows, starts = [], []
    for s, (tail, head) in enumerate(allowed):
        F = np.zeros((n, n))
        np.add.at(F, (tail, head), result.x[offsets[s] : offsets[s] + sizes[s]])
        flows.append(F)
        starts.append(F.sum(axis=1))
    constant = float(half[1:].sum())
    return LaterSteps(float(result.fun) + constant, instance.C[0] @ pi, flows, starts)


def spread_plan(instance: Instance, region: np.ndarray, later: LaterSteps) -> np.ndarray:
    """The per-taxi plan X (T, N, n): X^1 one-hot, then X^k_i = X^{k-1}_i C^{k-1} M^k."""
    T, N, n = instance.T, instance.N, instance.n
    X = np.zeros((T, N, n))
    X[0, np.arange(N), region] = 1.0
    for s, (F, z) in enumerate(zip(later.flows, later.starts, strict=True)):
        M = np.eye(n)
        filled = z > 1e-12
        M[filled] = F[filled] / z[filled, None]
        M = np.clip(M, 0.0, None)
        M /= M.sum(axis=1, keepdims=True)
        X[s + 1] = (X[s] @ instance.C[s]) @ M
    return X


def solve_scalable(
    instance: Instance,
    rounds: int = DEFAULT_ROUNDS,
    time_limit_s: float | None = None,
    label: str = "",
) -> Solution:
    """Integral step-1 orders for ``instance`` by the scalable formulation (module docstring)."""
    start = time.perf_counter()
    N, n = instance.N, instance.n
    c, reach = step_one_costs(instance)
    lo, hi = instance.targets()
    mid, half = (lo + hi) / 2.0, (hi - lo).sum(axis=1) / 2.0
    D = region_distances(instance.W)
    distance_cost = instance.beta[0] * c
    try:
        region = assign_step_one(distance_cost, reach, mid[0])
    except InfeasibleError:
        where = f"{label}: " if label else ""
        raise InfeasibleError(
            f"{where}the dispatch problem is infeasible ({instance.sizes}); "
            f"{diagnose_infeasible(instance)}"
        ) from None
    seen: set[bytes] = set()
    best: tuple[float, np.ndarray, LaterSteps] | None = None
    status, done = "optimal", 0
    while True:
        done += 1
        counts = np.bincount(region, minlength=n)
        later = later_steps(instance, counts.astype(float), D, mid, half)
        first = (
            np.abs(counts / N - mid[0]).sum()
            + half[0]
            + instance.beta[0] * c[np.arange(N), region].sum()
        )
        total = float(first) + later.cost
        if best is None or total < best[0] - 1e-12:
            best = (total, region, later)
        seen.add(region.tobytes())
        if instance.T == 1:
            break
        if done >= rounds:
            status = "round_limit"
            break
        if time_limit_s is not None and time.perf_counter() - start > time_limit_s:
            status = "time_limit"
            break
        region = assign_step_one(distance_cost + later.gradient[None, :], reach, mid[0])
        if region.tobytes() in seen:
            status = "converged"
            break
    _, region, later = best
    X = spread_plan(instance, region, later)
    plan = evaluate(instance, X)
    rounded_plan = np.stack([round_rows(x) for x in X])
    rounded = evaluate(instance, rounded_plan)
    total_s = time.perf_counter() - start
    return Solution(
        X=X,
        d=plan.d,
        objective=plan.objective,
        J_E=plan.J_E,
        J_D=plan.J_D,
        X1_rounded=X[0].copy(),
        objective_rounded=rounded.objective,
        J_E_rounded=rounded.J_E,
        J_D_rounded=rounded.J_D,
        alpha_violation=rounded.alpha_violation,
        telemetry=Telemetry(
            solver="scalable",
            status=status,
            compile_time_s=0.0,
            solve_time_s=total_s,
            total_time_s=total_s,
            iterations=done,
            capacity=N,
            first_solve=False,
        ),
    )


class ScalableOptimizer:
    """:func:`solve_scalable` behind the interface of :class:`~rhcsumo.control.rhc.lp.Optimizer`."""

    solver = "scalable"

    def __init__(self, rounds: int = DEFAULT_ROUNDS) -> None:
        self.rounds = rounds

    def solve(
        self, instance: Instance, label: str = "", time_limit_s: float | None = None
    ) -> Solution:
        return solve_scalable(instance, self.rounds, time_limit_s, label)
