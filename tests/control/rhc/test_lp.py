"""The dispatch LP (rhcsumo.control.rhc): hand-worked optimum, brute force, Theorem 1, the beta
trade-off, two solvers against each other, padding, errors and the ``solve`` command."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rhcsumo.control.rhc.instance import (
    evaluate,
    load_instance,
    make_instance,
    mismatch,
    random_instance,
    round_rows,
    save_instance,
)
from rhcsumo.control.rhc.lp import DispatchLP, Optimizer, capacity_for
from rhcsumo.errors import InfeasibleError, InstanceError, SolveError, SolverLimitError
from tests.conftest import run_cli

# Two taxis, two regions. Both taxis stand at (0, 0); every taxi's station is (0, 0) in region 0
# and (1, 0) in region 1.
HAND_W = np.array([[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]])
HAND_P0 = np.zeros((2, 2))


def hand_instance(beta: float, alpha: float, steps: int = 1, unit: float = 1.0):
    r = [[1.0, 1.0], [1.0, 3.0]][:steps]
    C = np.array([np.eye(2)] * (steps - 1)) if steps > 1 else None
    return make_instance(
        HAND_P0 * unit,
        HAND_W * unit,
        r,
        C,
        np.full(steps, alpha * unit),
        np.full(steps, beta / unit),
    )


def solve(instance, solver: str = "clarabel", capacity: int | None = None):
    lp = DispatchLP(capacity or instance.N, instance.n, instance.T, solver=solver)
    return lp.solve(instance)


def test_problem_is_dpp():
    assert DispatchLP(7, 3, 3).is_dpp()
    assert DispatchLP(250, 4, 2).is_dpp()  # several parameter chunks


# Worked by hand. Let x_i be taxi i's weight on region 1 (so X_i = (1 - x_i, x_i)) and s = x1 + x2.
# Step 1: the share of region 1 is s/2 against the target 1/2, so
#   J_E = |(1 - s/2) - 1/2| + |s/2 - 1/2| = |1 - s|,   d_i >= |0 - x_i| + |0 - 0| = x_i,
#   J = |1 - s| + beta * s  with 0 <= x_i <= alpha.
# - beta = 0.3, alpha = 2: J falls with slope -0.7 until s = 1 and then rises: J* = 0.3 at s = 1.
# - beta = 0.3, alpha = 0.4: s <= 0.8, so x1 = x2 = 0.4 and J* = 0.2 + 0.24 = 0.44. Rounding
#   sends both taxis to region 0 (0.6 > 0.4): J_E = 1, no distance, so the rounded plan costs 1.
# - beta = 2: moving costs more than it saves: J* = 1 at s = 0.
@pytest.mark.parametrize(
    ("beta", "alpha", "optimum", "j_e", "j_d"),
    [(0.3, 2.0, 0.3, 0.0, 1.0), (0.3, 0.4, 0.44, 0.2, 0.8), (2.0, 2.0, 1.0, 1.0, 0.0)],
)
def test_hand_worked_one_step(beta, alpha, optimum, j_e, j_d):
    sol = solve(hand_instance(beta, alpha))
    assert sol.objective == pytest.approx(optimum, abs=1e-7)
    assert sol.J_E == pytest.approx(j_e, abs=1e-6)
    assert sol.J_D == pytest.approx(j_d, abs=1e-6)
    assert np.allclose(sol.X.sum(axis=2), 1.0)
    if alpha == 0.4:
        assert np.allclose(sol.X[0, :, 1], 0.4, atol=1e-6)
        assert np.array_equal(sol.X1_rounded, [[1, 0], [1, 0]])
        assert sol.objective_rounded == pytest.approx(1.0)
        assert sol.alpha_violation == 0.0


# Two steps, C^1 = I (a taxi stays where it was sent), step-2 demand (1, 3): target share 3/4 for
# region 1. With s_k = the sum of the taxis' weights on region 1 in step k,
#   J_E = |1 - s1| + |s2 - 1.5|,   J_D >= s1 + |s2 - s1|  (equality is reachable),
#   J = |1 - s1| + |s2 - 1.5| + 0.3 (s1 + |s2 - s1|).
# At s1 = 1, s2 = 1.5: J = 0.3 * 1.5 = 0.45. Moving s2 away costs 1 - 0.3 > 0 per unit; moving s1
# up costs 1 + 0.3 - 0.3 > 0 and down saves 0.3 but costs 1: so J* = 0.45.
def test_hand_worked_two_steps_and_units():
    sol = solve(hand_instance(0.3, 2.0, steps=2))
    assert sol.objective == pytest.approx(0.45, abs=1e-7)
    assert sol.X[0, :, 1].sum() == pytest.approx(1.0, abs=1e-5)
    assert sol.X[1, :, 1].sum() == pytest.approx(1.5, abs=1e-5)
    # The same city in metres (positions and alpha x 1000, beta / 1000): the same optimum.
    in_metres = solve(hand_instance(0.3, 2.0, steps=2, unit=1000.0))
    assert in_metres.objective == pytest.approx(0.45, abs=1e-7)
    assert in_metres.J_D == pytest.approx(1000.0 * sol.J_D, rel=1e-5)


def binary_plans(big_n: int, n: int, steps: int):
    """Every integral plan: each taxi in each step sent to one region."""
    eye = np.eye(n)
    for choice in itertools.product(range(n), repeat=big_n * steps):
        yield eye[np.array(choice).reshape(steps, big_n)]


def tiny_instance(seed: int):
    rng = np.random.default_rng(seed)
    big_n, n, steps = int(rng.integers(1, 5)), int(rng.integers(2, 4)), int(rng.integers(1, 3))
    if big_n * steps > 6:  # keep n^(N T) <= 3^6 plans
        big_n = 6 // steps
    W = rng.uniform(0, 10, (big_n, n, 2))
    P0 = rng.uniform(0, 10, (big_n, 2))
    r = rng.integers(0, 6, (steps, n)).astype(float)
    r[:, 0] += 1.0
    C = rng.dirichlet(np.ones(n), (steps - 1, n))
    alpha = rng.uniform(4, 20, steps)
    beta = rng.choice([0.0, 0.01, 0.05, 0.3], steps)
    if seed % 3 == 0:
        # Taxis standing at one of their stations, moving dearer than any mismatch, and taxis
        # that stay put (C = I): the optimum is to stay, an integral vertex.
        P0 = W[np.arange(big_n), rng.integers(0, n, big_n)]
        C = np.array([np.eye(n)] * (steps - 1)).reshape(steps - 1, n, n)
        beta = np.full(steps, 5.0)
    return make_instance(P0, W, r, C, alpha, beta)


def test_lp_bounds_the_brute_force_binary_optimum():
    integral_cases = infeasible_cases = 0
    for seed in range(30):
        instance = tiny_instance(seed)
        best = np.inf
        for plan in binary_plans(instance.N, instance.n, instance.T):
            ev = evaluate(instance, plan)
            if ev.alpha_violation == 0.0:
                best = min(best, ev.objective)
        try:
            sol = solve(instance)
        except InfeasibleError:
            # Integral plans are points of the relaxation: none of them can be feasible.
            assert best == np.inf, f"seed {seed}"
            infeasible_cases += 1
            continue
        # The relaxation can only do better than every integral plan ...
        assert sol.objective <= best + 1e-7, f"seed {seed}"
        # ... and the rounded plan, when it respects alpha, is one of them.
        if sol.alpha_violation == 0.0:
            assert sol.objective_rounded >= best - 1e-9, f"seed {seed}"
        # When the LP optimum is itself integral it is the integer optimum.
        if np.all(np.minimum(sol.X, 1.0 - sol.X) < 1e-6):
            integral_cases += 1
            assert sol.objective == pytest.approx(best, abs=1e-6), f"seed {seed}"
    assert integral_cases >= 3  # the equality branch was exercised
    assert infeasible_cases < 10


def endpoint_max(instance, X):
    """max over every combination of interval endpoints of sum_k ||1'X^k/N - r^k/Rtilde^k||_1."""
    share = X.sum(axis=1) / instance.N
    total = 0.0
    for k in range(instance.T):
        ends = np.stack([instance.R1[k], instance.R2[k]]) / instance.Rtilde[k]
        total += max(
            np.abs(share[k] - ends[list(pick), np.arange(instance.n)]).sum()
            for pick in itertools.product((0, 1), repeat=instance.n)
        )
    return total


