"""Reference optima of problem (opt2) for measuring the dispatch methods on small instances.

A plain cvxpy statement of the paper's problem (no layout for speed), solved by HiGHS:

- :func:`integer_optimum`: X^1 binary (one region per taxi), X^2..X^T relaxed as in the paper:
  the best integral orders any method could send under the paper's model (a MILP).
- :func:`best_continuation`: X^1 fixed to given orders, X^2..X^T optimal: the paper's value of
  those orders, so that orders from different methods compare on one objective (orders that
  break alpha^1, as rounded ones may, are scored all the same).
- :func:`brute_force_step_one`: every assignment of a T = 1 instance, for tests.

Sizes: the MILP is solved in seconds up to about N = 100, n = 16 and slows steeply after.
"""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np

from rhcsumo.control.rhc.instance import Instance, evaluate
from rhcsumo.control.rhc.lp import _swallow_highs_banner
from rhcsumo.errors import SolveError


def _paper_problem(
    instance: Instance, X1: np.ndarray | None, integral: bool, time_limit_s: float | None
) -> tuple[float, np.ndarray]:
    N, n, T = instance.N, instance.n, instance.T
    lo, hi = instance.targets()
    X = []
    for k in range(T):
        if k == 0 and X1 is not None:
            X.append(cp.Constant(np.asarray(X1, dtype=float)))
        else:
            X.append(cp.Variable((N, n), boolean=integral and k == 0, nonneg=not integral or k > 0))
    cons: list[cp.Constraint] = []
    objective: cp.Expression = 0
    Wx, Wy = instance.W[..., 0], instance.W[..., 1]
    for k in range(T):
        x = X[k]
        if not isinstance(x, cp.Constant):
            cons.append(cp.sum(x, axis=1) == 1)
            if integral and k == 0:
                cons.append(x >= 0)
        px = cp.sum(cp.multiply(Wx, x), axis=1)
        py = cp.sum(cp.multiply(Wy, x), axis=1)
        if k == 0:
            fx, fy = instance.P0[:, 0], instance.P0[:, 1]
        else:
            moved = X[k - 1] @ instance.C[k - 1]
            fx = cp.sum(cp.multiply(Wx, moved), axis=1)
            fy = cp.sum(cp.multiply(Wy, moved), axis=1)
        ex, ey, d = cp.Variable(N), cp.Variable(N), cp.Variable(N)
        cons += [ex >= fx - px, ex >= px - fx, ey >= fy - py, ey >= py - fy, d == ex + ey]
        if k > 0 or X1 is None:  # given orders are scored as they are, alpha or not
            cons.append(d <= instance.alpha[k])
        share = cp.sum(x, axis=0) / N
        t = cp.Variable(n)
        cons += [t >= share - lo[k], t >= hi[k] - share]
        objective = objective + cp.sum(t) + instance.beta[k] * cp.sum(d)
    problem = cp.Problem(cp.Minimize(objective), cons)
    _swallow_highs_banner()
    options: dict[str, object] = {}
    if time_limit_s is not None:
        options["time_limit"] = float(time_limit_s)
    problem.solve(solver=cp.HIGHS, highs_options=options)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise SolveError(f"the reference problem ended with status {problem.status!r}")
    plan = np.stack([np.asarray(x.value, dtype=float) for x in X])
    return float(problem.value), plan


def integer_optimum(
    instance: Instance, time_limit_s: float | None = None
) -> tuple[float, np.ndarray]:
    """The optimum of (opt2) with X^1 binary; returns (objective, plan (T, N, n))."""
    value, plan = _paper_problem(instance, None, True, time_limit_s)
    plan[0] = np.rint(plan[0])
    return value, plan


def best_continuation(instance: Instance, X1: np.ndarray) -> float:
    """The optimum of (opt2) with X^1 fixed to the orders ``X1`` (N, n)."""
    if instance.T == 1:
        return evaluate(instance, np.asarray(X1, dtype=float)[None]).objective
    value, _ = _paper_problem(instance, X1, False, None)
    return value


def brute_force_step_one(instance: Instance) -> tuple[float, np.ndarray]:
    """The integer optimum of a T = 1 instance by enumerating all n^N assignments."""
    if instance.T != 1:
        raise ValueError("brute force needs T = 1")
    N, n = instance.N, instance.n
    best_value, best = np.inf, np.zeros((N, n))
    for regions in itertools.product(range(n), repeat=N):
        X1 = np.zeros((N, n))
        X1[np.arange(N), regions] = 1.0
        e = evaluate(instance, X1[None])
        if e.alpha_violation > 1e-9:
            continue
        if e.objective < best_value:
            best_value, best = e.objective, X1
    return float(best_value), best
