"""The scalable method (rhcsumo.control.rhc.scalable): step 1 against brute force and the MILP,
later steps against the paper's integer optimum, the plan's invariants, errors, and the ways in
(planner, dispatcher config, ``solve --method scalable``, the size limits)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rhcsumo.control.rhc.instance import evaluate, make_instance, random_instance, save_instance
from rhcsumo.control.rhc.lp import Optimizer
from rhcsumo.control.rhc.reference import (
    best_continuation,
    brute_force_step_one,
    integer_optimum,
)
from rhcsumo.control.rhc.scalable import marginal_mismatch, solve_scalable
from rhcsumo.errors import InfeasibleError
from tests.conftest import run_cli
from tests.control.rhc.test_lp import tiny_instance


def _one_step(seed: int):
    """A tiny T = 1 instance (at most 3^6 assignments) with some taxis out of reach of some
    stations."""
    rng = np.random.default_rng(seed)
    N, n = int(rng.integers(1, 7)), int(rng.integers(2, 4))
    W = rng.uniform(0, 10, (N, n, 2))
    P0 = rng.uniform(0, 10, (N, 2))
    r = rng.integers(0, 6, (1, n)).astype(float)
    r[0, 0] += 1.0
    nearest = np.abs(W - P0[:, None, :]).sum(axis=2).min()
    alpha = max(nearest * 1.01, rng.uniform(4, 20))
    beta = rng.choice([0.0, 0.01, 0.05, 0.3])
    extra = {}
    if seed % 4 == 1:  # robust: an interval around r
        extra = {"R1": np.maximum(r - 1, 0), "R2": r + 1, "Rtilde": r.sum(axis=1)}
    return make_instance(P0, W, r, None, [alpha], [beta], **extra)


@pytest.mark.parametrize("seed", range(40))
def test_step_one_is_the_brute_force_integer_optimum(seed):
    instance = _one_step(seed)
    best, _ = brute_force_step_one(instance)
    if not np.isfinite(best):
        with pytest.raises(InfeasibleError, match="alpha"):
            solve_scalable(instance)
        return
    solution = solve_scalable(instance)
    assert solution.objective == pytest.approx(best, abs=1e-9)
    assert solution.telemetry.status == "optimal"
    assert solution.alpha_violation <= 1e-9


@pytest.mark.parametrize(("N", "n", "seed"), [(40, 9, 0), (60, 4, 1), (25, 16, 2)])
def test_step_one_is_the_milp_optimum(N, n, seed):
    instance = random_instance(np.random.default_rng(seed), N, n, 1)
    milp, _ = integer_optimum(instance)
    assert solve_scalable(instance).objective == pytest.approx(milp, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize(("N", "n", "T", "seed"), [(30, 4, 2, 0), (40, 9, 3, 1), (24, 9, 4, 2)])
def test_later_steps_come_close_to_the_integer_optimum(N, n, T, seed):
    instance = random_instance(np.random.default_rng(seed), N, n, T)
    milp, _ = integer_optimum(instance)
    ours = best_continuation(instance, solve_scalable(instance).X1_rounded)
    rounded = best_continuation(instance, Optimizer().solve(instance).X1_rounded)
    assert milp - 1e-7 <= ours <= 1.02 * milp  # a valid set of orders, within 2 %
    assert ours <= rounded + 1e-9  # and no worse than the paper's rounding here


def test_tiny_multi_step_instances_are_bounded_by_the_milp():
    for seed in range(12):
        instance = tiny_instance(seed)
        try:
            milp, _ = integer_optimum(instance)
        except Exception:  # infeasible: no taxi can reach any station within alpha
            with pytest.raises(InfeasibleError):
                solve_scalable(instance)
            continue
        solution = solve_scalable(instance)
        assert best_continuation(instance, solution.X1_rounded) >= milp - 1e-7


def test_the_plan_is_integral_in_step_one_and_stochastic_after():
    instance = random_instance(np.random.default_rng(5), 200, 16, 4, robust=True)
    solution = solve_scalable(instance)
    X1 = solution.X1_rounded
    assert set(np.unique(X1)) <= {0.0, 1.0} and (X1.sum(axis=1) == 1).all()
    assert np.array_equal(solution.X[0], X1)
    assert np.allclose(solution.X.sum(axis=2), 1.0) and (solution.X >= -1e-12).all()
    d1 = np.abs(instance.P0 - np.einsum("ij,ijc->ic", X1, instance.W)).sum(axis=1)
    assert (d1 <= instance.alpha[0] + 1e-9).all()
    assert solution.objective == pytest.approx(evaluate(instance, solution.X).objective)
    assert solution.telemetry.status in ("converged", "round_limit")
    assert solution.telemetry.iterations >= 1


@settings(max_examples=100, deadline=None)
@given(
    N=st.integers(1, 60),
    share=st.floats(0, 1.5, allow_nan=False),  # a robust target share can exceed 1
)
def test_the_three_arcs_price_every_count_exactly(N, share):
    caps, costs = marginal_mismatch(np.array([N * share]), N)
    # the cheapest way to route y units through the three parallel arcs, arc by arc (convex)
    order = np.argsort(costs[0], kind="stable")
    for y in range(N + 1):
        left, total = y, 0.0
        for a in order:
            take = min(left, caps[0, a])
            total += take * costs[0, a]
            left -= take
        assert left == 0
        assert total == pytest.approx(abs(y / N - share) - share, abs=1e-12)


def test_a_taxi_out_of_reach_is_named():
    instance = make_instance(
        [[0.0, 0.0], [50.0, 0.0]],
        [[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]],
        [[1.0, 1.0]],
        None,
        [2.0],
        [0.1],
    )
    with pytest.raises(InfeasibleError, match="taxi 1: nearest station 49"):
        solve_scalable(instance)


def test_the_dispatcher_sends_orders_with_the_scalable_method():
    from rhcsumo.sim.states import TaxiState
    from tests.control.rhc.test_dispatcher import _dispatcher, _fleet, _tick

    d = _dispatcher(method="scalable")
    fleet = _fleet(
        [TaxiState.VACANT, TaxiState.OCCUPIED, TaxiState.VACANT, TaxiState.TO_PICKUP],
        [[250, 500], [300, 500], [260, 500], [700, 500]],
    )
    repositions, _ = _tick(d, 30.0, fleet, [])
    # every vacant taxi is in the west and all demand is east: both are sent east
    assert sorted(taxi for taxi, _, _ in repositions) == ["x0", "x2"]
    assert {edge for _, edge, _ in repositions} <= {"e0", "e1"}
    assert d.rows[0]["status"] == "solved" and d.rows[0]["rounding_loss_step1"] == 0.0


def test_the_planner_refuses_an_unknown_method():
    from rhcsumo.control.rhc.planner import RhcPlanner

    with pytest.raises(
        ValueError, match="unknown RHC method 'fast'; choose one of exact, scalable"
    ):
        RhcPlanner(
            "rhc",
            None,
            np.eye(2)[None],
            600.0,
            np.zeros((1, 2, 2)),
            np.zeros((1, 2)),
            lambda xy: np.zeros(len(xy), np.int64),
            1.0,
            1.0,
            1,
            method="fast",
        )


def test_solve_command_with_the_scalable_method(tmp_path):
    instance = random_instance(np.random.default_rng(3), 50, 9, 3)
    path = tmp_path / "instance.npz"
    save_instance(path, instance)
    out = tmp_path / "result.npz"
    done = run_cli("solve", str(path), "--out", str(out), "--method", "scalable")
    assert done.returncode == 0, done.stderr
    assert "scalable" in done.stdout and "rounds" in done.stdout
    with np.load(out) as result:
        X1 = result["X1_rounded"]
        assert X1.shape == (50, 9) and set(np.unique(X1)) <= {0.0, 1.0}
        assert result["X"].shape == (3, 50, 9)
        # the plan's steps 2..T under the paper's model cost at least the best continuation
        assert float(result["objective"]) >= best_continuation(instance, X1) - 1e-7


def test_sizes_the_exact_lp_refuses_are_left_to_the_scalable_method():
    from rhcsumo.config.limits import MAX_LP_VARIABLES
    from rhcsumo.control.rhc.lp import DispatchLP
    from rhcsumo.errors import SolveError

    with pytest.raises(SolveError, match="use the scalable method"):
        DispatchLP(MAX_LP_VARIABLES // 40 + 8, 20, 2)
