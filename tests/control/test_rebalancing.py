"""``mcf`` rebalancing (rhcsumo.control.rebalancing): the target, the region flows against the
transport LP, the taxis chosen against brute force, the dispatcher on a fake fleet, a grid run."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rhcsumo.control.rebalancing import choose_taxis, desired_counts, rebalancing_flows
from tests.conftest import GRID_RHC, run_cli, write_scenario


@settings(max_examples=100, deadline=None)
@given(
    total=st.integers(0, 500),
    weights=st.lists(st.floats(0, 100, allow_nan=False), min_size=1, max_size=12).filter(
        lambda w: sum(w) > 0
    ),
)
def test_the_target_splits_the_fleet_by_the_forecast(total, weights):
    out = desired_counts(total, np.array(weights))
    exact = total * np.array(weights) / sum(weights)
    assert out.sum() == total and (out >= 0).all()
    assert (np.abs(out - exact) < 1 + 1e-9).all()


def _transport_optimum(counts, desired, D, max_move):
    """The LP of moving the surplus to the deficits (what can move within max_move)."""
    n = len(counts)
    surplus, deficit = np.maximum(counts - desired, 0), np.maximum(desired - counts, 0)
    allowed = [(a, b) for a in range(n) for b in range(n) if surplus[a] and deficit[b]]
    allowed = [(a, b) for a, b in allowed if max_move is None or D[a, b] <= max_move]
    stay_cost = D.max() + 1
    # variables: flows on allowed pairs, then what stays in each surplus region
    c = [D[a, b] for a, b in allowed] + [stay_cost] * n
    A_eq = np.zeros((n, len(c)))
    for v, (a, _) in enumerate(allowed):
        A_eq[a, v] = 1
    A_eq[np.arange(n), len(allowed) + np.arange(n)] = 1
    A_ub = np.zeros((n, len(c)))
    for v, (_, b) in enumerate(allowed):
        A_ub[b, v] = 1
    result = linprog(c, A_ub=A_ub, b_ub=deficit, A_eq=A_eq, b_eq=surplus, method="highs")
    moved = sum(result.x[v] for v in range(len(allowed)))
    return sum(D[a, b] * result.x[v] for v, (a, b) in enumerate(allowed)), moved


@pytest.mark.parametrize("seed", range(25))
def test_the_flows_are_the_least_distance_transport(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    centre = rng.uniform(0, 5000, (n, 2))
    D = np.abs(centre[:, None] - centre[None]).sum(axis=2)
    counts = rng.integers(0, 12, n)
    desired = desired_counts(int(counts.sum()), rng.uniform(0, 1, n) + 0.01)
    max_move = None if seed % 2 else float(np.median(D))
    F = rebalancing_flows(counts, desired, D, max_move)
    assert (F >= 0).all() and np.all(np.diag(F) == 0)
    surplus, deficit = np.maximum(counts - desired, 0), np.maximum(desired - counts, 0)
    assert (F.sum(axis=1) <= surplus).all() and (F.sum(axis=0) <= deficit).all()
    if max_move is not None:
        assert (D[F > 0] <= max_move).all()
    else:  # everything can move: the target is met exactly
        assert np.array_equal(counts - F.sum(axis=1) + F.sum(axis=0), desired)
    cost, moved = _transport_optimum(counts, desired, D, max_move)
    assert F.sum() == pytest.approx(moved)
    assert (D * F).sum() == pytest.approx(cost, abs=1e-2)  # the flow's distances are in mm


@pytest.mark.parametrize("seed", range(15))
def test_the_taxis_that_leave_are_the_cheapest_assignment(seed):
    rng = np.random.default_rng(seed)
    n, N = 3, int(rng.integers(2, 7))
    region = rng.integers(-1, n, N)
    cost = rng.uniform(0, 100, (N, n))
    counts = np.bincount(region[region >= 0], minlength=n)
    F = np.zeros((n, n), np.int64)
    for src in range(n):  # send up to two taxis of each region elsewhere
        k = min(counts[src], 2)
        for _ in range(k):
            F[src, int(rng.choice([m for m in range(n) if m != src]))] += 1
    moves = choose_taxis(F, region, cost)
    got = np.zeros_like(F)
    for i, m in moves:
        assert region[i] >= 0
        got[region[i], m] += 1
    assert np.array_equal(got, F)
    # brute force over which taxi of each region goes where
    best = np.inf
    inside = [i for i in range(N) if region[i] >= 0]
    for targets in itertools.product(range(n), repeat=len(inside)):
        made = np.zeros_like(F)
        value = 0.0
        for i, m in zip(inside, targets, strict=True):
            if m != region[i]:
                made[region[i], m] += 1
                value += cost[i, m]
        if np.array_equal(made, F):
            best = min(best, value)
    assert sum(cost[i, m] for i, m in moves) == pytest.approx(best, abs=1e-2)


def _mcf(taxis: int = 4, **cfg):
    from rhcsumo.config.dispatchers import McfDispatcherConfig
    from rhcsumo.control.rebalancing import McfDispatcher
    from tests.control.rhc.test_dispatcher import _dispatcher

    context = _dispatcher(taxis=taxis).context  # two regions, all demand in the east
    return McfDispatcher.from_config(McfDispatcherConfig(kind="mcf", **cfg), context)


def test_the_dispatcher_moves_vacant_taxis_toward_the_demand():
    from rhcsumo.sim.states import TaxiState
    from tests.control.rhc.test_dispatcher import _fleet

    d = _mcf()
    fleet = _fleet(
        [TaxiState.VACANT, TaxiState.OCCUPIED, TaxiState.VACANT, TaxiState.TO_PICKUP],
        [[250, 500], [300, 500], [260, 500], [700, 500]],
    )
    orders = d.plan(30.0, fleet, [])
    assert sorted(o.taxi for o in orders) == ["x0", "x2"]
    assert {o.edge for o in orders} <= {"e0", "e1"}
    row = d.rows[-1]
    assert row["desired_by_region"] == [0, 2] and row["moved"] == 2 and row["sent_km"] > 0
    assert d.summary()["mcf_moved_total"] == 2
    # a move longer than max_move_m is not made
    assert _mcf(max_move_m=10.0).plan(30.0, fleet, []) == []


def test_mcf_needs_a_forecast():
    import dataclasses

    from rhcsumo.config.dispatchers import McfDispatcherConfig
    from rhcsumo.control.rebalancing import McfDispatcher
    from tests.control.rhc.test_dispatcher import _dispatcher

    context = dataclasses.replace(_dispatcher().context, forecast=None)
    with pytest.raises(ValueError, match="mcf needs a demand forecast"):
        McfDispatcher.from_config(McfDispatcherConfig(kind="mcf"), context)


def test_mcf_rebalances_on_the_grid(tmp_path: Path):
    text = GRID_RHC.replace(
        "dispatchers: [{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
        "dispatchers: [{kind: mcf}]",
    )
    scenario = write_scenario(tmp_path, text + f"output: {{folder: {tmp_path}}}\n")
    done = run_cli("run", str(scenario), "--no-progress")
    assert done.returncode == 0, done.stderr
    run = next(tmp_path.glob("grid-rhc/*/mcf"))
    steps = pd.read_parquet(run / "mcf_steps.parquet")
    summary = json.loads((run / "summary.json").read_text())
    # all taxis start in region 3 and all demand is in region 0: the first step moves them all
    first = steps.iloc[0]
    assert list(first["vacant_by_region"]) == [0, 0, 0, 12]
    assert list(first["desired_by_region"]) == [12, 0, 0, 0] and first["moved"] == 12
    later = np.array(steps.iloc[1]["vacant_by_region"])
    assert later[0] >= 0.8 * later.sum() > 0
    assert summary["mcf_moved_total"] >= 12 and summary["vacant_km"] > 5