def test_theorem_1_robust_objective_is_the_worst_endpoint():
    rng = np.random.default_rng(7)
    for _ in range(20):
        instance = random_instance(rng, 5, 3, 2, robust=True)
        X = rng.dirichlet(np.ones(instance.n), (instance.T, instance.N))
        assert mismatch(instance, X).sum() == pytest.approx(endpoint_max(instance, X), rel=1e-12)
    # The LP's slack form gives the same value at its own optimum.
    instance = random_instance(np.random.default_rng(8), 12, 3, 3, robust=True, beta=1e-4)
    sol = solve(instance)
    weighted = float((instance.beta * sol.d.sum(axis=1)).sum())
    assert sol.objective == pytest.approx(endpoint_max(instance, sol.X) + weighted, rel=1e-6)
    assert sol.J_E == pytest.approx(endpoint_max(instance, sol.X), rel=1e-6)


def test_robust_with_point_intervals_equals_nominal():
    nominal = random_instance(np.random.default_rng(3), 30, 4, 3, beta=2e-4)
    robust = make_instance(
        nominal.P0, nominal.W, nominal.r, nominal.C, nominal.alpha, nominal.beta,
        R1=nominal.r, R2=nominal.r, Rtilde=nominal.r.sum(axis=1),
    )  # fmt: skip
    assert robust.robust
    assert solve(robust).objective == pytest.approx(solve(nominal).objective, rel=1e-7)


