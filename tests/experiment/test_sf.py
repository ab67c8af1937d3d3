"""San Francisco on real streets: geography of sf-north, trace-driven and model requests and fleet,
the fallback without traces, and a short run of the sf-north scenario."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.config.loading import load_scenario
from rhcsumo.config.scenario import Scenario
from rhcsumo.config.sections import DEFAULT_TRACES
from rhcsumo.errors import ConfigError, TraceError
from rhcsumo.network.regions import GridPartition
from tests.conftest import ROOT, run_cli

pytestmark = pytest.mark.slow  # every test here runs SUMO or a whole scenario

SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
SHORT = ROOT / "scenarios" / "sf-north-short.yaml"
MODEL = ROOT / "models" / "sf-north-4x4-demand.npz"
needs_traces = pytest.mark.skipif(not DEFAULT_TRACES.is_dir(), reason="no cabspotting traces")

# Known places (lon, lat) of northern San Francisco
PLACES = {
    "Union Square": (-122.4075, 37.7880),
    "Coit Tower": (-122.4058, 37.8024),
    "Palace of Fine Arts": (-122.4484, 37.8029),
    "the Bay off Pier 39": (-122.3950, 37.8100),  # water: the nearest road is 885 m away
}


@pytest.fixture(scope="module")
def geo():
    from rhcsumo.network.geo import GeoNetwork
    from rhcsumo.network.road import load_network

    return GeoNetwork(load_network(SF_NET))


def test_projection_area_and_snapping_on_known_places(geo):
    lon_min, lat_min, lon_max, lat_max = geo.lonlat_bbox
    # the area covers the OSM extract's bounds to within 15 m (its roads end at the shore), and
    # the whole ways that cross them to the south and west
    assert lon_min < -122.4850 - 0.005 and lat_min < 37.7805 - 0.005
    assert lon_max > -122.3942 - 0.0002 and lat_max > 37.8110 - 0.0002
    lonlat = np.array(list(PLACES.values()))
    xy = geo.to_xy(lonlat)
    assert np.abs(geo.to_lonlat(xy) - lonlat).max() < 1e-7
    # Union Square is east of the Palace of Fine Arts by about 3.7 km, Coit Tower 1.6 km north
    assert xy[0, 0] - xy[2, 0] == pytest.approx(3.6e3, rel=0.05)
    assert xy[1, 1] - xy[0, 1] == pytest.approx(1.6e3, rel=0.05)
    snapped = geo.snap(xy, max_snap_m=150)
    assert (snapped.edge[:3] >= 0).all() and (snapped.distance_m[:3] < 150).all()
    assert snapped.edge[3] == -1  # in the water: not in the network's area
    lengths = geo.network.edge_length_m[snapped.edge[:3]]
    assert ((snapped.pos_m[:3] >= 1) & (snapped.pos_m[:3] <= lengths - 1)).all()
    # a point on an edge's midpoint snaps to that edge
    mid = geo.network.edge_mid_xy[[10, 2000, 4000]]
    assert geo.snap(mid, 150).edge.tolist() == [10, 2000, 4000]
    # a point outside goes to the nearest boundary edge
    far = geo.to_xy(np.array([[-122.45, 37.70]]))  # 8 km south of the network
    edge = geo.nearest_midpoint_edge(far)[0]
    assert geo.network.edge_mid_xy[edge, 1] < geo.network.edge_mid_xy[:, 1].min() + 300


def test_regions_of_edges_and_of_places(geo):
    grid = GridPartition(*geo.lonlat_bbox, rows=4, cols=4)
    regions = geo.edge_regions(grid)
    assert (regions >= 0).all()  # every edge in some region
    counts = np.bincount(regions, minlength=16)
    assert (counts > 0).all() and counts.sum() == geo.network.n_edges
    # Coit Tower: north-east (row 3, col 3); Palace of Fine Arts: north-west (row 3, col 1)
    at = grid.region_of(np.array([PLACES["Coit Tower"], PLACES["Palace of Fine Arts"]]))
    assert at.tolist() == [15, 13]
    from rhcsumo.network.geo import XYRegions

    view = XYRegions(geo, grid)
    assert view.region_of(geo.to_xy(np.array([PLACES["Coit Tower"]]))).tolist() == [15]


@needs_traces
def test_trace_requests_and_fleet_of_a_window(geo):
    from rhcsumo.demand import history
    from rhcsumo.demand.fleet import in_service_count, trace_fleet
    from rhcsumo.demand.replay import trace_requests
    from rhcsumo.demand.traces import load_traces

    records = load_traces(DEFAULT_TRACES).records
    trips = history.trips(records)
    grid = GridPartition(*geo.lonlat_bbox, rows=4, cols=4)
    edge_region = geo.edge_regions(grid)
    begin, end = 61200, 62100
    window = trace_requests(trips, geo, edge_region, "2008-05-20", begin, end, 150)
    c, req = window.counts, window.requests
    assert c["requests"] == len(req) > 100
    assert (
        c["trace_pickups_in_window"]
        == c["requests"] + c["pickups_outside_network"] + c["same_edge_dropped"]
    )
    assert req["time_s"].is_monotonic_increasing
    assert req["time_s"].between(begin, end, inclusive="left").all()
    assert (req["origin_edge"] != req["destination_edge"]).all()
    assert int(req["dropoff_outside"].sum()) == c["dropoffs_outside_network"] > 0
    assert (req["origin_region"] == edge_region[[geo._index[e] for e in req["origin_edge"]]]).all()

    fleet = trace_fleet(records, geo, "2008-05-20", begin, end, 600, 150)
    taxis, shifts, fc = fleet.taxis, fleet.shifts, fleet.counts
    assert fc["fleet"] == len(taxis) > 100 and taxis["trace_taxi"].is_unique
    assert taxis["depart_s"].between(begin, end, inclusive="left").all()
    # a shift enters at or after its cab is in service, and not after it leaves
    assert (shifts["enter_s"] >= shifts["present_from_s"]).all()
    assert (shifts["enter_s"] <= shifts["leave_s"]).all()
    # those that enter later than they are in service were occupied (or out of the area) then
    late = shifts["enter_s"] > shifts["present_from_s"]
    assert shifts.loc[late, "occupied_at_entry"].mean() > 0.9
    # the traces' taxis in service grow through the evening (about 165 at 17:00, 180 at 17:15)
    at = in_service_count(fleet.intervals, np.array([begin, end - 1]))
    assert 140 < at[0] < at[1] < 220


def test_model_requests_follow_r_hat(geo):
    from rhcsumo.demand.model import DemandModel
    from rhcsumo.demand.replay import model_requests

    model = DemandModel.load(MODEL)
    edge_region = geo.edge_regions(model.regions())
    begin, end = 61200, 64800  # one hour, 17:00-18:00 on a Tuesday (weekday)
    draws = [
        model_requests(np.random.default_rng(s), model, geo, edge_region, "2008-05-20", begin, end)
        for s in range(3)
    ]
    expected = np.nansum(model.r_mean[0, 17])
    for window in draws:
        n = len(window.requests) + window.counts["same_edge_dropped"]
        assert abs(n - expected) < 4 * np.sqrt(expected)  # Poisson, 4 sigma
        assert (window.requests["origin_edge"] != window.requests["destination_edge"]).all()
    again = model_requests(
        np.random.default_rng(0), model, geo, edge_region, "2008-05-20", begin, end
    )
    assert again.requests.equals(draws[0].requests)
    # the busiest region of the model at 17:00 is the busiest origin of the draws
    origins = np.bincount(draws[0].requests["origin_region"], minlength=model.n)
    assert int(np.argmax(origins)) == int(np.nanargmax(model.r_mean[0, 17]))


# ----------------------------------------------------------------------------- scenario level


def test_scenario_round_trip_keeps_the_regions():
    # a run process re-validates the resolved scenario: defaults must stay defaults
    scenario = load_scenario(SHORT)
    again = Scenario.model_validate(scenario.resolved())
    assert again.regions == scenario.regions and again.regions.bbox is None
    kmeans = load_scenario(SHORT, ["regions={kmeans: 5}"])
    assert Scenario.model_validate(kmeans.resolved()).regions.kind == "kmeans"


def test_fallback_rules_without_traces(tmp_path: Path):
    from rhcsumo.experiment.inputs import prepare_inputs

    missing = [f"history.traces={tmp_path / 'none'}"]
    with pytest.raises(TraceError, match="trace folder not found"):
        prepare_inputs(load_scenario(SHORT, [*missing, "demand.fallback=error"]), SF_NET)
    inputs = prepare_inputs(load_scenario(SHORT, missing), SF_NET)
    assert inputs.demand_source == "model" and len(inputs.taxi_ids) == 150
    assert len(inputs.requests) > 50 and inputs.partition.n == 16
    with pytest.raises(ConfigError, match="learned on other regions"):
        prepare_inputs(load_scenario(SHORT, [*missing, "regions.grid=[3, 3]"]), SF_NET)


def test_short_sf_run_serves_requests_with_background_traffic(tmp_path: Path):
    done = run_cli("run", str(SHORT), "--no-progress", "--set", f"output.folder={tmp_path}")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "background cars" in done.stdout and "demand from" in done.stdout
    assert "historical" in done.stdout
    runs = sorted(tmp_path.glob("sf-north-short/*/*/summary.json"))
    folder = runs[0].parents[1]
    if DEFAULT_TRACES.is_dir():
        assert [p.parent.name for p in runs] == ["historical", "nearest", "rhc", "sumo-greedy"]
        historical = json.loads(runs[0].read_text())
        assert historical["status"] == "completed" and historical["kind"] == "historical"
        assert historical["taxis"] > 100 and historical["idle_km"] > 0
        assert 0 < historical["mismatch_mean"] < 2
        simulated = runs[1:]
    else:  # the traces' own record cannot be computed: skipped, one warning line
        assert [p.parent.name for p in runs] == ["nearest", "rhc", "sumo-greedy"]
        skipped = [line for line in done.stderr.splitlines() if "skipped" in line]
        assert len(skipped) == 1 and skipped[0].startswith("warning: historical skipped")
        assert "trace folder not found" in skipped[0]
        simulated = runs
    for name in ("idle_per_hour.png", "supply_demand_ratio.png", "comparison.png"):
        assert (folder / name).stat().st_size > 0
    for path in simulated:
        s = json.loads(path.read_text())
        assert s["status"] == "completed"
        assert s["demand_source"] == ("trace" if DEFAULT_TRACES.is_dir() else "model")
        if DEFAULT_TRACES.is_dir():  # the fleet follows the traces within a few percent
            assert s["in_service_gap_max"] < 0.1 and s["outside_dropoffs"] > 0
        assert s["requests_served"] > 0.5 * s["requests_total"] > 40
        assert s["idle_km"] > 10 and s["occupied_km"] > 50
        assert s["background_vehicles"] > 100
        assert 1 < s["background_mean_speed_mps"] < 20 and 1 < s["taxi_mean_speed_mps"] < 20
        if DEFAULT_TRACES.is_dir():  # the plant held against the traced twin of each ride
            rides = pd.read_parquet(path.parent / "plant_rides.parquet")
            assert s["plant_rides"] == len(rides) > 0.5 * s["requests_delivered"]
            assert 0.3 < s["plant_ride_time_ratio_p50"] < 3
            assert 0.5 < s["plant_ride_distance_ratio_p50"] < 2  # the same trips, by length
            assert 5 < s["plant_trace_occupied_moving_kmh"] < 40
            assert set(s["plant_by_hour"]) == {"17"}
        else:
            assert "plant_rides" not in s
        if path.parent.name == "rhc":
            assert s["rhc_solved"] >= 1 and s["rhc_failed"] == 0 and s["rhc_moved_total"] > 0
        for key in (
            "wait_mean_s",
            "wait_p95_s",
            "mismatch_mean",
            "time_loss_total_h",
            "teleports",
            "wall_time_s",
            "real_time_factor",
            "vacant_km",
            "to_pickup_km",
        ):
            assert key in s and s[key] is not None, key
