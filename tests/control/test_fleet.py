"""The fleet's schedule in the loop, with the fake plant: taxis enter and leave when their
shifts say, a busy taxi finishes its trip first, a drop-off outside the network sends the taxi
out and back where its cab's trace is."""

from __future__ import annotations

import numpy as np
import pandas as pd

from rhcsumo.control.clock import Clock
from rhcsumo.control.fleet import FleetSchedule
from rhcsumo.control.loop import Controller
from rhcsumo.demand.fleet import SHIFT_COLUMNS, TraceFleet
from rhcsumo.output.recorder import Recorder
from rhcsumo.sim.fake import FakeSimulator
from rhcsumo.sim.states import TaxiState
from tests.control.test_loop import EDGE_XY, EDGES, PARTITION, Scripted, _context, _requests

INF = np.inf


def _fleet(shifts, places=None, intervals=None) -> TraceFleet:
    frame = pd.DataFrame(shifts, columns=SHIFT_COLUMNS)
    waiting = frame[frame["enter_s"] > frame["present_from_s"]]
    pending = pd.DataFrame(
        {
            "from_s": waiting["present_from_s"],
            "to_s": waiting["enter_s"],
            "occupied": waiting["occupied_at_entry"],
        }
    )
    first = frame.groupby("taxi").head(1)
    taxis = pd.DataFrame(
        {
            "trace_taxi": [f"cab{t}" for t in first["taxi"]],
            "edge": first["enter_edge"],
            "depart_s": first["enter_s"],
        }
    )
    intervals = (
        intervals
        if intervals is not None
        else pd.DataFrame(
            {"cab": frame["taxi"], "from_s": frame["present_from_s"], "to_s": frame["leave_s"]}
        )
    )
    empty = (np.zeros(0), np.zeros(0, dtype=np.int64))
    return TraceFleet(
        taxis, frame, intervals, places=places or [empty] * len(taxis), pending=pending
    )


def _run(fleet: TraceFleet, requests, dispatcher_script=None, end_s=400.0, outside=()):
    taxis = [f"t{i}" for i in range(len(fleet.taxis))]
    starts = [EDGES[e] for e in fleet.taxis["edge"]]
    sim = FakeSimulator(EDGES, EDGE_XY, taxis, starts, depart_s=list(fleet.taxis["depart_s"]))
    schedule = FleetSchedule(fleet, taxis, EDGES, np.full(10, 100.0), set(outside), 1.0)
    recorder = Recorder(requests, taxis, starts)
    d = Scripted(_context(taxis, starts), matches=dispatcher_script or {})
    clock = Clock(0.0, end_s, 1.0, 30.0, 300.0, 600.0)
    lengths = dict.fromkeys(EDGES, 100.0)
    Controller(
        clock, requests, PARTITION, 900.0, d, sim, recorder, schedule, edge_length_m=lengths
    ).run()
    return sim, schedule, recorder.tables(PARTITION.n, 300.0)


def test_taxis_enter_and_leave_with_their_shifts():
    # t0 works 0-100 on e0, then 200-inf on e5; t1 works 0-inf on e9
    fleet = _fleet(
        [
            (0, 0.0, 0.0, 0, 100.0, False),
            (0, 200.0, 200.0, 5, INF, False),
            (1, 0.0, 0.0, 9, INF, False),
        ]
    )
    sim, schedule, tables = _run(fleet, _requests([]))
    steps = tables["steps"].set_index("time_s")
    assert steps.loc[90.0, "in_service"] == 2 and steps.loc[120.0, "in_service"] == 1
    assert steps.loc[210.0, "in_service"] == 2
    assert steps.loc[120.0, "in_service_traces"] == 1 and steps.loc[210.0, "in_service_traces"] == 2
    assert sim.snapshot().edge[0] == "e5"  # back on its second shift's edge
    assert schedule.counts()["fleet_entries"] == 3 and schedule.counts()["fleet_exits"] == 1


def test_a_busy_taxi_finishes_its_trip_before_it_leaves():
    # t0's shift ends at 50, but at 30 it takes a request at x=300 to x=800 (arrives at 110)
    fleet = _fleet([(0, 0.0, 0.0, 0, 50.0, False)])
    requests = _requests([(10.0, 3, 8)])
    _, schedule, tables = _run(fleet, requests, {30.0: [("t0", "r0")]})
    request = tables["requests"].iloc[0]
    assert request["outcome"] == "delivered" and request["dropoff_s"] == 110.0
    steps = tables["steps"].set_index("time_s")
    assert steps.loc[90.0, "in_service"] == 1 and steps.loc[120.0, "in_service"] == 0
    assert schedule.counts()["fleet_exits_after_trip"] == 1
    assert tables["taxis"].iloc[0]["occupied_km"] == 0.5


def test_a_dropoff_outside_sends_the_taxi_out_and_back_where_its_cab_is():
    # t0's cab is in the area all window; its trace is on e2 from 60 s on
    places = [(np.array([0.0, 60.0]), np.array([0, 2]))]
    fleet = _fleet([(0, 0.0, 0.0, 0, INF, False)], places)
    requests = _requests([(10.0, 1, 9)])  # to x=900: "outside", at the network's boundary
    sim, schedule, tables = _run(fleet, requests, {30.0: [("t0", "r0")]}, outside={"r0"})
    # picks up at 40 (x=100), drops off at x=900 at 120, leaves, is back at 121 on e2
    assert tables["requests"].iloc[0]["dropoff_s"] == 120.0
    assert schedule.counts()["outside_dropoffs"] == 1 and schedule.counts()["outside_returns"] == 1
    final = sim.snapshot()
    assert final.state[0] == TaxiState.VACANT and final.edge[0] == "e2"
    assert final.xy[0].tolist() == EDGE_XY[2].tolist()
    # the km it drove are kept across its exit and return
    assert tables["taxis"].iloc[0]["occupied_km"] == 0.8


def test_a_taxi_entering_at_a_dropoff_counts_as_occupied_until_then():
    fleet = _fleet([(0, 0.0, 150.0, 4, INF, True), (1, 0.0, 0.0, 0, INF, False)])
    sim = FakeSimulator(EDGES, EDGE_XY, ["t0", "t1"], ["e4", "e0"], depart_s=[150.0, 0.0])
    schedule = FleetSchedule(fleet, ["t0", "t1"], EDGES, np.full(10, 100.0), set(), 1.0)
    sim.step()
    seen = schedule.apply(1.0, sim.snapshot(), sim)
    assert (seen.waiting, seen.waiting_occupied, seen.busy(), seen.in_service()) == (1, 1, 1, 2)
    for _ in range(150):
        sim.step()
    seen = schedule.apply(sim.time_s, sim.snapshot(), sim)
    assert (seen.waiting, seen.busy(), seen.in_service()) == (0, 0, 2)
    assert seen.state.tolist() == [TaxiState.VACANT, TaxiState.VACANT]