def test_wider_intervals_cost_more():
    base = random_instance(np.random.default_rng(4), 30, 4, 2, robust=True, beta=1e-4)
    wider = make_instance(
        base.P0, base.W, base.r, base.C, base.alpha, base.beta,
        R1=np.maximum(base.R1 - 2.0, 0.0), R2=base.R2 + 2.0, Rtilde=base.Rtilde,
    )  # fmt: skip
    assert solve(wider).objective > solve(base).objective + 1e-6


def test_beta_trades_mismatch_for_distance():
    base = random_instance(np.random.default_rng(11), 60, 4, 3)
    j_e, j_d = [], []
    for beta in (0.0, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3):
        instance = make_instance(base.P0, base.W, base.r, base.C, base.alpha, np.full(base.T, beta))
        sol = solve(instance)
        j_e.append(sol.J_E)
        j_d.append(sol.J_D)
    assert all(b >= a - 1e-6 for a, b in itertools.pairwise(j_e)), j_e
    assert all(b <= a * (1 + 1e-6) + 1e-3 for a, b in itertools.pairwise(j_d)), j_d
    assert j_e[-1] > j_e[0] + 0.1 and j_d[-1] < 0.5 * j_d[0]  # the trade-off is not flat


@pytest.mark.parametrize("robust", [False, True])
def test_clarabel_and_highs_agree(robust):
    instance = random_instance(np.random.default_rng(5), 40, 4, 3, robust=robust)
    clarabel, highs = solve(instance, "clarabel"), solve(instance, "highs")
    assert clarabel.objective == pytest.approx(highs.objective, rel=1e-5)
    assert clarabel.telemetry.solver == "clarabel" and highs.telemetry.solver == "highs"
    assert highs.telemetry.status == "optimal"


def test_padding_rows_change_nothing():
    instance = random_instance(np.random.default_rng(6), 23, 4, 3, robust=True)
    exact, padded = solve(instance), solve(instance, capacity=131)
    assert padded.telemetry.capacity == 131
    assert padded.objective == pytest.approx(exact.objective, rel=1e-6)
    assert padded.X.shape == (3, 23, 4)


def test_telemetry_and_resolve_by_parameters():
    lp = DispatchLP(30, 4, 3)
    first = lp.solve(random_instance(np.random.default_rng(1), 30, 4, 3))
    second = lp.solve(random_instance(np.random.default_rng(2), 25, 4, 3))
    assert first.telemetry.first_solve and not second.telemetry.first_solve
    assert first.telemetry.iterations > 0 and second.telemetry.solve_time_s > 0
    assert second.telemetry.compile_time_s < first.telemetry.compile_time_s
    assert second.X.shape == (3, 25, 4)
    assert first.objective == pytest.approx(first.J_E + 1e-4 * first.J_D, rel=1e-6)


