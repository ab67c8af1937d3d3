"""The replay's plant: legs, traced trips and the in-region matching, with distances by hand."""

import numpy as np
import pytest

from rhcsumo.demand.history import KM_PER_DEG_LAT, KM_PER_DEG_LON
from rhcsumo.network.regions.grid import GridPartition
from rhcsumo.replay.plant import (
    OCCUPIED,
    OFF,
    TO_PICKUP,
    VACANT,
    ReplayPlant,
    leg_lengths,
    match_in_regions,
)

# two regions side by side: west [0, 0.1) and east [0.1, 0.2) in longitude, 0..0.1 latitude
GRID = GridPartition(0.0, 0.0, 0.2, 0.1, rows=1, cols=2)
BOX = (0.0, 0.0, 0.2, 0.1)


def region_of(p):
    return GRID.region_of(p, clip=False)


def plant(taxis=2, speed=36.0):
    return ReplayPlant(taxis, region_of, BOX, speed)


def test_leg_lengths_are_the_papers_manhattan_distance():
    deg, km = leg_lengths(np.array([0.01, 0.02]), np.array([0.04, 0.00]))
    assert deg[0] == pytest.approx(0.05)
    assert km[0] == pytest.approx(0.03 * KM_PER_DEG_LON + 0.02 * KM_PER_DEG_LAT)


def test_a_dispatch_leg_takes_its_time_and_counts_its_distance():
    p = plant()
    p.enter(0, 0.0, (0.05, 0.05), False, np.nan, (np.nan, np.nan))
    p.send(0, 0.0, (0.15, 0.05))  # 0.1 degree east
    km = 0.1 * KM_PER_DEG_LON
    arrive = km / 36.0 * 3600.0
    p.advance(arrive - 1)
    assert p.leg[0] != -1 and p.positions(arrive / 2)[0] == pytest.approx([0.10, 0.05])
    assert 0 not in p.free()  # under way: not offered to requests
    p.advance(arrive)
    legs = p.legs_table()
    assert list(legs["kind"]) == ["dispatch"] and legs["outcome"][0] == "arrived"
    assert legs["deg"][0] == pytest.approx(0.1) and legs["km"][0] == pytest.approx(km)
    assert (legs["from_region"][0], legs["to_region"][0]) == (0, 1)
    assert p.pos[0] == pytest.approx([0.15, 0.05]) and 0 in p.free()


def test_a_new_order_counts_only_the_part_driven():
    p = plant()
    p.enter(0, 0.0, (0.05, 0.05), False, np.nan, (np.nan, np.nan))
    p.send(0, 0.0, (0.15, 0.05))
    half = 0.05 * KM_PER_DEG_LON / 36.0 * 3600.0
    p.send(0, half, (0.10, 0.01))  # superseded half-way, at (0.10, 0.05)
    first = p.legs_table().iloc[0]
    assert first["outcome"] == "superseded" and first["deg"] == pytest.approx(0.05)
    p.finish(half)  # cut at once: nothing driven of the second
    second = p.legs_table().iloc[1]
    assert second["outcome"] == "under way at end" and second["deg"] == pytest.approx(0.0)


def test_a_pickup_drives_the_traced_trip_and_is_vacant_at_its_dropoff():
    p = plant()
    p.enter(0, 0.0, (0.05, 0.05), False, np.nan, (np.nan, np.nan))
    p.assign(0, 0.0, 7, (0.05, 0.06), 300.0, (0.12, 0.02), across=False)
    assert p.state[0] == TO_PICKUP
    reach = 0.01 * KM_PER_DEG_LAT / 36.0 * 3600.0
    p.advance(reach + 100)
    assert p.state[0] == OCCUPIED and p.pickups == [(7, 0, pytest.approx(reach))]
    p.advance(reach + 300)
    assert p.state[0] == VACANT and p.pos[0] == pytest.approx([0.12, 0.02])
    legs = p.legs_table()
    assert list(legs["kind"]) == ["pickup"]  # the occupied trip is not idle


