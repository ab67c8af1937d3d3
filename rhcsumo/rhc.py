"""The paper's dispatch LP, problem (opt2), and its robust form (robust_mpc_conv, Theorem 1).

Pure numpy and cvxpy; nothing here knows about SUMO. Glossary (the paper's symbols, Table I):

    N            vacant taxis; n regions; T horizon steps (slots of length t2)
    X^k (N, n)   dispatch matrix of step k, relaxed to [0, 1]; row i is taxi i's region mix
    d^k (N,)     idle distance of each taxi in step k
    P0 (N, 2)    current taxi positions; W (N, n, 2): W[i, j] is taxi i's station in region j
    r^k (n,)     predicted requests per region in step k; R^k = sum_j r^k_j
    C^k (n, n)   mobility: C^k[j, l] = probability that a vacant taxi in region j at the start of
                 step k ends it in region l (rows sum to 1)
    alpha^k      the largest distance a taxi may be sent in step k (one per step or per taxi)
    beta^k       weight of idle distance against the supply-demand mismatch
    R1, R2, Rt   robust form: r^k_j lies in [R1^k_j, R2^k_j]; the total is fixed at Rt^k

Arrays are 0-based: step k = 1..T of the paper is index k - 1, so ``C[0]`` is C^1, which links
X^1 to X^2. Lengths may be in any unit (the controller uses metres); beta is per that unit.

Problem (opt2):

    min  sum_k ( || 1'X^k / N - r^k / R^k ||_1 + beta^k sum_i d^k_i )          (J_E + beta J_D)
    s.t. d^1_i >= || P0_i - X^1_i W_i ||_1
         d^k_i >= || X^{k-1}_i C^{k-1} W_i - X^k_i W_i ||_1                    k = 2..T
         d^k <= alpha^k,   X^k 1 = 1,   X^k >= 0

Robust form (Theorem 1): r^k / R^k is replaced by the interval [R1^k, R2^k] / Rt^k and the
mismatch of region j by a slack t^k_j >= max(|x - lo|, |x - hi|) with x = 1'X^k_j / N. The
paper writes four inequalities; for lo <= hi the two ``t >= x - lo`` and ``t >= hi - x``
already imply the other two, so two are used. The nominal problem is the robust one with
lo = hi = r^k / R^k, so both share one compiled problem.

How the LP is laid out for speed (measured in benchmarks/rhc_solve.py):

- The 2-D Manhattan norm is ``|a_x| + |a_y| = max(|a_x + a_y|, |a_x - a_y|)``, so positions are
  kept in the rotated coordinates s = x + y and q = x - y, one auxiliary variable each per taxi
  and step, and every distance constraint is four rows of three entries.
- X <= 1 is implied by X >= 0 and X 1 = 1 and is left out. C^{k-1} W_i is precomputed per taxi.
- Per-taxi parameters are split into blocks of rows: cvxpy's compile time grows with the square
  of the size of a parameter that multiplies a variable (8.6 s for one (500, 16) block against
  0.9 s in blocks of 100 rows; at n = 36, 4.7 s in blocks of 100 rows against 1.0 s in 25).
- Column sums 1'X^k go through partial sums per chunk into one share variable per region,
  so no constraint row holds all N taxis twice; this alone took a re-solve at N=500, n=16, T=4
  from 3.6 s to 1.8 s (Clarabel's ordering makes heavy fill from the long rows).
- Coordinates are centred and scaled to about unit size (the objective is unchanged: d / L with
  beta L), which halved Clarabel's iterations (86 to 45) on coordinates in metres.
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

from rhcsumo.errors import InfeasibleError, InstanceError, SolveError, SolverLimitError

SOLVERS = ("clarabel", "highs")
# Per-taxi parameters are cut into blocks of about this many entries (compile time).
PARAM_BLOCK_ENTRIES = 1600
# Column sums go through partial sums over groups of this many taxis (solve time).
SUM_GROUP_ROWS = 100
# Rows of C must sum to 1 within this tolerance.
STOCHASTIC_TOL = 1e-6
# Padded rows get this (scaled) alpha: large enough to leave them an interior, and their d is 0
# at the optimum whenever beta > 0.
_PAD_ALPHA = 1.0


# --------------------------------------------------------------------------- instance


@dataclass(frozen=True)
class Instance:
    """One dispatch problem. Construct it with :func:`make_instance`, which validates."""

    P0: np.ndarray  # (N, 2)
    W: np.ndarray  # (N, n, 2)
    r: np.ndarray  # (T, n)
    C: np.ndarray  # (T - 1, n, n)
    alpha: np.ndarray  # (T, N)
    beta: np.ndarray  # (T,)
    R1: np.ndarray | None = None  # (T, n)
    R2: np.ndarray | None = None  # (T, n)
    Rtilde: np.ndarray | None = None  # (T,)

    @property
    def N(self) -> int:
        return self.P0.shape[0]

    @property
    def n(self) -> int:
        return self.W.shape[1]

    @property
    def T(self) -> int:
        return self.r.shape[0]

    @property
    def robust(self) -> bool:
        return self.R1 is not None

    @property
    def sizes(self) -> str:
        kind = "robust" if self.robust else "nominal"
        return f"N={self.N} vacant taxis, n={self.n} regions, T={self.T} steps, {kind}"

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """The interval [lo, hi] (each (T, n)) that each region's share of taxis is held to."""
        if self.robust:
            assert self.R2 is not None and self.Rtilde is not None
            return self.R1 / self.Rtilde[:, None], self.R2 / self.Rtilde[:, None]
        share = self.r / self.r.sum(axis=1, keepdims=True)
        return share, share


