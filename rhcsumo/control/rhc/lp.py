"""The dispatch LP compiled once per size (:class:`DispatchLP`) and the :class:`Optimizer` that re-
solves it every step (formulation and glossary: :mod:`rhcsumo.control.rhc.instance`).
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import cvxpy as cp
import numpy as np

from rhcsumo.config.limits import MAX_LP_VARIABLES
from rhcsumo.control.rhc.instance import Instance, evaluate, round_rows
from rhcsumo.errors import InfeasibleError, SolveError, SolverLimitError

SOLVERS = ("clarabel", "highs")
# Per-taxi parameters are cut into blocks of about this many entries (compile time).
PARAM_BLOCK_ENTRIES = 1600
# Column sums go through partial sums over groups of this many taxis (solve time).
SUM_GROUP_ROWS = 100
# Padded rows get this (scaled) alpha: large enough to leave them an interior, and their d is 0
# at the optimum whenever beta > 0.
_PAD_ALPHA = 1.0


# --------------------------------------------------------------------------- the LP


@dataclass(frozen=True)
class Telemetry:
    solver: str
    status: str
    compile_time_s: float  # cvxpy's compilation in this call (large on a shape's first solve)
    solve_time_s: float  # the solver's own time
    total_time_s: float  # wall time of the whole call, parameters included
    iterations: int  # as the solver counts them (HiGHS: interior point plus crossover)
    capacity: int  # rows of the compiled problem (>= N; the rest are padding)
    first_solve: bool  # this call compiled the problem


@dataclass(frozen=True)
class Solution:
    X: np.ndarray  # (T, N, n)  the LP optimum
    d: np.ndarray  # (T, N)     distances implied by X
    objective: float  # the LP optimum
    J_E: float
    J_D: float
    X1_rounded: np.ndarray  # (N, n): the orders sent to the taxis
    objective_rounded: float  # objective of the plan with every step rounded
    J_E_rounded: float  # its mismatch and distance terms
    J_D_rounded: float
    alpha_violation: float  # epsilon: max(0, d - alpha) over that rounded plan
    telemetry: Telemetry = field(repr=False)


def _check_solver(solver: str) -> None:
    if solver not in SOLVERS:
        raise SolveError(f"unknown solver {solver!r}; choose one of: {', '.join(SOLVERS)}")


def _chunks(rows: int, size: int) -> list[slice]:
    return [slice(a, min(a + size, rows)) for a in range(0, rows, size)]


class DispatchLP:
    """Problem (opt2)/(robust_mpc_conv) compiled once for ``capacity`` taxis, n regions, T steps.

    Instances with N <= capacity vacant taxis are solved by setting parameter values; rows N..
    capacity-1 are padding: no position, no weight in the column sums, and a d that is free in
    [0, 1], hence 0 at the optimum when beta > 0 (with beta = 0 it costs nothing either way).
    """

    def __init__(self, capacity: int, n: int, T: int, solver: str = "clarabel") -> None:
        _check_solver(solver)
        if capacity * n * T > MAX_LP_VARIABLES:
            raise SolveError(
                f"N x n x T = {capacity:,} x {n:,} x {T:,} order variables, more than the "
                f"exact LP's limit of {MAX_LP_VARIABLES:,}; use the scalable method"
            )
        self.capacity, self.n, self.T, self.solver = capacity, n, T, solver
        if solver == "highs":
            _swallow_highs_banner()
        self.chunks = _chunks(capacity, max(8, PARAM_BLOCK_ENTRIES // n))
        self.groups = _chunks(capacity, SUM_GROUP_ROWS)
        self._solved_once = False
        self._build()

    def _build(self) -> None:
        cap, n, steps, chunks, groups = self.capacity, self.n, self.T, self.chunks, self.groups

        def chunk_params(nonneg: bool = False) -> list[cp.Parameter]:
            return [cp.Parameter((c.stop - c.start, n), nonneg=nonneg) for c in chunks]

        # Station coordinates s = x + y and q = x - y per taxi and region; expected end positions
        # C^k S_i and C^k Q_i; weights 1/N (0 for padding) for the column sums.
        self.S, self.Q = chunk_params(), chunk_params()
        self.CS = [chunk_params() for _ in range(steps - 1)]
        self.CQ = [chunk_params() for _ in range(steps - 1)]
        self.weight = [cp.Parameter(c.stop - c.start, nonneg=True) for c in groups]
        self.p0s, self.p0q = cp.Parameter(cap), cp.Parameter(cap)
        self.lo, self.hi = cp.Parameter((steps, n)), cp.Parameter((steps, n))
        self.alpha = cp.Parameter((steps, cap), nonneg=True)
        self.beta = cp.Parameter(steps, nonneg=True)

        self.X = [cp.Variable((cap, n), nonneg=True) for _ in range(steps)]
        self.d = [cp.Variable(cap) for _ in range(steps)]
        self.t = [cp.Variable(n) for _ in range(steps)]

        def row_dot(params: list[cp.Parameter], x: cp.Variable) -> cp.Expression:
            parts = [
                cp.sum(cp.multiply(p, x[c]), axis=1) for p, c in zip(params, chunks, strict=True)
            ]
            return parts[0] if len(parts) == 1 else cp.hstack(parts)

        cons: list[cp.Constraint] = []
        objective: cp.Expression = 0
        for k in range(steps):
            x = self.X[k]
            s, q = cp.Variable(cap), cp.Variable(cap)
            cons += [cp.sum(x, axis=1) == 1, s == row_dot(self.S, x), q == row_dot(self.Q, x)]
            if k == 0:
                from_s, from_q = self.p0s, self.p0q
            else:
                from_s, from_q = cp.Variable(cap), cp.Variable(cap)
                prev = self.X[k - 1]
                cons += [
                    from_s == row_dot(self.CS[k - 1], prev),
                    from_q == row_dot(self.CQ[k - 1], prev),
                ]
            dk = self.d[k]
            cons += [from_s - s <= dk, s - from_s <= dk, from_q - q <= dk, q - from_q <= dk]
            cons.append(dk <= self.alpha[k])
            partial = cp.Variable((len(groups), n))
            cons += [
                partial[g] == w @ x[c]
                for g, (w, c) in enumerate(zip(self.weight, groups, strict=True))
            ]
            share = cp.Variable(n)
            cons += [
                share == cp.sum(partial, axis=0),
                self.t[k] >= share - self.lo[k],
                self.t[k] >= self.hi[k] - share,
            ]
            objective = objective + cp.sum(self.t[k]) + self.beta[k] * cp.sum(dk)
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    def is_dpp(self) -> bool:
        return self.problem.is_dpp()

    def _set(self, instance: Instance) -> float:
        """Write the instance into the parameters; return the length scale L used."""
        big_n, cap = instance.N, self.capacity
        centre = instance.W.reshape(-1, 2).mean(axis=0)
        spread = max(np.abs(instance.W - centre).max(), np.abs(instance.P0 - centre).max())
        scale = float(spread) if spread > 0 else 1.0
        w = (instance.W - centre) / scale
        p0 = (instance.P0 - centre) / scale

        def padded(values: np.ndarray, fill: float = 0.0) -> np.ndarray:
            out = np.full((cap, *values.shape[1:]), fill)
            out[:big_n] = values
            return out

        s, q = padded(w[..., 0] + w[..., 1]), padded(w[..., 0] - w[..., 1])
        weight = padded(np.full(big_n, 1.0 / big_n))
        for g, c in enumerate(self.chunks):
            self.S[g].value, self.Q[g].value = s[c], q[c]
        for g, c in enumerate(self.groups):
            self.weight[g].value = weight[c]
        for k in range(self.T - 1):
            cs, cq = s @ instance.C[k].T, q @ instance.C[k].T
            for g, c in enumerate(self.chunks):
                self.CS[k][g].value, self.CQ[k][g].value = cs[c], cq[c]
        self.p0s.value = padded(p0[:, 0] + p0[:, 1])
        self.p0q.value = padded(p0[:, 0] - p0[:, 1])
        lo, hi = instance.targets()
        self.lo.value, self.hi.value = lo, hi
        alpha = np.full((self.T, cap), _PAD_ALPHA)
        alpha[:, :big_n] = instance.alpha / scale
        self.alpha.value = alpha
        self.beta.value = instance.beta * scale
        return scale

    def solve(
        self, instance: Instance, label: str = "", time_limit_s: float | None = None
    ) -> Solution:
        """Solve ``instance``; raise :class:`SolveError` (or a subclass) if there is no optimum."""
        if (instance.n, instance.T) != (self.n, self.T) or self.capacity < instance.N:
            raise SolveError(
                f"instance ({instance.sizes}) does not fit this problem "
                f"(capacity {self.capacity}, n={self.n}, T={self.T})"
            )
        start = time.perf_counter()
        self._set(instance)
        first = not self._solved_once
        try:
            self._solve_quietly(time_limit_s, fast=True)
            # A proven optimum, a proof of infeasibility and a time limit are final.
            retry = self.problem.status not in (cp.OPTIMAL, cp.INFEASIBLE, cp.USER_LIMIT)
        except cp.error.SolverError:
            retry = True
        if retry:
            # The fast settings (no iterative refinement for Clarabel) can lose accuracy on a
            # badly conditioned instance: solve once more with the solver's safe defaults.
            try:
                self._solve_quietly(time_limit_s, fast=False)
            except cp.error.SolverError as exc:
                raise SolveError(
                    f"{_where(label)}the {self.solver} solver failed ({instance.sizes}): {exc}; "
                    "the instance may be badly scaled"
                ) from None
        self._solved_once = True
        status = self.problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            cause = diagnose_infeasible(instance)
            raise InfeasibleError(
                f"{_where(label)}the dispatch LP is infeasible ({instance.sizes}); {cause}"
            )
        if status == cp.USER_LIMIT:
            limit = (
                f"time limit {time_limit_s:g} s"
                if time_limit_s is not None
                else "an iteration limit"
            )
            raise SolverLimitError(
                f"{_where(label)}the {self.solver} solver stopped at {limit} ({instance.sizes})"
            )
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.X[0].value is None:
            raise SolveError(
                f"{_where(label)}the {self.solver} solver returned status {status!r} "
                f"({instance.sizes})"
            )

        big_n = instance.N
        X = np.clip(np.stack([x.value[:big_n] for x in self.X]), 0.0, 1.0)
        relaxed = evaluate(instance, X)
        # Every step rounded by the paper's rule gives an integral plan; its objective bounds
        # the integer optimum from above (when its alpha violation is 0).
        rounded_plan = np.stack([round_rows(x) for x in X])
        rounded = evaluate(instance, rounded_plan)
        stats = self.problem.solver_stats
        telemetry = Telemetry(
            solver=self.solver,
            status=status,
            compile_time_s=float(self.problem.compilation_time or 0.0),
            solve_time_s=float(stats.solve_time or 0.0),
            total_time_s=time.perf_counter() - start,
            iterations=int(stats.num_iters or 0),
            capacity=self.capacity,
            first_solve=first,
        )
        return Solution(
            X=X,
            d=relaxed.d,
            objective=float(self.problem.value),
            J_E=relaxed.J_E,
            J_D=relaxed.J_D,
            X1_rounded=rounded_plan[0],
            objective_rounded=rounded.objective,
            J_E_rounded=rounded.J_E,
            J_D_rounded=rounded.J_D,
            alpha_violation=rounded.alpha_violation,
            telemetry=telemetry,
        )

    def _solve_quietly(self, time_limit_s: float | None, fast: bool) -> None:
        # cvxpy warns about inaccurate solutions; the status is reported (and acted on) instead.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            self.problem.solve(**self._solver_args(time_limit_s, fast))

    def _solver_args(self, time_limit_s: float | None, fast: bool) -> dict[str, object]:
        if self.solver == "clarabel":
            # Iterative refinement costs 40 % of the solve time here (1.3 s against 2.2 s at
            # N=500, n=16, T=4) and changes the optimum in the 8th digit; it is the fallback.
            args: dict[str, object] = {
                "solver": cp.CLARABEL,
                "iterative_refinement_enable": not fast,
            }
            if time_limit_s is not None:
                args["time_limit"] = float(time_limit_s)
            return args
        # HiGHS' default for LPs is the dual simplex, which needs minutes on this degenerate LP
        # (170 s at N=500); its interior point method with crossover takes seconds.
        options: dict[str, object] = {"solver": "ipm"}
        if time_limit_s is not None:
            options["time_limit"] = float(time_limit_s)
        return {"solver": cp.HIGHS, "highs_options": options}


_highs_banner_done = False


def _swallow_highs_banner() -> None:
    """HiGHS prints a copyright banner to the C-level stdout when the process creates its first
    solver object, whatever the log options; create that first object with stdout closed."""
    global _highs_banner_done
    if _highs_banner_done:
        return
    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _highs_banner_done = True


def _where(label: str) -> str:
    return f"{label}: " if label else ""


def diagnose_infeasible(instance: Instance, shown: int = 3) -> str:
    """The likely cause of infeasibility, as a phrase.

    Only d^1 <= alpha^1 can fail: for k >= 2, X^k_i = X^{k-1}_i C^{k-1} is always at distance 0.
    So a taxi whose nearest station lies beyond alpha^1 is the usual culprit (the LP may still
    reach a mix of stations closer than any single one).
    """
    nearest = np.abs(instance.W - instance.P0[:, None, :]).sum(axis=2).min(axis=1)
    stuck = np.flatnonzero(nearest > instance.alpha[0] + 1e-9)
    if stuck.size == 0:
        return "no taxi is out of reach of every station, so the cause is numerical or in the data"
    worst = stuck[np.argsort(instance.alpha[0, stuck] - nearest[stuck])][:shown]
    detail = "; ".join(
        f"taxi {i}: nearest station {nearest[i]:.6g} away, alpha^1 {instance.alpha[0, i]:.6g}"
        for i in worst
    )
    return (
        f"likely cause: alpha^1 too small for {stuck.size} taxi(s) to reach any station ({detail})"
    )


class Optimizer:
    """Solves instances of any size, compiling one :class:`DispatchLP` per shape and reusing it.

    The number of vacant taxis N changes every step, and a problem is compiled for a fixed
    number of rows. An instance goes to the smallest cached problem with capacity in
    [N, 1.25 N]; if there is none, a problem is compiled for ``capacity_for(N)`` (at most 10 %
    above N) and cached, the least recently used being dropped beyond ``max_cached``.
    Measured at n=16, T=4: compiling costs 0.5 s for N=500 against a 1.1 s re-solve, and a
    padded row costs about as much solve time as a real one. Over 20 steps with N drifting
    between 367 and 487, padding took 26.0 s (2 compiles) and compiling for the exact N at every
    step 35.0 s (``benchmarks/rhc_solve.py --sizes-study``). A compiled problem holds about 70 MB
    at N=500, n=16, T=4 (it grows with N n T).
    """

    MAX_PADDING = 1.25

    def __init__(self, solver: str = "clarabel", max_cached: int = 4) -> None:
        _check_solver(solver)
        self.solver = solver
        self.max_cached = max_cached
        self._cache: OrderedDict[tuple[int, int, int], DispatchLP] = OrderedDict()

    def problem_for(self, N: int, n: int, T: int) -> DispatchLP:
        fitting = [
            key
            for key in self._cache
            if key[1:] == (n, T) and N <= key[0] <= max(self.MAX_PADDING * N, N + 8)
        ]
        if fitting:
            key = min(fitting)
        else:
            key = (capacity_for(N), n, T)
            self._cache[key] = DispatchLP(*key, solver=self.solver)
            while len(self._cache) > self.max_cached:
                self._cache.popitem(last=False)
        self._cache.move_to_end(key)
        return self._cache[key]

    @property
    def cached_shapes(self) -> list[tuple[int, int, int]]:
        """(capacity, n, T) of the compiled problems, least recently used first."""
        return list(self._cache)

    def solve(
        self, instance: Instance, label: str = "", time_limit_s: float | None = None
    ) -> Solution:
        lp = self.problem_for(instance.N, instance.n, instance.T)
        return lp.solve(instance, label=label, time_limit_s=time_limit_s)


def capacity_for(N: int) -> int:
    """The compiled size for N taxis: N rounded up to a multiple of 8, or to within 10 % above N
    for N > 80 (the next of 80 * 1.1^m, rounded up to a multiple of 8)."""
    if N <= 80:
        return max(8, int(np.ceil(N / 8.0) * 8))
    cap = 80.0
    while cap < N:
        cap *= 1.1
    return int(np.ceil(cap / 8.0) * 8)


def save_solution(path: str | Path, solution: Solution) -> None:
    """Write the result arrays to ``path`` (exactly that name), atomically."""
    path = Path(path)
    t = solution.telemetry
    partial = path.with_name(path.name + ".partial")
    with partial.open("wb") as out:
        np.savez(
            out,
            X=solution.X,
            d=solution.d,
            objective=solution.objective,
            J_E=solution.J_E,
            J_D=solution.J_D,
            status=np.str_(t.status),
            X1_rounded=solution.X1_rounded,
            objective_rounded=solution.objective_rounded,
            J_E_rounded=solution.J_E_rounded,
            J_D_rounded=solution.J_D_rounded,
            alpha_violation=solution.alpha_violation,
            solve_time_s=t.solve_time_s,
            compile_time_s=t.compile_time_s,
            total_time_s=t.total_time_s,
            iterations=t.iterations,
            solver=np.str_(t.solver),
        )
    partial.replace(path)