def test_a_dropoff_outside_the_regions_drives_back_and_shifts_end_when_vacant():
    p = plant()
    p.enter(0, 0.0, (0.05, 0.05), True, 60.0, (0.25, 0.05))  # trip ends east of the box
    p.end_shift(0)
    p.leave(30.0)
    assert p.state[0] == OCCUPIED  # busy: it leaves once vacant
    p.advance(60.0)
    assert p.state[0] == VACANT and p.leg[0] != -1  # driving back to the box at (0.2, 0.05)
    p.leave(61.0)
    assert p.state[0] == OFF
    leg = p.legs_table().iloc[0]
    assert leg["kind"] == "return" and leg["outcome"] == "left service"


def test_matching_pairs_the_nearest_in_each_region_then_across():
    taxi_xy = np.array([[0.02, 0.05], [0.08, 0.05], [0.15, 0.05]])
    taxi_region = region_of(taxi_xy)
    req_xy = np.array([[0.07, 0.05], [0.01, 0.05], [0.03, 0.05]])
    req_region = region_of(req_xy)
    pairs = match_in_regions(taxi_xy, taxi_region, req_xy, req_region, across=False)
    # west: taxi 1 (0.08) and request 0 (0.07) are nearest (0.01), then taxi 0 with request 1
    # or 2 (both 0.01 away): the first of the tie; the east taxi takes no western request
    assert sorted(pairs)[:1] == [(0, 1, False)] or sorted(pairs)[:1] == [(0, 2, False)]
    assert (1, 0, False) in pairs and len(pairs) == 2
    pairs = match_in_regions(taxi_xy, taxi_region, req_xy, req_region, across=True)
    assert len(pairs) == 3 and [p for p in pairs if p[2]] and pairs[-1][0] == 2


def test_back_from_a_trip_out_of_town_a_taxi_returns_to_where_the_trip_began():
    p = plant()
    p.enter(0, 0.0, (0.15, 0.05), False, np.nan, (np.nan, np.nan))
    p.assign(0, 0.0, 3, (0.15, 0.05), 100.0, (0.15, -0.30), across=False)  # to the "airport"
    p.advance(100.0)
    assert p.state[0] == VACANT and p.leg_to[0] == pytest.approx([0.15, 0.05])
    p.advance(100.0 + 7200.0)  # 0.35 degree north at 36 km/h: 1 h 5 min
    back = p.legs_table().iloc[-1]
    assert back["kind"] == "return" and back["outcome"] == "arrived"
    assert back["deg"] == pytest.approx(0.35)
    assert back["to_region"] == 1  # back in town, not on the box's southern rim


def test_just_outside_the_box_a_taxi_returns_to_the_nearest_point_of_it():
    p = plant()
    p.enter(0, 0.0, (0.15, 0.05), False, np.nan, (np.nan, np.nan))
    p.assign(0, 0.0, 3, (0.15, 0.05), 100.0, (0.15, -0.01), across=False)  # 1.1 km south
    p.advance(100.0 + 3600.0)
    back = p.legs_table().iloc[-1]
    assert back["kind"] == "return" and p.pos[0] == pytest.approx([0.15, 0.0])
    assert back["deg"] == pytest.approx(0.01)


def test_a_taxi_under_way_told_to_stay_stops_where_it_is():
    from types import SimpleNamespace

    from rhcsumo.replay.run import _follow

    p = plant()
    p.enter(0, 0.0, (0.05, 0.05), False, np.nan, (np.nan, np.nan))
    p.send(0, 0.0, (0.15, 0.05))  # east
    half = 0.05 * KM_PER_DEG_LON / 36.0 * 3600.0
    p.advance(half - 10)
    # the next plan keeps the taxi in the west, where it still is: it stops
    step = SimpleNamespace(move=np.zeros(0, int), target=np.array([0]), W=np.zeros((1, 2, 2)))
    _follow(p, half - 10, np.array([0]), step, region_of)
    assert not p.under_way(0) and p.pos[0][0] < 0.1
    assert p.legs_table()["outcome"].tolist() == ["superseded"]