def test_optimizer_reuses_problems_within_padding():
    opt = Optimizer(max_cached=2)
    a = opt.problem_for(100, 4, 2)
    assert opt.problem_for(95, 4, 2) is a  # 95 <= capacity <= 1.25 * 95
    assert opt.problem_for(100, 4, 3) is not a  # another horizon
    b = opt.problem_for(300, 4, 2)
    assert opt.cached_shapes == [(112, 4, 3), (304, 4, 2)]  # the least recently used dropped
    assert (a.capacity, b.capacity) == (112, 304)
    sol = opt.solve(random_instance(np.random.default_rng(0), 290, 4, 2))
    assert sol.telemetry.capacity == b.capacity and sol.X.shape[1] == 290


@pytest.mark.parametrize("big_n", [1, 7, 8, 79, 81, 100, 500, 1000, 4321])
def test_capacity_for(big_n):
    cap = capacity_for(big_n)
    assert cap >= big_n and cap % 8 == 0
    assert cap <= max(1.1 * big_n + 8, big_n + 8)


def test_rounding_takes_the_largest_entry():
    rounded = round_rows(np.array([[0.2, 0.5, 0.3], [0.5, 0.5, 0.0], [0.0, 0.1, 0.9]]))
    assert np.array_equal(rounded, [[0, 1, 0], [1, 0, 0], [0, 0, 1]])


def test_infeasible_names_step_sizes_and_cause(monkeypatch):
    instance = random_instance(np.random.default_rng(0), 20, 4, 2, alpha_m=50.0)
    calls: list[bool] = []
    real = DispatchLP._solve_quietly

    def counted(self, time_limit_s, fast):
        calls.append(fast)
        real(self, time_limit_s, fast)

    monkeypatch.setattr(DispatchLP, "_solve_quietly", counted)
    with pytest.raises(InfeasibleError) as err:
        DispatchLP(20, 4, 2).solve(instance, label="t=3600 s")
    assert calls == [True]  # a proof of infeasibility is not solved again
    message = str(err.value)
    assert message.startswith("t=3600 s: ")
    assert "N=20 vacant taxis, n=4 regions, T=2 steps" in message
    assert "alpha^1 too small for 20 taxi(s)" in message
    assert "\n" not in message


def test_time_limit_raises_limit_error():
    instance = random_instance(np.random.default_rng(0), 200, 9, 3)
    with pytest.raises(SolverLimitError, match="time limit"):
        DispatchLP(200, 9, 3).solve(instance, time_limit_s=1e-4)


def test_instance_that_does_not_fit():
    with pytest.raises(SolveError, match="does not fit"):
        DispatchLP(5, 4, 2).solve(random_instance(np.random.default_rng(0), 6, 4, 2))


GOOD = {
    "P0": np.zeros((2, 2)),
    "W": HAND_W,
    "r": np.array([[1.0, 1.0], [1.0, 3.0]]),
    "C": np.array([np.eye(2)]),
    "alpha": np.array([2.0, 2.0]),
    "beta": np.array([0.3, 0.3]),
}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"P0": np.zeros((2, 3))}, "P0 must have shape (N, 2)"),
        ({"W": np.zeros((3, 2, 2))}, "W must have shape (N, n, 2) = (2, n, 2)"),
        ({"r": np.array([[1.0, -1.0], [1.0, 3.0]])}, "r has negative demand"),
        ({"r": np.array([[0.0, 0.0], [1.0, 3.0]])}, "r sums to 0 at step 1"),
        ({"r": np.ones((2, 3))}, "r must have shape (2, 2)"),
        ({"C": np.array([[[0.5, 0.4], [0.0, 1.0]]])}, "row 0 of C[0] (C^1) sums to 0.9"),
        ({"C": np.array([[[1.5, -0.5], [0.0, 1.0]]])}, "C has negative entries"),
        ({"C": np.ones((2, 2, 2)) / 2}, "C must have shape (1, 2, 2)"),
        ({"C": None}, "C is required when T > 1"),
        ({"alpha": np.array([1.0, -1.0])}, "alpha must be >= 0"),
        ({"alpha": np.ones(3)}, "alpha must have shape (2,)"),
        ({"beta": np.array([np.nan, 0.3])}, "beta contains NaN"),
        (
            {"R1": np.ones((2, 2))},
            "the robust form needs R1, R2 and Rtilde; missing ['R2', 'Rtilde']",
        ),
        (
            {"R1": np.full((2, 2), 3.0), "R2": np.ones((2, 2)), "Rtilde": np.ones(2)},
            "R1 must be <= R2; at step 1, region 0: 3.0 > 1.0",
        ),
        (
            {"R1": np.ones((2, 2)), "R2": np.ones((2, 2)), "Rtilde": np.zeros(2)},
            "Rtilde must be > 0",
        ),
    ],
)
def test_malformed_instance(change, message):
    with pytest.raises(InstanceError) as err:
        make_instance(**(GOOD | change))
    assert message in str(err.value)


