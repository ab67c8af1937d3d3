"""The RHC loop: the paper's bookkeeping by hand, the dispatcher's rules on a fake fleet, and
repositioning in SUMO on the grid."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.config.dispatchers import RhcDispatcherConfig
from rhcsumo.control.dispatcher import DispatchContext, OpenRequest
from rhcsumo.control.rhc.bookkeeping import (
    demand_steps,
    draw_stations,
    expected_positions,
    mobility_steps,
    occupied_service,
    slot_demand,
    slots_ratio,
)
from rhcsumo.control.rhc.dispatcher import RhcDispatcher
from rhcsumo.demand.forecast import Forecast
from rhcsumo.errors import InfeasibleError, SolveError
from rhcsumo.network.regions import GridPartition
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot
from tests.conftest import GRID_RHC, run_cli, write_scenario

# ----------------------------------------------------------------------------- bookkeeping


def test_occupied_service_and_slot_demand_by_hand():
    # pd = (0.5, 0.3, 0.2), n_o = 7: r_o = ceil(3.5, 2.1, 1.4) = (4, 3, 2)
    pd_h1 = np.array([0.5, 0.3, 0.2])
    assert occupied_service(pd_h1, 7).tolist() == [4, 3, 2]
    assert occupied_service(pd_h1, 10).tolist() == [5, 3, 2]  # exact products are not bumped
    # r = r_hat - r_o = (10 - 4, 2 - 3, 6 - 2) = (6, -1 -> 0, 4)
    assert slot_demand(np.array([10.0, 2.0, 6.0]), pd_h1, 7).tolist() == [6, 0, 4]


def test_demand_steps_follow_the_papers_rule():
    # t1 = 3600, t2 = 600: H = 6. r_hat per hour: slot h holds h+1 in both regions.
    r_hat = np.array([[h + 1.0, 10 * (h + 1.0)] for h in range(24)])
    r = np.array([60.0, 6.0])  # the current slot's r (after r_o)
    assert slots_ratio(3600, 600) == 6
    # 17:20 is t2 slot h2 = 104 (0-based); steps end at 17:30, 17:40, 17:50, 18:00 (inside
    # the 17:00 slot, so r / H), then 18:10 and 18:20 (in the 18:00 slot: r_hat[18] / H)
    steps = demand_steps(r, r_hat, 104, 3600, 600, 6)
    assert steps[:4].tolist() == [[10.0, 1.0]] * 4
    assert steps[4:].tolist() == [[19 / 6, 190 / 6]] * 2
    # at 23:50 the second step ends at 00:10 the next day: slot 0 of the model
    late = demand_steps(r, r_hat, 143, 3600, 600, 2)
    assert late.tolist() == [[10.0, 1.0], [1 / 6, 10 / 6]]
    with pytest.raises(ValueError, match="must divide"):
        slots_ratio(3600, 700)


def test_mobility_steps_and_expected_positions():
    C = np.stack([np.eye(2) * (k + 1) for k in range(3)])  # distinguishable per slot
    steps = mobility_steps(C, 2, 3)  # C^1 of slot 2, C^2 of slot 3 -> wraps to 0
    assert steps[0].tolist() == (np.eye(2) * 3).tolist() and steps[1].tolist() == np.eye(2).tolist()
    assert mobility_steps(C, 0, 1).shape == (0, 2, 2)
    # taxi sent to region 1, which it leaves for region 0 with probability 0.25
    X1 = np.array([[0.0, 1.0]])
    C1 = np.array([[1.0, 0.0], [0.25, 0.75]])
    W = np.array([[[0.0, 0.0], [100.0, 40.0]]])
    assert expected_positions(X1, C1, W).tolist() == [[75.0, 30.0]]


def test_stations_are_edges_of_their_region_and_seeded():
    region_edges = [np.array([0, 1]), np.array([2]), np.array([], dtype=int)]
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]])
    a = draw_stations(np.random.default_rng(1), region_edges, xy, 50)
    assert set(a[:, 0]) <= {0, 1} and set(a[:, 1]) == {2}
    assert set(a[:, 2]) == {1}  # no edge: the edge nearest the centroid (x = 3.67) of all edges
    assert np.array_equal(a, draw_stations(np.random.default_rng(1), region_edges, xy, 50))


# ----------------------------------------------------------------------------- the dispatcher

# a 2 x 1 grid over [0, 2000] x [0, 1000]: region 0 west, region 1 east; one edge per 500 m
EDGE_XY = np.array([[250.0, 500.0], [750.0, 500.0], [1250.0, 500.0], [1750.0, 500.0]])
PARTITION = GridPartition(0, 0, 2000, 1000, rows=1, cols=2)


def _dispatcher(kind: str = "rhc", taxis: int = 4, **cfg) -> RhcDispatcher:
    n = 2
    r_hat = np.tile([0.0, 12.0], (24, 1))  # all demand in the east
    forecast = Forecast(
        r_hat=r_hat,
        r_lo=r_hat * 0.5,
        r_hi=r_hat * 1.5,
        pd=np.tile([0.5, 0.5], (24, 1)),
        C=np.broadcast_to(np.eye(n), (144, n, n)).copy(),
        slot_s=3600,
        mobility_slot_s=600,
    )
    context = DispatchContext(
        label="t",
        seed=1,
        begin_s=0.0,
        dispatch_period_s=600,
        matching_period_s=30,
        partition=PARTITION,
        region_edges=[np.array([0, 1]), np.array([2, 3])],
        edge_ids=("w0", "w1", "e0", "e1"),
        edge_xy=EDGE_XY,
        edge_length_m=np.full(4, 100.0),
        taxi_ids=tuple(f"x{i}" for i in range(taxis)),
        start_edges=("w0",) * taxis,
        forecast=forecast,
    )
    return RhcDispatcher(context, RhcDispatcherConfig(kind=kind, alpha_m=5000, **cfg))


def _tick(d: RhcDispatcher, now: float, fleet: FleetSnapshot, requests, plan: bool = True):
    """One matching tick as the loop makes it: (repositions, assignments)."""
    repositions = d.plan(now, fleet, requests) if plan else []
    moved = {order.taxi for order in repositions}
    return repositions, d.match(now, fleet, requests, moved)


def _fleet(state: list[int], xy: list[list[float]], t: float = 30.0) -> FleetSnapshot:
    n = len(state)
    return FleetSnapshot(
        time_s=t,
        ids=tuple(f"x{i}" for i in range(n)),
        state=np.array(state, dtype=np.int8),
        edge=("w0",) * n,
        xy=np.array(xy, dtype=float),
        odometer_m=np.zeros(n),
        speed_mps=np.zeros(n),
    )


def test_orders_go_only_to_vacant_taxis_once_per_step():
    d = _dispatcher()
    fleet = _fleet(
        [TaxiState.VACANT, TaxiState.OCCUPIED, TaxiState.VACANT, TaxiState.TO_PICKUP],
        [[250, 500], [300, 500], [260, 500], [700, 500]],
    )
    request = OpenRequest("res0", "r0", 0.0, (300.0, 500.0), 0)
    repositions, assignments = _tick(d, 30.0, fleet, [request])
    moved = [taxi for taxi, _, _ in repositions]
    # every vacant taxi is in the west and all demand is east: both are sent east
    assert sorted(moved) == ["x0", "x2"]
    assert {edge for _, edge, _ in repositions} <= {"e0", "e1"}
    assert assignments == []  # the only vacant taxis were just repositioned
    # the next matching tick within the same t2 makes no plan, and matches instead
    again = _tick(d, 60.0, fleet, [request], plan=False)
    assert again == ([], [("x2", "res0")])  # 40 m vs 50 m
    assert d.counts["steps"] == 1 and d.rows[0]["n_occupied"] == 2


def test_matching_prefers_a_taxi_in_the_requests_region():
    d = _dispatcher()
    fleet = _fleet([0, 0], [[990, 500], [1500, 500]])  # x0 west (nearer), x1 east
    east = OpenRequest("res0", "r0", 0.0, (1010.0, 500.0), 1)
    assert d.match(30.0, fleet, [east], set()) == [("x1", "res0")]
    # with no vacant taxi in its region, a request goes across regions only if allowed
    only_west = _fleet([0], [[990, 500]])
    assert d.match(60.0, only_west, [east], set()) == [("x0", "res0")]
    strict = _dispatcher(match_across_regions=False)
    assert strict.match(60.0, only_west, [east], set()) == []


def test_a_failed_solve_keeps_orders_and_is_counted(monkeypatch):
    d = _dispatcher()

    def fail(*args, **kwargs):
        raise SolveError("forced failure for the test")

    monkeypatch.setattr(d.planner.optimizer, "solve", fail)
    repositions = d.plan(30.0, _fleet([0, 0], [[250, 500], [260, 500]]))
    assert repositions == [] and d.counts["failed"] == 1
    assert d.summary()["rhc_failed"] == 1 and d.rows[0]["status"].startswith("failed")


def test_an_infeasible_step_keeps_orders_and_is_counted_as_infeasible(monkeypatch):
    # with every taxi in a region the LP is always feasible (staying costs nothing), so the
    # solver's proof of infeasibility is forced here
    d = _dispatcher()

    def infeasible(*args, **kwargs):
        raise InfeasibleError("forced infeasibility for the test")

    monkeypatch.setattr(d.planner.optimizer, "solve", infeasible)
    assert d.plan(30.0, _fleet([0, 0], [[250, 500], [260, 500]])) == []
    summary = d.summary()
    assert summary["rhc_failed"] == summary["rhc_failed_infeasible"] == 1
    assert d.planned_supply.tolist() == [2.0, 0.0]  # the plan's supply: the taxis as they are


def test_no_realtime_plans_ignore_positions_read_from_sumo():
    plans = []
    for xy in ([[250, 500], [260, 500]], [[1750, 500], [1800, 500]]):  # west, then east
        d = _dispatcher("rhc-no-realtime", taxis=2)
        first = d.plan(30.0, _fleet([0, 0], xy))
        second = d.plan(630.0, _fleet([0, 0], xy, t=630.0))
        plans.append((first, second, d.believed_xy.copy()))
    assert plans[0][0] == plans[1][0] and plans[0][1] == plans[1][1]
    assert np.array_equal(plans[0][2], plans[1][2])
    # from the start points (west) both are sent east; then they are believed east: no order
    assert len(plans[0][0]) == 2 and plans[0][1] == []
    # the real-time dispatcher does look: taxis already east get no order
    d = _dispatcher("rhc", taxis=2)
    assert d.plan(30.0, _fleet([0, 0], [[1750, 500], [1800, 500]])) == []


def test_robust_variant_uses_the_interval():
    fleet = _fleet([0, 0, 0], [[250, 500], [260, 500], [270, 500]])
    nominal, robust = _dispatcher("rhc"), _dispatcher("rhc-robust")
    nominal.plan(30.0, fleet)
    robust.plan(30.0, fleet)
    assert robust.rows[0]["status"] == "solved" and robust.rows[0]["moved"] == 3
    # the worst case over [0.5 r_hat, 1.5 r_hat] costs more than the nominal mismatch; the
    # orders are the same (the interval is symmetric about r_hat: see the README)
    assert robust.rows[0]["J_E"] > nominal.rows[0]["J_E"] + 0.01
    assert robust.rows[0]["predicted_supply"] == nominal.rows[0]["predicted_supply"]


# ----------------------------------------------------------------------------- SUMO, grid


@pytest.mark.slow
def test_repositioned_taxis_arrive_on_the_grid(tmp_path: Path):
    scenario = write_scenario(tmp_path, GRID_RHC + f"output: {{folder: {tmp_path}}}\n")
    done = run_cli("run", str(scenario), "--no-progress")
    assert done.returncode == 0, done.stderr
    run = next(tmp_path.glob("grid-rhc/*/rhc"))
    steps = pd.read_parquet(run / "rhc_steps.parquet")
    summary = json.loads((run / "summary.json").read_text())
    # all taxis start in region 3 and all demand is in region 0: the first plan moves them
    first = steps.iloc[0]
    assert first["status"] == "solved" and first["moved"] >= 10
    assert list(first["vacant_by_region"]) == [0, 0, 0, 12]
    # one period later most vacant taxis are in region 0: they arrived and stay in the fleet
    later = np.array(steps.iloc[1]["vacant_by_region"])
    assert later[0] >= 0.8 * later.sum() > 0
    assert summary["vacant_km"] > 5 and summary["rhc_failed"] == 0
    assert summary["rhc_moved_total"] >= first["moved"]


@pytest.mark.slow
def test_a_forced_solver_failure_in_sumo_falls_back_and_is_counted(tmp_path: Path):
    from tests.conftest import in_fresh_process
    from tests.sumo_checks import rhc_failure_experiment

    scenario = write_scenario(tmp_path, GRID_RHC)
    summary = in_fresh_process(rhc_failure_experiment, scenario, tmp_path / "run")
    assert summary["status"] == "completed"
    assert summary["rhc_failed"] == summary["rhc_steps"] >= 4 and summary["rhc_solved"] == 0
    assert summary["vacant_km"] < 1.0  # no taxi was ever sent anywhere
    assert summary["requests_served"] > 0  # matching went on
