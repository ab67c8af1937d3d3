"""The loop with the fake plant (no SUMO): orders reach the simulator, taxis get where they
were sent, kilometres go to the right state, refusals and abandonment are counted."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.config.dispatchers import RhcDispatcherConfig
from rhcsumo.control.clock import Clock
from rhcsumo.control.dispatcher import (
    Assignment,
    BaseDispatcher,
    DispatchContext,
    Reposition,
)
from rhcsumo.control.loop import REQUEST_COLUMNS, Controller
from rhcsumo.control.rhc.dispatcher import RhcDispatcher
from rhcsumo.demand.forecast import Forecast
from rhcsumo.network.regions import GridPartition
from rhcsumo.output.recorder import Recorder
from rhcsumo.sim.fake import FakeSimulator
from rhcsumo.sim.states import TaxiState

# ten edges on a line, 100 m apart (midpoints at x = 0, 100, ..., 900); west | east at x = 450
EDGES = tuple(f"e{i}" for i in range(10))
EDGE_XY = np.array([[100.0 * i, 0.0] for i in range(10)])
PARTITION = GridPartition(-50, -50, 950, 50, rows=1, cols=2)
REGION_EDGES = [np.arange(5), np.arange(5, 10)]


def _requests(rows: list[tuple[float, int, int]]) -> pd.DataFrame:
    """Requests (time, origin edge index, destination edge index)."""
    frame = pd.DataFrame(
        {
            "request_id": [f"r{i}" for i in range(len(rows))],
            "time_s": [float(t) for t, _, _ in rows],
            "origin_edge": [EDGES[o] for _, o, _ in rows],
            "origin_pos_m": [50.0] * len(rows),
            "destination_edge": [EDGES[d] for _, _, d in rows],
            "origin_x": [EDGE_XY[o, 0] for _, o, _ in rows],
            "origin_y": [0.0] * len(rows),
            "origin_region": [int(PARTITION.region_of(EDGE_XY[[o]])[0]) for _, o, _ in rows],
        }
    )
    return frame[REQUEST_COLUMNS]


def _context(taxis: list[str], starts: list[str], forecast=None) -> DispatchContext:
    return DispatchContext(
        label="t",
        seed=1,
        begin_s=0.0,
        dispatch_period_s=300,
        matching_period_s=30,
        partition=PARTITION,
        region_edges=REGION_EDGES,
        edge_ids=EDGES,
        edge_xy=EDGE_XY,
        edge_length_m=np.full(10, 100.0),
        taxi_ids=tuple(taxis),
        start_edges=tuple(starts),
        forecast=forecast,
    )


def _run(
    dispatcher,
    taxis,
    starts,
    requests,
    end_s=300.0,
    depart_s=0.0,
    max_wait_s=900.0,
    intercept=False,
    forecast=None,
):
    sim = FakeSimulator(EDGES, EDGE_XY, taxis, starts, depart_s=depart_s, speed_mps=10.0)
    recorder = Recorder(requests, taxis, starts)
    clock = Clock(0.0, end_s, 1.0, 30.0, 300.0, 60.0)
    Controller(
        clock,
        requests,
        PARTITION,
        max_wait_s,
        dispatcher,
        sim,
        recorder,
        forecast=forecast,
        intercept_repositioning=intercept,
        edge_xy=dict(zip(EDGES, EDGE_XY, strict=True)),
        edge_length_m=dict.fromkeys(EDGES, 100.0),
    ).run()
    return sim, recorder, recorder.tables(PARTITION.n, 300.0)


def _forecast(requests_per_hour: list[float]) -> Forecast:
    """Hourly demand per region all day, half of it for the occupied taxis, taxis that stay."""
    n = len(requests_per_hour)
    r_hat = np.tile(requests_per_hour, (24, 1))
    return Forecast(
        r_hat=r_hat,
        r_lo=r_hat,
        r_hi=r_hat,
        pd=np.full((24, n), 1.0 / n),
        C=np.broadcast_to(np.eye(n), (288, n, n)).copy(),
        slot_s=3600,
        mobility_slot_s=300,
    )


class Scripted(BaseDispatcher):
    """Gives the orders of a script: {time: (repositions, assignments by request id)}."""

    def __init__(self, context, plans=None, matches=None):
        super().__init__(context)
        self.plans = plans or {}
        self.matches = matches or {}
        self.calls: list[tuple[str, float]] = []

    def plan(self, now_s, fleet, open_requests):
        self.calls.append(("plan", now_s))
        return self.plans.get(now_s, [])

    def match(self, now_s, fleet, open_requests, repositioned):
        self.calls.append(("match", now_s))
        by_request = {r.request_id: r.reservation_id for r in open_requests}
        return [
            Assignment(taxi, by_request.get(rid, rid)) for taxi, rid in self.matches.get(now_s, [])
        ]


def test_the_loop_plans_on_t2_ticks_and_matches_on_matching_ticks():
    d = Scripted(_context(["a"], ["e0"]))
    _, _, tables = _run(d, ["a"], ["e0"], _requests([]), end_s=700.0)
    plans = [t for kind, t in d.calls if kind == "plan"]
    matches = [t for kind, t in d.calls if kind == "match"]
    assert plans == [30.0, 300.0, 600.0]  # the first matching tick of each 300 s slot
    assert matches == [30.0 * k for k in range(1, 24)]
    assert d.calls.index(("plan", 300.0)) + 1 == d.calls.index(("match", 300.0))
    assert tables["slots"]["start_s"].drop_duplicates().tolist() == [0.0, 300.0, 600.0]
    assert tables["steps"]["time_s"].tolist() == matches


def test_a_taxi_dispatched_while_repositioning_splits_its_km():
    # a is sent from x=0 to x=900 at t=30; at t=60 (x=300) it takes a request at x=500 that
    # goes to x=200: 300 m vacant, 200 m to the pickup, 300 m occupied
    context = _context(["a"], ["e0"])
    d = Scripted(
        context,
        plans={30.0: [Reposition("a", "e9", 50.0)]},
        matches={60.0: [("a", "r0")]},
    )
    sim, _, tables = _run(d, ["a"], ["e0"], _requests([(40.0, 5, 2)]), intercept=True)
    taxi = tables["taxis"].iloc[0]
    assert taxi["vacant_km"] == pytest.approx(0.3)
    assert taxi["to_pickup_km"] == pytest.approx(0.2)
    assert taxi["occupied_km"] == pytest.approx(0.3)
    request = tables["requests"].iloc[0]
    assert request["outcome"] == "delivered"
    assert request["pickup_s"] == 80.0 and request["dropoff_s"] == 110.0
    assert sim.arrivals == []  # intercepted: it never reached e9
    assert sim.snapshot().edge[0] == "e2"
    order = tables["repositions"].iloc[0]
    assert order["outcome"] == "intercepted" and order["ended_s"] == 60.0
    assert order["km"] == pytest.approx(0.3) and order["target_region"] == 1


def test_a_taxi_under_way_is_not_matched_until_it_reaches_its_station():
    # a is sent from x=0 to x=900 (90 s at 10 m/s) at t=30; a request at x=500 appears at 40 s.
    # The loop does not offer a while it drives, and refuses an assignment of it regardless.
    context = _context(["a"], ["e0"])
    d = Scripted(
        context,
        plans={30.0: [Reposition("a", "e9", 50.0)]},
        matches={60.0: [("a", "r0")], 150.0: [("a", "r0")]},
    )
    seen: list[tuple[float, set]] = []
    match = d.match

    def recording_match(now_s, fleet, open_requests, repositioned):
        seen.append((now_s, set(repositioned)))
        return match(now_s, fleet, open_requests, repositioned)

    d.match = recording_match
    sim, rec, tables = _run(d, ["a"], ["e0"], _requests([(40.0, 5, 2)]))
    assert dict(seen)[60.0] == {"a"} and dict(seen)[150.0] == set()
    assert [a.time_s for a in sim.arrivals] == [120.0]
    assert rec.refusals == {"under_way": 1}  # the assignment at 60 s
    order = tables["repositions"].iloc[0]
    assert order["outcome"] == "arrived" and order["ended_s"] == 120.0
    assert order["km"] == pytest.approx(0.9)
    assert tables["requests"].iloc[0]["assigned_s"] == 151.0  # seen at the next poll
    steps = tables["steps"].set_index("time_s")
    assert steps.loc[60.0, "under_way"] == 1 and steps.loc[150.0, "under_way"] == 0


def test_orders_refused_are_counted_by_reason():
    context = _context(["a", "b", "late"], ["e0", "e1", "e2"])
    d = Scripted(
        context,
        plans={30.0: [Reposition("late", "e9", 50.0), Reposition("a", "nowhere", 0.0)]},
        matches={30.0: [("b", "r0")], 60.0: [("b", "r0"), ("a", "no-such-reservation")]},
    )
    # 'late' enters at 500 s; b takes r0 at 30 s, so giving r0 again at 60 s is refused
    _, rec, _ = _run(
        d,
        ["a", "b", "late"],
        ["e0", "e1", "e2"],
        _requests([(10.0, 3, 4)]),
        depart_s=[0.0, 0.0, 500.0],
    )
    # the gate refuses them all before the simulator sees them: late is not in service yet,
    # nowhere is no edge, r0 is no longer open at 60 s, no-such-reservation never was
    assert rec.refusals == {"taxi_not_vacant": 1, "unknown_edge": 1, "reservation_not_open": 2}
    assert rec.orders_refused == 4


def test_a_request_waiting_too_long_is_abandoned_and_counted():
    d = Scripted(_context(["a"], ["e0"]))  # never assigns
    _, rec, tables = _run(d, ["a"], ["e0"], _requests([(5.0, 3, 4)]), max_wait_s=60.0)
    request = tables["requests"].iloc[0]
    assert request["outcome"] == "abandoned" and request["abandoned_s"] == 90.0  # waited 85 s
    assert tables["steps"]["abandoned_total"].iloc[-1] == 1 and rec.abandoned == 1
    assert not request["abandoned_assigned"]


def test_an_assigned_request_waiting_too_long_is_abandoned_and_its_taxi_released():
    # a at x=0 is given a request at x=900 at 30 s: 90 s away, but the passenger gives up after
    # 60 s (at the 90 s tick); a is vacant again where it is and serves the next request
    d = Scripted(_context(["a"], ["e0"]), matches={30.0: [("a", "r0")], 120.0: [("a", "r1")]})
    _, rec, tables = _run(
        d, ["a"], ["e0"], _requests([(5.0, 9, 4), (100.0, 5, 6)]), max_wait_s=60.0
    )
    first, second = tables["requests"].iloc[0], tables["requests"].iloc[1]
    assert first["outcome"] == "abandoned" and first["abandoned_s"] == 90.0
    assert first["abandoned_assigned"] and first["assigned_s"] == 31.0
    assert second["outcome"] == "delivered" and second["assigned_s"] == 121.0
    assert rec.abandoned_assigned == 1
    # the released taxi drove 600 m towards x=900 (to-pickup), then 100 m back to x=500
    assert tables["taxis"].iloc[0]["to_pickup_km"] == pytest.approx(0.6 + 0.1)


def test_rhc_orders_go_to_each_taxis_own_station_and_arrive():
    forecast = _forecast([0.0, 12.0])  # all demand in the east
    taxis, starts = ["a", "b", "c"], ["e0", "e1", "e2"]
    context = _context(taxis, starts, forecast)
    d = RhcDispatcher(context, RhcDispatcherConfig(kind="rhc", alpha_m=5000))
    sent: list[Reposition] = []
    plan = d.plan

    def recording_plan(now_s, fleet, open_requests=None):
        orders = plan(now_s, fleet, open_requests)
        sent.extend(orders)
        return orders

    d.plan = recording_plan
    sim, _, tables = _run(d, taxis, starts, _requests([]), end_s=600.0, forecast=forecast)
    assert sorted(o.taxi for o in sent) == taxis  # all three sent east, once
    for order in sent:
        i = taxis.index(order.taxi)
        assert order.edge == EDGES[d.stations[i, 1]]  # this taxi's own station in the east
    assert sorted((a.taxi, a.edge) for a in sim.arrivals) == sorted((o.taxi, o.edge) for o in sent)
    final = sim.snapshot()
    assert (PARTITION.region_of(final.xy) == 1).all()
    assert (final.state == TaxiState.VACANT).all()
    # every metre was driven vacant, and the odometers add up to the km recorded
    assert tables["taxis"]["vacant_km"].sum() == pytest.approx(final.odometer_m.sum() / 1000)
    assert tables["slots"].query("start_s == 300")["vacant"].tolist() == [0, 3]
    # the plan's forms: all three planned east against an r^1 all in the east
    slot0 = tables["slots"].query("slot == 0")
    assert slot0["plan_supply"].tolist() == [0.0, 3.0]
    assert slot0["after_supply"].tolist() == [0.0, 3.0]  # under way, counted at their targets
    assert slot0["vacant"].tolist() == [3, 0]  # at the slot's first step, before the orders
    assert slot0["mismatch_plan_predicted"].iloc[0] == pytest.approx(0.0)
    assert slot0["mismatch_start_predicted"].iloc[0] == pytest.approx(2.0)
    # the loop's r^1 is the one the RHC planned on
    steps = d.tables()["rhc_steps"]
    assert slot0["predicted"].tolist() == pytest.approx(steps["predicted_requests"].iloc[0])
    assert steps["J_E1_rounded"].iloc[0] == pytest.approx(0.0)
    # the time average lies between: the taxis cross the border during the slot
    mean = slot0["mean_supply"].to_numpy()
    assert 0 < mean[1] < 3 and mean.sum() == pytest.approx(3.0)
    assert (tables["repositions"]["outcome"] == "arrived").all()
    since = tables["steps"].query("slot == 0")["since_plan_s"]
    assert since.iloc[0] == 0.0 and since.is_monotonic_increasing


def test_a_taxi_that_stays_in_its_region_is_not_charged_a_distance():
    # all demand in the west, where the taxis are: staying costs nothing, so nothing is sent
    forecast = _forecast([12.0, 0.0])
    taxis, starts = ["a", "b"], ["e0", "e3"]
    d = RhcDispatcher(_context(taxis, starts, forecast), RhcDispatcherConfig(kind="rhc"))
    _, _, tables = _run(d, taxis, starts, _requests([]), end_s=300.0, forecast=forecast)
    assert tables["repositions"].empty
    step = d.tables()["rhc_steps"].iloc[0]
    assert step["moved"] == 0
    assert step["J_D_km"] == pytest.approx(0.0, abs=1e-6)
    assert step["J_D_km_rounded"] == pytest.approx(0.0, abs=1e-6)
    assert step["rounding_loss"] == pytest.approx(0.0, abs=1e-6)


def test_the_tick_at_the_windows_end_belongs_to_no_slot():
    d = Scripted(_context(["a"], ["e0"]))
    _, _, tables = _run(d, ["a"], ["e0"], _requests([]), end_s=600.0)
    steps = tables["steps"].set_index("time_s")
    assert steps.loc[570.0, "slot"] == 1 and steps.loc[570.0, "since_plan_s"] == 270.0
    assert steps.loc[600.0, "slot"] == -1  # [300, 600) is the last slot
    assert tables["slots"]["slot"].max() == 1


@pytest.mark.slow
@pytest.mark.parametrize("label", ["cruise", "rhc"])
def test_reading_taxis_only_at_events_loses_no_metre(tmp_path: Path, label: str):
    """The harness reads a taxi's odometer only at ticks and when its state changes or it
    starts a stop: its kilometres by state, requests and ticks are those of reading every taxi
    at every step (cruise: taxis always driving; rhc: repositioning)."""
    from tests.conftest import GRID_RHC, in_fresh_process, write_scenario
    from tests.sumo_checks import grid_run

    text = GRID_RHC.replace(
        "dispatchers: [{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
        "dispatchers: [{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}, {kind: cruise}]",
    )
    scenario = write_scenario(tmp_path, text)
    for mode in ("events", "polling"):
        in_fresh_process(grid_run, scenario, tmp_path / mode, label, mode == "polling")
    events, polling = tmp_path / "events", tmp_path / "polling"
    taxis = pd.read_parquet(events / "taxis.parquet")
    reference = pd.read_parquet(polling / "taxis.parquet")
    for column in ("vacant_km", "to_pickup_km", "occupied_km"):
        assert np.allclose(taxis[column], reference[column], rtol=0, atol=1e-9), column
    assert taxis["idle_km"].sum() > 1.0
    for table in ("requests", "slots"):
        assert pd.read_parquet(events / f"{table}.parquet").equals(
            pd.read_parquet(polling / f"{table}.parquet")
        ), table
    steps = pd.read_parquet(events / "steps.parquet")
    steps_reference = pd.read_parquet(polling / "steps.parquet")
    assert np.allclose(steps["idle_km_total"], steps_reference["idle_km_total"], atol=1e-9)
    orders = pd.read_parquet(events / "repositions.parquet")
    orders_reference = pd.read_parquet(polling / "repositions.parquet")
    assert orders["outcome"].tolist() == orders_reference["outcome"].tolist()