def test_alpha_per_taxi():
    per_taxi = make_instance(**(GOOD | {"alpha": np.array([[2.0, 0.1], [2.0, 2.0]])}))
    assert per_taxi.alpha.shape == (2, 2)
    sol = solve(per_taxi)
    assert sol.X[0, 1, 1] <= 0.1 + 1e-6  # taxi 1 may move at most 0.1 in step 1


def test_solve_command_on_a_hand_written_instance(tmp_path):
    # As the README shows: the two-step instance above, written with numpy.savez.
    instance_file = tmp_path / "hand.npz"
    np.savez(instance_file, **GOOD)
    out = tmp_path / "result.npz"
    done = run_cli("solve", str(instance_file), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "optimal" in done.stdout and "objective 0.45" in done.stdout
    with np.load(out) as result:
        assert result["X"].shape == (2, 2, 2) and result["d"].shape == (2, 2)
        assert float(result["objective"]) == pytest.approx(0.45, abs=1e-7)
        assert str(result["status"]) == "optimal"
        assert result["X1_rounded"].shape == (2, 2)
        assert float(result["solve_time_s"]) > 0
        for key in ("objective_rounded", "J_E", "J_D", "alpha_violation", "iterations"):
            assert key in result.files


def test_solve_command_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, **{k: v for k, v in GOOD.items() if k != "C"})
    done = run_cli("solve", str(bad), "--out", str(tmp_path / "r.npz"), "--solver", "highs")
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert f"{bad}: missing array(s) C" in done.stderr
    assert not (tmp_path / "r.npz").exists()


def test_instance_file_round_trip(tmp_path):
    instance = random_instance(np.random.default_rng(9), 6, 3, 2, robust=True)
    save_instance(tmp_path / "i.npz", instance)
    again = load_instance(tmp_path / "i.npz")
    assert again.robust and np.array_equal(again.W, instance.W)
    np.savez(tmp_path / "extra.npz", **GOOD, gamma=np.ones(1))
    with pytest.raises(InstanceError, match="unknown array"):
        load_instance(tmp_path / "extra.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(InstanceError, match=r"not a (readable )?\.npz"):
        load_instance(tmp_path / "junk.npz")
    with pytest.raises(InstanceError, match="no such instance file"):
        load_instance(tmp_path / "missing.npz")


def test_failed_fast_solve_is_retried_with_safe_settings(monkeypatch):
    import cvxpy as cp

    instance = random_instance(np.random.default_rng(12), 15, 4, 2)
    expected = solve(instance).objective
    lp = DispatchLP(15, 4, 2)
    calls: list[bool] = []
    real = DispatchLP._solve_quietly

    def flaky(self, time_limit_s, fast):
        calls.append(fast)
        if fast:
            raise cp.error.SolverError("numerical trouble")
        real(self, time_limit_s, fast)

    monkeypatch.setattr(DispatchLP, "_solve_quietly", flaky)
    assert lp.solve(instance).objective == pytest.approx(expected, rel=1e-7)
    assert calls == [True, False]

    def broken(self, time_limit_s, fast):
        raise cp.error.SolverError("numerical trouble")

    monkeypatch.setattr(DispatchLP, "_solve_quietly", broken)
    with pytest.raises(SolveError, match=r"clarabel solver failed .*numerical trouble"):
        lp.solve(instance, label="t=0 s")
