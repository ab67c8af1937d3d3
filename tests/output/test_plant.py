"""The plant check: SUMO's rides and moving speeds against the traced cabs', on hand-made
requests, rides and traces."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rhcsumo.demand import history
from rhcsumo.output.plant import (
    MIN_RIDES_PER_HOUR,
    MovingSpeed,
    TickMoving,
    plant_summary,
    ride_table,
    traced_moving_speed,
)
from rhcsumo.sim.files import parse_tripinfo

KM_LAT, KM_LON = history.KM_PER_DEG_LAT, history.KM_PER_DEG_LON


def _requests(n: int, hour: int = 17) -> pd.DataFrame:
    pickup = hour * 3600 + np.arange(n) * 60.0
    return pd.DataFrame(
        {
            "request_id": [f"r{i:06d}" for i in range(n)],
            "pickup_s": pickup,
            "outcome": ["delivered"] * n,
            "trace_ride_s": np.full(n, 600.0),
            "trace_path_km": np.full(n, 2.5),
        }
    )


def test_ride_table_sets_each_delivered_ride_against_its_traced_twin():
    requests = _requests(3)
    requests.loc[2, "outcome"] = "onboard"  # not delivered: no ride time yet
    rides = {
        "r000000": {"duration_s": 420.0, "route_length_m": 2500.0},
        "r000001": {"duration_s": 660.0, "route_length_m": 3000.0},
        "r000002": {"duration_s": 100.0, "route_length_m": 500.0},
    }
    table = ride_table(requests, rides)
    assert table["request_id"].tolist() == ["r000000", "r000001"]
    assert table["time_ratio"].tolist() == pytest.approx([0.7, 1.1])
    assert table["distance_ratio"].tolist() == pytest.approx([1.0, 1.2])
    assert table["sumo_speed_kmh"].tolist() == pytest.approx([2.5 / 420 * 3600, 3.0 / 660 * 3600])
    assert table["trace_speed_kmh"].tolist() == pytest.approx([15.0, 15.0])
    assert table["hour"].tolist() == [17, 17]


def test_ride_table_is_empty_without_traced_twins_or_rides():
    requests = _requests(2).drop(columns=["trace_ride_s", "trace_path_km"])
    assert ride_table(requests, {"r000000": {"duration_s": 1.0, "route_length_m": 1.0}}).empty
    # a ride that never arrived has no duration (tripinfo's unfinished rides)
    assert ride_table(_requests(1), {"r000000": {"vehicle": "taxi0000"}}).empty


def test_a_zero_length_traced_trip_gives_no_ratio_not_an_infinity():
    requests = _requests(1)
    requests["trace_path_km"] = 0.0
    table = ride_table(requests, {"r000000": {"duration_s": 300.0, "route_length_m": 900.0}})
    assert np.isnan(table["distance_ratio"].iloc[0])
    assert table["time_ratio"].iloc[0] == pytest.approx(0.5)


def test_moving_speed_leaves_out_parked_intervals_and_splits_by_hour():
    speed = MovingSpeed()
    # 17:00: 300 m in 30 s (36 km/h) and a parked taxi drifting 5 m in 30 s; 18:00: 150 m in 30 s
    speed.add(
        "vacant",
        np.array([61200.0, 61200.0, 64800.0]),
        np.array([300.0, 5.0, 150.0]),
        np.full(3, 30.0),
    )
    assert speed.kmh("vacant", 17) == pytest.approx(36.0)
    assert speed.kmh("vacant", 18) == pytest.approx(18.0)
    assert speed.kmh("vacant") == pytest.approx(450 / 60 * 3.6)
    assert np.isnan(speed.kmh("occupied"))
    assert speed.hours() == [17, 18]


def _records(rows: list[tuple[str, float, float, int, int]]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=["taxi", "time", "lat", "lon", "occupied"])
    frame["taxi"] = frame["taxi"].astype("category")
    return frame.sort_values(["taxi", "time"], kind="stable").reset_index(drop=True)


def test_traced_moving_speed_follows_each_cab_in_its_state():
    midnight = 1_211_266_800  # 2008-05-20 00:00 PDT
    t0 = midnight + 61200
    rows = [
        # cab a: vacant, 0.01 deg north in 60 s, then picks up and drives 0.01 deg east in 120 s
        ("a", t0, 37.78, -122.41, 0),
        ("a", t0 + 60, 37.79, -122.41, 0),
        ("a", t0 + 120, 37.79, -122.41, 1),  # the pair before it changes state: not counted
        ("a", t0 + 240, 37.79, -122.40, 1),
        # cab b: parked, vacant (GPS drift of 1e-5 deg); then a 900 s gap (not counted)
        ("b", t0, 37.78, -122.42, 0),
        ("b", t0 + 60, 37.78001, -122.42, 0),
        ("b", t0 + 960, 37.80, -122.42, 0),
    ]
    records = _records(rows)
    inside = np.ones(len(records), bool)
    speed = traced_moving_speed(records, midnight, 61200, 64800, inside, gap_s=600)
    assert speed.kmh("vacant") == pytest.approx(0.01 * KM_LAT / 60 * 3600)
    assert speed.kmh("occupied") == pytest.approx(0.01 * KM_LON / 120 * 3600)
    # a record outside the area takes its pairs out; so does the window
    inside[records.index[(records["taxi"] == "a") & (records["time"] == t0 + 240)]] = False
    assert np.isnan(
        traced_moving_speed(records, midnight, 61200, 64800, inside, 600).kmh("occupied")
    )
    assert np.isnan(
        traced_moving_speed(records, midnight, 61200, 61230, np.ones(7, bool), 600).kmh("vacant")
    )


def test_tick_moving_counts_taxis_that_kept_their_state():
    ticks = TickMoving()
    vacant, occupied = 0, 2
    state = np.array([0, 0, 2, 1])
    ticks.tick(61200, state, np.array([0.0, 0.0, 0.0, 0.0]), vacant, occupied)
    # taxi 0 vacant 300 m, taxi 1 parked, taxi 2 occupied 200 m, taxi 3 became occupied: left out
    ticks.tick(
        61230, np.array([0, 0, 3, 2]), np.array([300.0, 0.0, 200.0, 500.0]), vacant, occupied
    )
    assert ticks.speed.kmh("vacant") == pytest.approx(36.0)
    assert ticks.speed.kmh("occupied") == pytest.approx(24.0)


def test_plant_summary_per_run_and_per_hour():
    n = MIN_RIDES_PER_HOUR
    requests = pd.concat([_requests(n, 17), _requests(2, 18)], ignore_index=True)
    requests["request_id"] = [f"r{i:06d}" for i in range(len(requests))]
    durations = [300.0, 420.0, 480.0, 540.0, 660.0, 600.0, 600.0]
    rides = {
        rid: {"duration_s": d, "route_length_m": 2500.0}
        for rid, d in zip(requests["request_id"], durations, strict=True)
    }
    table = ride_table(requests, rides)
    sumo, traced = MovingSpeed(), MovingSpeed()
    sumo.add("vacant", np.array([61200.0]), np.array([600.0]), np.array([60.0]))
    traced.add("vacant", np.array([61200.0]), np.array([300.0]), np.array([60.0]))
    out = plant_summary(table, sumo, traced)
    assert out["plant_rides"] == n + 2
    ratios = np.array(durations) / 600
    assert out["plant_ride_time_ratio_p50"] == pytest.approx(np.median(ratios))
    assert out["plant_ride_time_ratio_p25"] == pytest.approx(np.percentile(ratios, 25))
    assert out["plant_ride_distance_ratio_p50"] == pytest.approx(1.0)
    assert out["plant_sumo_vacant_moving_kmh"] == pytest.approx(36.0)
    assert out["plant_trace_vacant_moving_kmh"] == pytest.approx(18.0)
    hours = out["plant_by_hour"]
    assert set(hours) == {"17", "18"}
    assert hours["17"]["ride_time_ratio_p50"] == pytest.approx(np.median(ratios[:n]))
    assert hours["18"]["rides"] == 2 and "ride_time_ratio_p50" not in hours["18"]  # too few
    assert plant_summary(ride_table(requests.iloc[:0], {}), None, None) == {}


def test_tripinfo_rides_carry_their_time_and_length(tmp_path):
    path = tmp_path / "tripinfo.xml"
    path.write_text(
        "<tripinfos>\n"
        '  <personinfo id="r000001" depart="44.00"><ride waitingTime="42.00" vehicle="taxi0013" '
        'depart="86.00" arrival="165.00" duration="79.00" routeLength="488.25"/></personinfo>\n'
        '  <personinfo id="r000002" depart="50.00"><ride waitingTime="10.00" vehicle="taxi0001" '
        'depart="60.00" arrival="-1.00" duration="40.00" routeLength="300.00"/></personinfo>\n'
        "</tripinfos>\n"
    )
    rides = parse_tripinfo(path)["rides"]
    assert rides["r000001"]["duration_s"] == 79.0 and rides["r000001"]["route_length_m"] == 488.25
    assert "duration_s" not in rides["r000002"]  # unfinished


def test_vacant_taxi_hours_come_from_the_matching_ticks():
    from rhcsumo.output.summary import vacant_hours

    steps = pd.DataFrame({"time_s": [0.0, 30.0, 60.0, 90.0], "vacant": [10, 20, 0, 5]})
    out = vacant_hours(steps, vacant_km=5.0)
    assert out["vacant_taxi_hours"] == pytest.approx((10 * 30 + 20 * 30) / 3600)
    assert out["vacant_km_per_vacant_hour"] == pytest.approx(5.0 / out["vacant_taxi_hours"])
    assert np.isnan(vacant_hours(steps.iloc[:1], 1.0)["vacant_km_per_vacant_hour"])
