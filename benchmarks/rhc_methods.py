"""The two RHC methods side by side: step time against N, and the optimality gap of the orders.

    python benchmarks/rhc_methods.py --times      # one step's wall time against N, both methods
    python benchmarks/rhc_methods.py --gap        # the gap table (minutes: it solves MILPs)

Instances come from ``rhcsumo.control.rhc.instance.random_instance``. The step time is the
whole ``solve`` call (the exact method's re-solve after a first compile, which is reported too).

The gap compares the orders X^1 that each method sends, on the paper's objective: each X^1 is
scored by :func:`~rhcsumo.control.rhc.reference.best_continuation` (the paper's problem with
X^1 fixed and X^2..X^T optimal), against the exact integer optimum of step 1 (the paper's problem
with X^1 binary, a MILP: ``integer_optimum``) and the relaxed LP's optimum (a lower bound). Gaps
are ``(value - MILP) / MILP``. Prints Markdown tables; asserts nothing.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np

from rhcsumo.control.rhc.instance import make_instance, random_instance
from rhcsumo.control.rhc.lp import DispatchLP, Optimizer
from rhcsumo.control.rhc.reference import best_continuation, integer_optimum
from rhcsumo.control.rhc.scalable import solve_scalable
from rhcsumo.errors import SolveError


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def lp_benchmark(rng: np.random.Generator, N: int, n: int, T: int):
    """``random_instance``'s defaults, as in benchmarks/rhc_solve.py: an 8 km city, alpha 8 km,
    beta 1e-4 per metre, taxis anywhere and stations uniform in their regions."""
    return random_instance(rng, N, n, T)


def city(rng: np.random.Generator, N: int, n: int, T: int, side_m: float = 20000.0):
    """A 20 km square city: alpha 6 km a move, beta 1e-5 per metre (10 km of idle driving weigh
    as much as the whole fleet in the wrong place). As in the planner, a taxi's station in its own
    region is where it stands (staying costs no distance)."""
    base = random_instance(rng, N, n, T, side_m=side_m, alpha_m=6000.0, beta=1e-5)
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    cell = np.array([side_m / cols, side_m / rows])
    col, row = (np.minimum(base.P0 // cell, [cols - 1, rows - 1]).astype(int)).T
    own = col + cols * row
    W = base.W.copy()
    inside = np.flatnonzero(own < n)
    W[inside, own[inside]] = base.P0[inside]
    return make_instance(base.P0, W, base.r, base.C if T > 1 else None, base.alpha[:, 0], base.beta)


def _row(N: int, n: int, T: int, method: str, solve, instances: list) -> None:
    """One method's first solve (the exact LP compiles in it) and median re-solve."""
    start = time.perf_counter()
    solve(instances[0])
    first = time.perf_counter() - start
    walls = []
    for instance in instances[1:]:
        start = time.perf_counter()
        solve(instance)
        walls.append(time.perf_counter() - start)
    print(
        f"| {N:,} | {n} | {T} | {method} | {first:.2f} | {statistics.median(walls):.2f} "
        f"| {peak_rss_mb():.0f} |",
        flush=True,
    )


def times(sizes: list[tuple[int, int, int]], repeats: int, exact_max_vars: int) -> None:
    print("| N | n | T | method | first step s | median step s | peak RSS MB |")
    print("|---|---|---|---|---|---|---|")
    for N, n, T in sizes:
        rng = np.random.default_rng(N + n + T)
        instances = [city(rng, N, n, T) for _ in range(repeats + 1)]
        _row(N, n, T, "scalable", solve_scalable, instances)
        if N * n * T > exact_max_vars:
            print(f"| {N:,} | {n} | {T} | exact | (not run: N n T > {exact_max_vars:,}) | | |")
            continue
        # the planner's optimizer: it compiles in the first solve and re-solves after
        _row(N, n, T, "exact", Optimizer().solve, instances)


def gap(sizes: list[tuple[int, int, int]], seeds: int, milp_limit_s: float, family: str) -> None:
    make = city if family == "city" else lp_benchmark
    print(f"\ninstances: {make.__doc__.split(chr(10))[0]}\n")
    print(
        "| N | n | T | seed | relaxed LP | MILP (X^1 integer) | scalable | exact rounded "
        "| scalable gap | rounded gap | rounded epsilon | MILP s | scalable s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    gaps: dict[str, list[float]] = {"scalable": [], "rounded": []}
    for N, n, T in sizes:
        for seed in range(seeds):
            instance = make(np.random.default_rng(1000 * seed + N + n + T), N, n, T)
            relaxed = DispatchLP(N, n, T).solve(instance)
            start = time.perf_counter()
            scalable = solve_scalable(instance)
            scalable_s = time.perf_counter() - start
            ours = best_continuation(instance, scalable.X1_rounded)
            rounded = best_continuation(instance, relaxed.X1_rounded)
            start = time.perf_counter()
            try:
                milp, _ = integer_optimum(instance, time_limit_s=milp_limit_s)
                milp_text = f"{milp:.4f}"
            except SolveError as exc:  # the MILP did not finish in time: no gap
                milp, milp_text = float("nan"), f"({type(exc).__name__})"
            milp_s = time.perf_counter() - start
            g_ours, g_rounded = (ours - milp) / milp, (rounded - milp) / milp
            if np.isfinite(milp):
                gaps["scalable"].append(g_ours)
                gaps["rounded"].append(g_rounded)
            print(
                f"| {N} | {n} | {T} | {seed} | {relaxed.objective:.4f} | {milp_text} "
                f"| {ours:.4f} | {rounded:.4f} | {100 * g_ours:.2f} % | {100 * g_rounded:.1f} % "
                f"| {relaxed.alpha_violation:.3g} | {milp_s:.1f} | {scalable_s:.2f} |",
                flush=True,
            )
    for name, values in gaps.items():
        if values:
            print(
                f"\n{name}: gap to the MILP mean {100 * np.mean(values):.2f} %, "
                f"max {100 * np.max(values):.2f} % over {len(values)} instances"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--times", action="store_true")
    parser.add_argument("--gap", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--milp-limit", type=float, default=300.0)
    parser.add_argument("--exact-max-vars", type=int, default=130_000)
    parser.add_argument(
        "--instances",
        choices=("city", "lp-benchmark"),
        default="city",
        help="city: own-region station where the taxi stands (as in a run); lp-benchmark: "
        "random_instance's defaults",
    )
    args = parser.parse_args()
    if args.times or not args.gap:
        times(
            [
                (500, 16, 4),
                (2000, 16, 4),
                (1000, 100, 4),
                (3000, 100, 4),
                (10000, 100, 4),
                (20000, 100, 4),
            ],
            args.repeats,
            args.exact_max_vars,
        )
    if args.gap:
        gap(
            [
                (50, 9, 1),
                (300, 16, 1),
                (1000, 16, 1),
                (50, 9, 2),
                (100, 16, 2),
                (50, 9, 4),
                (100, 16, 4),
            ],
            args.seeds,
            args.milp_limit,
            args.instances,
        )


if __name__ == "__main__":
    main()
