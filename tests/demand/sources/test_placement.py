"""A source's requests on sf-north: zones become points on their own taxi-usable edges,
weighted by length; coordinates snap by the trace rule; SUMO edges are kept; the window and
every request not placed are counted."""

from __future__ import annotations

import numpy as np
import pytest

from rhcsumo.demand.history import day_number
from rhcsumo.demand.sources.placement import ZoneEdges, counts_line, place_requests
from rhcsumo.demand.sources.schema import DemandRecords, SourceReport, frame
from rhcsumo.network.regions import PolygonPartition
from tests.conftest import ROOT

SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
ZONES = ROOT / "examples" / "sf-north-demand" / "zones.geojson"
DATE = "2008-05-20"
D0 = day_number(DATE)


@pytest.fixture(scope="module")
def geo():
    from rhcsumo.network.geo import GeoNetwork
    from rhcsumo.network.road import load_network

    return GeoNetwork(load_network(SF_NET))


@pytest.fixture(scope="module")
def zones():
    return PolygonPartition.from_file(ZONES, id_field="zone_id")


def _records(**columns) -> DemandRecords:
    table = frame(columns)
    return DemandRecords(table, SourceReport("test", "test", rows=len(table)))


def _place(records, geo, zones=None, begin=0.0, end=86_400.0, seed=0):
    edge_region = np.zeros(geo.network.edge_length_m.size, dtype=np.int64)
    zone_edges = ZoneEdges.of(geo, zones) if zones is not None else None
    return place_requests(
        records, geo, edge_region, zone_edges, DATE, begin, end, 150.0, np.random.default_rng(seed)
    )


def test_zone_requests_land_on_the_zones_own_edges_weighted_by_length(geo, zones):
    size = 4000
    records = _records(
        day=np.full(size, D0),
        time_s=np.linspace(0, 86_000, size),
        origin_zone=np.array(["chinatown"] * size, dtype=object),
        destination_zone=np.array(["marina"] * size, dtype=object),
    )
    window = _place(records, geo, zones)
    r = window.requests
    assert len(r) == size and window.counts["requests"] == size
    net = geo.network
    index = {name: i for i, name in enumerate(net.edge_ids)}
    origin = np.array([index[e] for e in r["origin_edge"]])
    destination = np.array([index[e] for e in r["destination_edge"]])
    edge_zone = geo.edge_regions(zones)
    names = list(zones.names)
    assert (edge_zone[origin] == names.index("chinatown")).all()
    assert (edge_zone[destination] == names.index("marina")).all()
    lengths = net.edge_length_m
    assert ((r["origin_pos_m"] >= 0) & (r["origin_pos_m"] <= lengths[origin])).all()
    # by length: the zone's longer half of edges (by length) takes its share of the draws
    own = np.flatnonzero(edge_zone == names.index("chinatown"))
    long_ = own[lengths[own] >= np.median(lengths[own])]
    share = lengths[long_].sum() / lengths[own].sum()
    assert np.isin(origin, long_).mean() == pytest.approx(share, abs=0.03)
    # seeded: the same draws again, others with another seed
    assert _place(records, geo, zones).requests.equals(r)
    assert not _place(records, geo, zones, seed=1).requests["origin_edge"].equals(r["origin_edge"])


def test_window_coordinates_edges_and_what_is_not_placed(geo, zones):
    mid = geo.to_lonlat(geo.network.edge_mid_xy[:3])
    ids = geo.network.edge_ids
    records = _records(
        day=np.array([D0 - 1, D0, D0, D0, D0, D0, D0, D0, D0 + 1]),
        time_s=np.array([80_000, 100, 61_000, 62_000, 62_100, 62_200, 62_300, 62_400, 10.0]),
        earliest_pickup_s=np.array(
            [np.nan, 61_500, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan]
        ),
        origin_lon=np.array(
            [np.nan, mid[0, 0], np.nan, -123.5, np.nan, np.nan, np.nan, mid[1, 0], np.nan]
        ),
        origin_lat=np.array(
            [np.nan, mid[0, 1], np.nan, 37.0, np.nan, np.nan, np.nan, mid[1, 1], np.nan]
        ),
        origin_edge=np.array(
            [ids[0], None, ids[2], None, "no-such-edge", ids[1], ids[1], None, ids[0]], dtype=object
        ),
        origin_pos_m=np.array(
            [np.nan, np.nan, 1e9, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan]
        ),
        destination_lon=np.array(
            [np.nan, -123.0, np.nan, np.nan, np.nan, np.nan, np.nan, mid[1, 0], np.nan]
        ),
        destination_lat=np.array(
            [np.nan, 37.9, np.nan, np.nan, np.nan, np.nan, np.nan, mid[1, 1], np.nan]
        ),
        destination_edge=np.array(
            [ids[1], None, ids[0], ids[0], ids[0], ids[1], None, None, ids[1]], dtype=object
        ),
        destination_zone=np.array([None] * 6 + ["marina", None, None], dtype=object),
    )
    records.requests["source_row"] = [f"f.csv:{i + 2}" for i in range(9)]
    window = _place(records, geo, zones, begin=61_200, end=64_800)
    c, r = window.counts, window.requests
    assert window.samples["before_window"] == ["f.csv:2", "f.csv:4"]
    assert window.samples["pickups_outside_network"] == ["f.csv:5"]
    assert window.samples["same_edge_dropped"] == ["f.csv:7", "f.csv:9"]
    line = counts_line(window.counts, window.samples)
    assert "2 before the window, 1 after it, 6 in it" in line
    assert "pickups_outside_network 1 (e.g. f.csv:5)" in line
    assert "1 drop-offs outside the network, at its boundary" in line
    assert "requests_scaled" not in counts_line({**window.counts, "requests_scaled": 9})
    assert c["before_window"] == 2 and c["after_window"] == 1  # the day before, 16:56; the next day
    assert c["pickups_outside_network"] == 1  # off the map
    assert c["origin_edge_not_in_network"] == 1
    assert c["same_edge_dropped"] == 2  # an edge to itself; a point snapped to its own edge
    # kept: the booked ride (appears at its earliest pickup, 61,500 s; its drop-off outside the
    # area goes to the boundary), a clipped position, and a zone destination
    assert list(r["time_s"]) == [61_500.0, 62_300.0]
    assert c["requests"] == 2 and list(r["dropoff_outside"]) == [True, False]
    mine = _place(records, geo, zones, begin=0, end=86_400).requests
    assert (mine["origin_edge"] == ids[2]).sum() == 1
    clipped = mine.loc[mine["origin_edge"] == ids[2], "origin_pos_m"].iloc[0]
    assert clipped == pytest.approx(geo.network.edge_length_m[2])


def test_a_drop_off_on_another_continent_is_a_wrong_coordinate(geo):
    mid = geo.to_lonlat(geo.network.edge_mid_xy[:1])[0]
    records = _records(
        day=np.full(3, D0),
        time_s=np.array([61_300.0, 61_400.0, 61_500.0]),
        origin_lon=np.full(3, mid[0]),
        origin_lat=np.full(3, mid[1]),
        destination_lon=np.array([-mid[0], -122.30, -121.9]),  # a lost sign; Oakland; San Jose
        destination_lat=np.array([mid[1], 37.80, 37.33]),
    )
    window = _place(records, geo)
    assert window.counts["destination_far_from_network"] == 1
    assert list(window.requests["dropoff_outside"]) == [True, True]  # at the boundary
