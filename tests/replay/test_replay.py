"""A small replay: two taxis, one request, one hour, every distance by hand (no SUMO, no traces)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.config.replay import ReplayScenario
from rhcsumo.demand.forecast import Forecast
from rhcsumo.demand.history import KM_PER_DEG_LON
from rhcsumo.demand.replay import local_midnight
from rhcsumo.network.regions.grid import GridPartition
from rhcsumo.replay.day import replay_day, trace_states
from rhcsumo.replay.run import historical_method, replay_method

DATE = "2008-05-20"
BOX = [-122.50, 37.70, -122.30, 37.80]
GRID = GridPartition(*BOX, rows=1, cols=2)  # west of -122.40 is region 0, east region 1
M = local_midnight(DATE)
A0 = (-122.45, 37.75)  # cab a waits here, vacant
B0 = (-122.43, 37.77)  # cab b waits here, then drives to P
P = (-122.44, 37.75)  # the pickup at 17:10
D = (-122.35, 37.75)  # the drop-off at 17:20 (east)


def region_of(p):
    return GRID.region_of(p, clip=False)


def _records() -> pd.DataFrame:
    rows = []
    for s in range(60900, 72060, 60):  # 16:55 to 20:00, every minute
        rows.append(("a", M + s, A0[1], A0[0], 0))
        if s < 61800:
            lon, lat, occ = B0[0], B0[1], 0
        elif s < 62400:  # occupied 17:10 to 17:19, driving east
            f = (s - 61800) / 600
            lon, lat, occ = P[0] + f * (D[0] - P[0]), P[1], 1
        else:
            lon, lat, occ = D[0], D[1], 0
        rows.append(("b", M + s, lat, lon, occ))
    frame = pd.DataFrame(rows, columns=["taxi", "time", "lat", "lon", "occupied"])
    frame["taxi"] = frame["taxi"].astype("category")
    frame["occupied"] = frame["occupied"].astype(np.int8)
    return frame.sort_values(["taxi", "time"], kind="stable").reset_index(drop=True)


def _scenario(**dispatcher) -> ReplayScenario:
    return ReplayScenario.model_validate(
        {
            "name": "tiny",
            "regions": {"grid": [1, 2], "bbox": BOX},
            "dispatch": {"period_s": 600},
            "history": {"traces": "traces", "slot_s": 3600},
            "replay": {"dates": [DATE], "begin_s": 61200, "end_s": 64800, "speed_kmh": 20},
            "dispatchers": [{"kind": "historical"}, dispatcher],
        },
        context={"base_dir": Path(".")},
    )


def _forecast(east_only: bool = True) -> Forecast:
    r = np.tile([0.0, 6.0] if east_only else [3.0, 3.0], (24, 1))
    return Forecast(r, r, r, np.full((24, 2), 0.5), np.tile(np.eye(2), (144, 1, 1)), 3600, 600)


@pytest.fixture(scope="module")
def day():
    return replay_day(_records(), DATE, 61200, 64800, region_of, 600)


def test_the_day_has_the_shifts_and_the_one_request(day):
    assert day.cabs == ["a", "b"] and len(day.shifts) == 2
    assert not day.shifts["occupied"].any() and (day.shifts["from_s"] == 61200).all()
    req = day.requests.iloc[0]
    assert len(day.requests) == 1 and req["time_s"] == 61800 and req["region"] == 0
    assert req["duration_s"] == 600 and req["dest_region"] == 1
    # the traces' vacant driving: b's pair from B0 to P (0.01 + 0.02 degree)
    assert day.vacant_pairs["deg"].sum() == pytest.approx(0.03)


def test_the_traces_state_at_each_tick(day):
    vacant, busy = trace_states(_records(), DATE, np.array([61200.0, 62100.0]), 600)
    assert len(vacant[0]) == 2 and busy[0] == 0
    assert len(vacant[1]) == 1 and busy[1] == 1  # b is on its trip at 17:15


def test_nearest_drives_the_one_pickup_leg(day):
    result = replay_method(
        _scenario(kind="nearest"), _scenario(kind="nearest").dispatchers[1], day, GRID, _forecast()
    )
    s, legs = result.summary, result.tables["legs"]
    # a (0.01 degree west of P) is nearer than b (0.03): it takes the request at 17:10
    assert list(legs["kind"]) == ["pickup"] and legs["taxi"][0] == 0
    assert s["idle_deg"] == pytest.approx(0.01) == s["idle_deg_inside"]  # inside the regions
    assert s["idle_km"] == pytest.approx(0.01 * KM_PER_DEG_LON)
    wait = 0.01 * KM_PER_DEG_LON / 20 * 3600
    req = result.tables["requests"].iloc[0]
    assert req["wait_s"] == pytest.approx(wait) and s["served"] == 1 and s["unserved"] == 0
    # no rebalancing: the plan is the taxis as they are; both vacant in the west at 17:00,
    # against a forecast all in the east
    first = result.tables["ticks"].iloc[0]
    assert first["mismatch_plan"] == pytest.approx(2.0) == first["mismatch_realised"]


def test_the_rhc_sends_the_taxis_to_the_forecast_demand(day):
    scenario = _scenario(kind="rhc", alpha_deg=0.2, beta_per_deg=0.0)
    result = replay_method(scenario, scenario.dispatchers[1], day, GRID, _forecast())
    ticks, legs = result.tables["ticks"], result.tables["legs"]
    assert ticks["mismatch_plan"].iloc[0] == pytest.approx(0.0)  # both planned east
    assert ticks["mismatch_realised"].iloc[0] == pytest.approx(2.0)  # still west at 17:00
    sent = legs[legs["kind"] == "dispatch"]
    arrived = sent[sent["outcome"] == "arrived"]
    # every order that arrives is in the east (one cut short counts where it got to)
    assert len(arrived) >= 2 and set(arrived["to_region"]) == {1}
    assert result.summary["dispatch_deg"] == pytest.approx(sent["deg"].sum())
    assert result.summary["rhc_solved"] >= 1 and (ticks["N"] >= 0).all()


def test_the_traces_own_record(day):
    scenario = _scenario(kind="nearest")
    result = historical_method(scenario, _records(), day, GRID, _forecast(east_only=False))
    ticks = result.tables["ticks"]
    assert result.summary["idle_deg"] == pytest.approx(0.03) == result.summary["idle_deg_inside"]
    # 17:00: a and b vacant in the west against demand half and half: |1 - .5| + |0 - .5|
    assert ticks["mismatch_plan"].iloc[0] == pytest.approx(1.0)
    assert ticks["n_occupied"].iloc[1] == 1  # 17:10: b picked up


def test_a_cab_is_not_held_past_its_last_record_before_an_outage():
    records = _records()
    a = records["taxi"] == "a"
    records = records[~a | (records["time"] <= M + 61500)].reset_index(drop=True)
    vacant, _ = trace_states(records, DATE, np.array([61500.0, 61560.0]), 600)
    assert len(vacant[0]) == 2 and len(vacant[1]) == 1  # a's last record was at 17:05
