"""The baselines: ``cruise`` hails only taxis near a request and records each hail, and what
SUMO does with each baseline's vacant taxis (``idle_algorithm``); then both on the grid in SUMO:
parked taxis drive no vacant km, cruising ones do and serve hails within reach."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.control.baselines import HAIL_COLUMNS, CruiseDispatcher, NearestVacantDispatcher
from rhcsumo.control.dispatcher import Assignment, BaseDispatcher, DispatchContext, OpenRequest
from rhcsumo.network.regions import GridPartition
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot
from tests.conftest import SMOKE, run_cli

EDGES = ("e0", "e1")
CONTEXT = DispatchContext(
    label="cruise",
    seed=1,
    begin_s=0.0,
    dispatch_period_s=300,
    matching_period_s=30,
    partition=GridPartition(-50, -50, 950, 50, rows=1, cols=1),
    region_edges=[np.arange(2)],
    edge_ids=EDGES,
    edge_xy=np.array([[0.0, 0.0], [900.0, 0.0]]),
    edge_length_m=np.full(2, 100.0),
    taxi_ids=("a", "b", "c", "d"),
    start_edges=("e0", "e0", "e1", "e1"),
)


def _fleet(states: list[int], x: list[float]) -> FleetSnapshot:
    n = len(states)
    return FleetSnapshot(
        time_s=60.0,
        ids=CONTEXT.taxi_ids,
        state=np.array(states, dtype=np.int8),
        edge=("e0",) * n,
        xy=np.array([[v, 0.0] for v in x]),
        odometer_m=np.zeros(n),
        speed_mps=np.full(n, 8.0),
    )


def _request(i: int, x: float) -> OpenRequest:
    return OpenRequest(f"res{i}", f"r{i}", 10.0 * i, (x, 0.0), 0)


def test_cruise_hails_the_nearest_vacant_taxi_in_reach_and_records_it():
    vacant, busy = TaxiState.VACANT, TaxiState.OCCUPIED
    # a (x=0) vacant, b (x=100) occupied, c (x=600) vacant, d (x=380) vacant but sent away
    fleet = _fleet([vacant, busy, vacant, vacant], [0.0, 100.0, 600.0, 380.0])
    requests = [_request(0, 400.0), _request(1, 150.0), _request(2, 720.0), _request(3, 50.0)]
    cruise = CruiseDispatcher(CONTEXT, hail_radius_m=200.0)
    assert cruise.plan(60.0, fleet, requests) == []  # nothing is ever repositioned
    orders = cruise.match(60.0, fleet, requests, repositioned={"d"})
    # r0 (x=400): c is 200 m away (d, 20 m, was repositioned in this tick); r1 (x=150): a,
    # 150 m; r2 (x=720): c is taken, a is 720 m away: r2 waits; r3 (x=50): a is taken
    assert orders == [Assignment("c", "res0"), Assignment("a", "res1")]
    hails = cruise.tables()["hails"]
    assert hails.values.tolist() == [
        [60.0, "c", 600.0, 0.0, "res0", "r0", 200.0],
        [60.0, "a", 0.0, 0.0, "res1", "r1", 150.0],
    ]
    assert list(hails.columns) == HAIL_COLUMNS
    assert cruise.summary() == {"hails_total": 2}


def test_no_hail_without_a_request_or_a_vacant_taxi():
    cruise = CruiseDispatcher(CONTEXT, hail_radius_m=200.0)
    busy = TaxiState.TO_PICKUP
    assert cruise.match(30.0, _fleet([busy] * 4, [0.0] * 4), [_request(0, 0.0)], set()) == []
    assert cruise.match(30.0, _fleet([TaxiState.VACANT] * 4, [0.0] * 4), [], set()) == []
    hails = cruise.tables()["hails"]
    assert hails.empty and list(hails.columns) == HAIL_COLUMNS
    with pytest.raises(ValueError, match=r"hail_radius_m must be > 0 \(got 0\)"):
        CruiseDispatcher(CONTEXT, hail_radius_m=0)


def test_vacant_taxis_cruise_only_under_cruise():
    assert BaseDispatcher.idle_algorithm == "stop"
    assert NearestVacantDispatcher(CONTEXT).idle_algorithm == "stop"
    assert CruiseDispatcher(CONTEXT, hail_radius_m=200.0).idle_algorithm == "randomCircling"


# ----------------------------------------------------------------------------- SUMO, grid


@pytest.mark.slow
def test_cruising_taxis_drive_while_vacant_and_serve_hails_in_reach(tmp_path: Path):
    # the smoke scenario (an hour, 30 taxis, ~600 requests) with both baselines, same inputs
    done = run_cli(
        "run",
        str(SMOKE),
        "--no-progress",
        "--jobs",
        "1",
        "--set",
        "dispatchers=[{kind: nearest}, {kind: cruise}]",
        "--set",
        f"output.folder={tmp_path}",
    )
    assert done.returncode == 0, done.stdout + done.stderr
    folder = next(tmp_path.glob("grid-smoke/*"))
    nearest, cruise = folder / "nearest", folder / "cruise"
    summary = {}
    for run, idle in ((nearest, "stop"), (cruise, "randomCircling")):
        summary[run.name] = json.loads((run / "summary.json").read_text())
        assert summary[run.name]["status"] == "completed"
        params = ET.parse(run / "fleet.rou.xml").getroot().iter("param")
        assert {p.get("key"): p.get("value") for p in params}["device.taxi.idle-algorithm"] == idle
    # parked taxis drive no vacant km; cruising ones do, and none was repositioned
    assert summary["nearest"]["vacant_km"] < 1.0
    assert summary["cruise"]["vacant_km"] > 50.0
    assert pd.read_parquet(cruise / "steps.parquet")["repositioned_now"].sum() == 0
    # they serve most requests, each one hailed once, by a taxi within 200 m of the pickup
    requests = pd.read_parquet(cruise / "requests.parquet").set_index("request_id")
    hails = pd.read_parquet(cruise / "hails.parquet")
    served = requests.index[requests["outcome"].isin(["onboard", "delivered"])]
    assert len(served) > 0.6 * len(requests)
    assert hails["request_id"].is_unique and set(served) <= set(hails["request_id"])
    pickup = requests.loc[hails["request_id"], ["origin_x", "origin_y"]].to_numpy()
    reach = np.hypot(*(pickup - hails[["taxi_x", "taxi_y"]].to_numpy()).T)
    assert reach == pytest.approx(hails["distance_m"].to_numpy())
    assert (reach <= 200.0).all()
    assert (hails["time_s"].to_numpy() >= requests.loc[hails["request_id"], "time_s"]).all()
    assert summary["cruise"]["hails_total"] == len(hails)