INSTANCE_ARRAYS = ("P0", "W", "r", "C", "alpha", "beta")
ROBUST_ARRAYS = ("R1", "R2", "Rtilde")


def _array(name: str, value: object, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InstanceError(f"{name} must be numeric ({exc})") from None
    if arr.ndim != ndim:
        raise InstanceError(f"{name} must have {ndim} dimensions (got shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        raise InstanceError(f"{name} contains NaN or infinite values")
    return arr


def _expect_shape(name: str, arr: np.ndarray, shape: tuple[int, ...], meaning: str) -> None:
    if arr.shape != shape:
        raise InstanceError(f"{name} must have shape {shape} ({meaning}); got {arr.shape}")


def make_instance(
    P0: object,
    W: object,
    r: object,
    C: object,
    alpha: object,
    beta: object,
    R1: object | None = None,
    R2: object | None = None,
    Rtilde: object | None = None,
) -> Instance:
    """Validate and normalise the arrays of one problem; raise :class:`InstanceError` if bad.

    ``alpha`` may be (T,) (one bound per step) or (T, N) (per taxi); it is stored as (T, N).
    ``C`` may be omitted (``None``) when T = 1. Give all of R1, R2, Rtilde for the robust form.
    """
    p0 = _array("P0", P0, 2)
    w = _array("W", W, 3)
    big_n = p0.shape[0]
    if big_n < 1 or p0.shape[1] != 2:
        raise InstanceError(f"P0 must have shape (N, 2) with N >= 1 vacant taxis; got {p0.shape}")
    if w.shape[0] != big_n or w.shape[2] != 2 or w.shape[1] < 1:
        raise InstanceError(
            f"W must have shape (N, n, 2) = ({big_n}, n, 2) with n >= 1 regions; got {w.shape}"
        )
    n = w.shape[1]
    rr = _array("r", r, 2)
    if rr.shape[0] < 1:
        raise InstanceError("r must have at least one step (shape (T, n) with T >= 1)")
    steps = rr.shape[0]
    _expect_shape("r", rr, (steps, n), "T steps x n regions")
    if steps == 1 and (C is None or np.size(C) == 0):
        c = np.zeros((0, n, n))
    elif C is None:
        raise InstanceError(f"C is required when T > 1 (T = {steps})")
    else:
        c = _array("C", C, 3)
    _expect_shape("C", c, (steps - 1, n, n), "T-1 mobility matrices, C[0] is C^1")
    if np.any(c < 0):
        raise InstanceError("C has negative entries (it holds transition probabilities)")
    row_sums = c.sum(axis=2)
    if c.size and np.max(np.abs(row_sums - 1.0)) > STOCHASTIC_TOL:
        k, j = np.unravel_index(np.argmax(np.abs(row_sums - 1.0)), row_sums.shape)
        raise InstanceError(
            f"rows of C must sum to 1: row {j} of C[{k}] (C^{k + 1}) sums to {row_sums[k, j]:.6g}"
        )
    a = np.asarray(alpha, dtype=float)
    if a.ndim == 1:
        a = _array("alpha", a, 1)
        _expect_shape("alpha", a, (steps,), "one bound per step, or (T, N) per taxi")
        a = np.repeat(a[:, None], big_n, axis=1)
    else:
        a = _array("alpha", a, 2)
        _expect_shape("alpha", a, (steps, big_n), "per taxi, or (T,) one bound per step")
    if np.any(a < 0):
        raise InstanceError("alpha must be >= 0 (it bounds a distance)")
    b = _array("beta", beta, 1)
    _expect_shape("beta", b, (steps,), "one weight per step")
    if np.any(b < 0):
        raise InstanceError("beta must be >= 0")

    given = [x is not None for x in (R1, R2, Rtilde)]
    if any(given) and not all(given):
        missing = [nm for nm, g in zip(ROBUST_ARRAYS, given, strict=True) if not g]
        raise InstanceError(f"the robust form needs R1, R2 and Rtilde; missing {missing}")
    if all(given):
        r1, r2 = _array("R1", R1, 2), _array("R2", R2, 2)
        rt = _array("Rtilde", Rtilde, 1)
        _expect_shape("R1", r1, (steps, n), "T steps x n regions")
        _expect_shape("R2", r2, (steps, n), "T steps x n regions")
        _expect_shape("Rtilde", rt, (steps,), "one total per step")
        if np.any(r1 < 0):
            raise InstanceError("R1 has negative demand")
        if np.any(r1 > r2):
            k, j = np.argwhere(r1 > r2)[0]
            raise InstanceError(
                f"R1 must be <= R2; at step {k + 1}, region {j}: {r1[k, j]} > {r2[k, j]}"
            )
        if np.any(rt <= 0):
            raise InstanceError(f"Rtilde must be > 0 (step {int(np.argmax(rt <= 0)) + 1} is not)")
        robust = (r1, r2, rt)
    else:
        robust = (None, None, None)
    if np.any(rr < 0):
        raise InstanceError("r has negative demand")
    if not all(given) and np.any(rr.sum(axis=1) <= 0):
        k = int(np.argmax(rr.sum(axis=1) <= 0))
        raise InstanceError(
            f"r sums to 0 at step {k + 1}: the supply-demand ratio r/R is undefined without demand"
        )
    return Instance(p0, w, rr, c, a, b, *robust)


def load_instance(path: str | Path) -> Instance:
    """Read an instance from a ``.npz`` file with the arrays named as in :func:`make_instance`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise InstanceError(f"{path}: no such instance file") from None
    except (OSError, ValueError) as exc:
        raise InstanceError(f"{path}: not a readable .npz instance ({exc})") from None
    required = list(INSTANCE_ARRAYS)
    if "r" in arrays and len(arrays["r"]) == 1:  # one step: no mobility matrix needed
        required.remove("C")
    missing = [name for name in required if name not in arrays]
    if missing:
        raise InstanceError(f"{path}: missing array(s) {', '.join(missing)}")
    unknown = sorted(set(arrays) - set(INSTANCE_ARRAYS) - set(ROBUST_ARRAYS))
    if unknown:
        expected = ", ".join(INSTANCE_ARRAYS + ROBUST_ARRAYS)
        raise InstanceError(f"{path}: unknown array(s) {', '.join(unknown)}; expected {expected}")
    try:
        return make_instance(**arrays)
    except InstanceError as exc:
        raise InstanceError(f"{path}: {exc}") from None


def save_instance(path: str | Path, instance: Instance) -> None:
    arrays = {name: getattr(instance, name) for name in INSTANCE_ARRAYS}
    if instance.robust:
        arrays |= {name: getattr(instance, name) for name in ROBUST_ARRAYS}
    np.savez(path, **arrays)


# --------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class Evaluation:
    """The objective of a given (possibly binary) plan X, with the smallest feasible d."""

    J_E: float
    J_D: float
    objective: float  # J_E + sum_k beta^k sum_i d^k_i
    d: np.ndarray  # (T, N)
    alpha_violation: float  # max(0, max_{k,i} d^k_i - alpha^k_i): the paper's epsilon


def plan_distances(instance: Instance, X: np.ndarray) -> np.ndarray:
    """The distances (T, N) plan X implies: d^1_i = ||P0_i - X^1_i W_i||_1 and, for k >= 2,
    d^k_i = ||X^{k-1}_i C^{k-1} W_i - X^k_i W_i||_1."""
    target = np.einsum("tij,ijc->tic", X, instance.W)  # X^k_i W_i, (T, N, 2)
    d = np.empty(X.shape[:2])
    d[0] = np.abs(instance.P0 - target[0]).sum(axis=1)
    for k in range(1, instance.T):
        expected = np.einsum("ij,jl,ilc->ic", X[k - 1], instance.C[k - 1], instance.W)
        d[k] = np.abs(expected - target[k]).sum(axis=1)
    return d


def mismatch(instance: Instance, X: np.ndarray) -> np.ndarray:
    """Per-step mismatch (T,): sum_j |x_j - r_j/R| nominal; sum_j max(|x_j - lo_j|, |x_j - hi_j|)
    robust, with x = 1'X^k / N (the worst case over the demand interval, Theorem 1)."""
    share = X.sum(axis=1) / instance.N
    lo, hi = instance.targets()
    return np.maximum(np.abs(share - lo), np.abs(share - hi)).sum(axis=1)


def evaluate(instance: Instance, X: np.ndarray) -> Evaluation:
    """Objective terms of plan X (T, N, n) with d set to the distances the plan implies."""
    X = np.asarray(X, dtype=float)
    if X.shape != (instance.T, instance.N, instance.n):
        raise InstanceError(
            f"X must have shape {(instance.T, instance.N, instance.n)}; got {X.shape}"
        )
    d = plan_distances(instance, X)
    j_e = float(mismatch(instance, X).sum())
    weighted = float((instance.beta * d.sum(axis=1)).sum())
    violation = float(max(0.0, np.max(d - instance.alpha)))
    return Evaluation(j_e, float(d.sum()), j_e + weighted, d, violation)


def round_rows(X1: np.ndarray) -> np.ndarray:
    """The paper's rounding: the largest entry of each row becomes 1, the others 0 (ties: the
    lowest region index)."""
    out = np.zeros_like(X1, dtype=float)
    out[np.arange(X1.shape[0]), np.argmax(X1, axis=1)] = 1.0
    return out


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
            alpha_violation=solution.alpha_violation,
            solve_time_s=t.solve_time_s,
            compile_time_s=t.compile_time_s,
            total_time_s=t.total_time_s,
            iterations=t.iterations,
            solver=np.str_(t.solver),
        )
    partial.replace(path)


def random_instance(
    rng: np.random.Generator,
    N: int,
    n: int,
    T: int,
    *,
    side_m: float = 8000.0,
    alpha_m: float | None = None,
    beta: float = 1e-4,
    robust: bool = False,
) -> Instance:
    """A synthetic instance on a square city of ``side_m`` metres cut into a grid of about n
    equal regions: each taxi's station in a region is a uniform point of that region, taxis
    start anywhere, demand is uneven across regions, and C keeps about half of the taxis in
    their region. ``alpha_m`` defaults to ``side_m``, which every taxi can meet in its own region
    when there are at least 2 x 2 regions. For tests, benchmarks and examples."""
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    cell = np.array([side_m / cols, side_m / rows])
    corner = np.array([[j % cols, j // cols] for j in range(n)]) * cell
    W = corner[None] + rng.uniform(0, 1, (N, n, 2)) * cell
    P0 = rng.uniform(0, side_m, (N, 2))
    base = rng.gamma(2.0, 10.0, n)
    r = rng.poisson(base, (T, n)).astype(float) + 1.0
    stay = 0.5 * np.eye(n)
    C = 0.5 * rng.dirichlet(np.ones(n), (max(T - 1, 0), n)) + stay
    extra: dict[str, np.ndarray] = {}
    if robust:
        spread = np.sqrt(r)
        extra = {"R1": np.maximum(r - spread, 0.0), "R2": r + spread, "Rtilde": r.sum(axis=1)}
    return make_instance(
        P0, W, r, C, np.full(T, side_m if alpha_m is None else alpha_m), np.full(T, beta), **extra
    )
