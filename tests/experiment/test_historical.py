"""The historical (no dispatch) reference of a window: hand-made traces with hand-computed idle km,
vacant taxis, requests and mismatch; the gap rule; the fleet rule; the two comparison plots; and
the sf-north window of 2008-05-20 17:00-19:00 on the real traces."""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from rhcsumo.config.sections import DEFAULT_TRACES
from rhcsumo.demand import history
from rhcsumo.demand.replay import local_midnight
from rhcsumo.experiment.historical import historical_window, slot_starts
from rhcsumo.network.geo import Snapped
from rhcsumo.network.regions import GridPartition
from rhcsumo.report.plots import plot_idle_per_hour, plot_supply_demand_ratio
from tests.conftest import ROOT

DATE = "2008-05-20"
MIDNIGHT = local_midnight(DATE)
KM_LAT, KM_LON = history.KM_PER_DEG_LAT, history.KM_PER_DEG_LON
# The window 00:41:40 .. 01:11:40 local: three 600 s slots, two local hours.
BASE = 1500
BEGIN_S, END_S, PERIOD_S = BASE + 1000, BASE + 2800, 600
LAKE_LAT = 0.09


class ToyGeo:
    """Stands in for :class:`rhcsumo.network.geo.GeoNetwork` with the methods ``historical_window``
    and ``trace_fleet`` call. The network's box is lon [0, 0.2] x lat [0, 0.1]; x-y is lon/lat
    itself; every point of the box has a road (edge 0) except north of ``LAKE_LAT`` (a lake)."""

    network = SimpleNamespace(edge_length_m=np.array([100.0]))  # one edge of 100 m

    def in_boundary(self, lonlat: np.ndarray) -> np.ndarray:
        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        return (pts[:, 0] >= 0) & (pts[:, 0] <= 0.2) & (pts[:, 1] >= 0) & (pts[:, 1] <= 0.1)

    def to_xy(self, lonlat: np.ndarray) -> np.ndarray:
        return np.asarray(lonlat, dtype=float).reshape(-1, 2)

    def snap(self, xy: np.ndarray, max_snap_m: float) -> Snapped:
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        edge = np.where(pts[:, 1] > LAKE_LAT, -1, 0)
        return Snapped(edge, np.zeros(len(pts)), np.ones(len(pts)))

    def nearest_midpoint_edge(self, xy: np.ndarray) -> np.ndarray:
        return np.zeros(len(np.asarray(xy).reshape(-1, 2)), dtype=np.int64)

    def near_network(self, lonlat: np.ndarray, max_snap_m: float) -> np.ndarray:
        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        return self.in_boundary(pts) & (pts[:, 1] <= LAKE_LAT)


# Two regions: 0 west of lon 0.1, 1 east of it.
PARTITION = GridPartition(0.0, 0.0, 0.2, 0.1, rows=1, cols=2)

# (seconds after BASE on the sim clock, lon, lat, occupied); window [1000, 2800) after BASE;
# presence intervals of records in the area (the box less the lake) less than 600 s apart
TAXIS = {
    # in service from 900 to 1500 and at 2500
    "a": [
        (900, 0.02, 0.02, 0),
        (1100, 0.05, 0.02, 0),  # pair 900 -> 1100 starts before the window
        (1300, 0.05, 0.04, 1),  # vacant pair: 0.02 deg lat; pickup
        (1500, 0.12, 0.04, 0),  # occupied pair: 0.07 deg lon; drop-off
        (2500, 0.15, 0.04, 0),  # 1000 s gap: not driving
    ],
    # in service at 400 (before the window), at 1050, and from 2200 to 2900
    "b": [
        (400, 0.15, 0.05, 0),
        (1050, 0.15, 0.06, 0),  # 650 s gap
        (1200, 0.25, 0.06, 0),  # vacant pair: 0.10 deg lon, starts inside
        (1500, 0.25, 0.03, 0),  # vacant pair: 0.03 deg lat, starts outside the box
        (2200, 0.18, 0.03, 0),  # 700 s gap
        (2800, 0.18, 0.05, 0),  # vacant pair: 0.02 deg lat, dt exactly gap_s (counted)
        (2900, 0.18, 0.08, 0),  # pair 2800 -> 2900 starts at the window's end: not counted
    ],
    # in the lake (no road) at the start; in service from 1100 to 1300
    "c": [(950, 0.05, 0.095, 0), (1100, 0.05, 0.05, 0), (1300, 0.06, 0.05, 0)],
    # its record before the start is 700 s old; in service from 1200 to 1400
    "d": [(300, 0.05, 0.05, 0), (1200, 0.06, 0.05, 0), (1400, 0.08, 0.05, 0)],
    # occupied all the time it is in service (950 to 2100): in service, never vacant
    "e": [(950, 0.05, 0.05, 1), (1500, 0.06, 0.05, 1), (2100, 0.07, 0.05, 1)],
}

# Trace pickups (seconds after BASE, lon, lat): three slots [1000, 1600, 2200) + 600.
PICKUPS = [
    (999, 0.05, 0.05),  # before the window
    (1000, 0.05, 0.05),  # slot 0, region 0
    (1200, 0.15, 0.05),  # slot 0, region 1
    (1599, 0.15, 0.05),  # slot 0, region 1
    (1600, 0.05, 0.05),  # slot 1, region 0
    (1700, 0.25, 0.05),  # outside the box
    (1800, 0.05, 0.095),  # in the lake: off-road
    (2300, 0.12, 0.02),  # slot 2, region 1
    (2800, 0.05, 0.05),  # at the window's end: outside
]


def toy_records() -> pd.DataFrame:
    rows = [
        (taxi, MIDNIGHT + BASE + t, lat, lon, occ)
        for taxi, records in TAXIS.items()
        for t, lon, lat, occ in records
    ]
    frame = pd.DataFrame(rows, columns=["taxi", "time", "lat", "lon", "occupied"])
    frame["taxi"] = pd.Categorical(frame["taxi"], categories=sorted(TAXIS))
    frame["occupied"] = frame["occupied"].astype(np.int8)
    return frame.sort_values(["taxi", "time"], ignore_index=True)


def toy_trips(pickups: list[tuple[int, float, float]] = PICKUPS) -> pd.DataFrame:
    """Only the pickup columns of :func:`rhcsumo.demand.history.trips` matter here."""
    return pd.DataFrame(
        {
            "taxi": pd.Categorical(["a"] * len(pickups), categories=sorted(TAXIS)),
            "pickup_time": np.array([MIDNIGHT + BASE + t for t, _, _ in pickups], dtype=np.int64),
            "pickup_lat": [lat for _, _, lat in pickups],
            "pickup_lon": [lon for _, lon, _ in pickups],
        }
    )


def toy_window(trips: pd.DataFrame | None = None):
    return historical_window(
        toy_records(),
        toy_trips() if trips is None else trips,
        ToyGeo(),
        PARTITION,
        DATE,
        BEGIN_S,
        END_S,
        PERIOD_S,
    )


def test_fleet_is_the_trace_fleet_rule():
    hw = toy_window()
    assert sorted(hw.fleet["trace_taxi"]) == ["a", "b", "c", "d"]  # e is never vacant
    assert hw.summary["taxis"] == 5  # every cab in service in the window
    assert hw.counts["trace_taxis_in_service_at_start"] == 2  # a and e
    assert hw.counts["trace_taxis_in_service_in_window"] == 5
    assert hw.counts["presence_without_vacant_record"] == 1  # e


def test_idle_and_occupied_km_by_hand():
    hw = toy_window()
    s = hw.summary
    # a: 0.02 lat; b: 0.10 lon + 0.02 lat (the pair of exactly gap_s counts); c: 0.01 lon;
    # d: 0.02 lon
    assert s["idle_km"] == pytest.approx(0.04 * KM_LAT + 0.13 * KM_LON)
    # b's pair that starts outside the box counts only here
    assert s["idle_km_unrestricted"] == pytest.approx(0.07 * KM_LAT + 0.13 * KM_LON)
    assert s["occupied_km"] == pytest.approx(0.08 * KM_LON)  # a's 0.07 and e's 0.01
    assert s["occupied_km_unrestricted"] == pytest.approx(0.08 * KM_LON)
    assert s["idle_km_per_taxi"] == pytest.approx(s["idle_km"] / 5)
    # every toy pair runs along one axis, so the GPS path is the Manhattan distance
    assert s["vacant_path_km"] == pytest.approx(s["idle_km"])
    assert s["vacant_taxi_hours"] > 0
    assert s["vacant_km_per_vacant_hour"] == pytest.approx(s["idle_km"] / s["vacant_taxi_hours"])
    assert s["vacant_km_per_vacant_hour_manhattan"] == pytest.approx(s["vacant_km_per_vacant_hour"])
    assert (s["kind"], s["demand_source"]) == ("historical", "trace")
    # pairs by the local hour of their start: 00:xx until b's pair at 3700 s
    by_hour = hw.idle_by_hour
    assert by_hour["hour"].tolist() == [0, 1]
    assert by_hour["idle_km"].to_numpy() == pytest.approx(
        [0.02 * KM_LAT + 0.13 * KM_LON, 0.02 * KM_LAT]
    )
    assert by_hour["idle_km_unrestricted"].to_numpy() == pytest.approx(
        [0.05 * KM_LAT + 0.13 * KM_LON, 0.02 * KM_LAT]
    )


def test_slots_vacant_requests_and_mismatch_by_hand():
    hw = toy_window()
    slots = hw.slots
    assert list(slots.columns)[:5] == ["slot", "start_s", "region", "vacant", "requests"]
    assert (slots["plan_supply"] == slots["vacant"]).all()  # no plan: the vacant taxis it saw
    assert slots["after_supply"].isna().all() and slots["predicted"].isna().all()
    assert slots["start_s"].unique().tolist() == [BASE + 1000, BASE + 1600, BASE + 2200]
    vacant = slots.pivot(index="slot", columns="region", values="vacant").to_numpy()
    requests = slots.pivot(index="slot", columns="region", values="requests").to_numpy()
    # slot 0: a (region 0) and b (600 s old record, region 1), not c (in the lake); slot 1: a
    # moved east, b outside the box, c and d west; slot 2: a's last record is 700 s old, b's
    # record is exactly at the slot's start
    np.testing.assert_array_equal(vacant, [[1, 1], [2, 1], [0, 1]])
    np.testing.assert_array_equal(requests, [[1, 2], [1, 0], [0, 1]])
    mismatch = slots.drop_duplicates("slot")["mismatch"].to_numpy()
    assert mismatch == pytest.approx([1 / 3, 2 / 3, 0.0])
    assert hw.summary["mismatch_mean"] == pytest.approx(1 / 3)
    assert hw.summary["mismatch_slots"] == 3
    assert hw.summary["requests_total"] == 5
    counts = hw.counts
    assert counts["trace_pickups_in_window"] == 7
    assert (counts["pickups_outside_box"], counts["pickups_off_road"]) == (1, 1)


def test_slots_without_requests_have_no_mismatch():
    hw = toy_window(toy_trips([]))
    assert hw.summary["requests_total"] == 0
    assert hw.slots["mismatch"].isna().all()
    assert np.isnan(hw.summary["mismatch_mean"])
    assert hw.summary["mismatch_slots"] == 0


def test_slot_starts_do_not_gain_a_slot_from_rounding():
    assert slot_starts(61200, 68400, 600).tolist() == [61200 + 600 * k for k in range(12)]
    assert slot_starts(0, 1000, 600).tolist() == [0, 600]
    with pytest.raises(ValueError, match="period_s"):
        historical_window(toy_records(), toy_trips(), ToyGeo(), PARTITION, DATE, 0, 10, 0)


def _is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_idle_per_hour_plot(tmp_path: Path):
    hw = toy_window()
    series = {
        "historical": hw.idle_by_hour.set_index("hour")["idle_km"],
        "rhc": pd.Series([1.5, 0.5], index=[0, 1]),
    }
    path = plot_idle_per_hour(series, tmp_path / "idle.png")
    assert path == tmp_path / "idle.png" and _is_png(path)
    assert plot_idle_per_hour({}, tmp_path / "none.png") is None
    assert plot_idle_per_hour({"x": pd.Series(dtype=float)}, tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def test_supply_demand_ratio_plot(tmp_path: Path):
    hw = toy_window()
    other = hw.slots.assign(vacant=hw.slots["vacant"][::-1].to_numpy())
    path = plot_supply_demand_ratio({"historical": hw.slots, "other": other}, tmp_path / "sd.png")
    assert path == tmp_path / "sd.png" and _is_png(path)
    assert plot_supply_demand_ratio({}, tmp_path / "none.png") is None
    no_requests = toy_window(toy_trips([])).slots
    assert plot_supply_demand_ratio({"x": no_requests}, tmp_path / "none.png") is None
    assert plot_supply_demand_ratio({"x": hw.slots.iloc[0:0]}, tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


# ----------------------------------------------------------------------------- real data

TRACES = DEFAULT_TRACES
SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"


@pytest.mark.slow
@pytest.mark.skipif(
    not (TRACES.is_dir() and SF_NET.is_file()), reason="no cabspotting traces or sf-north network"
)
def test_sf_north_evening_window_on_the_real_traces():
    from rhcsumo.demand.fleet import in_service_count, trace_fleet
    from rhcsumo.demand.replay import trace_requests
    from rhcsumo.demand.traces import load_traces
    from rhcsumo.network.geo import GeoNetwork
    from rhcsumo.network.road import load_network

    records = load_traces(TRACES, cache_dir=ROOT / ".cache").records
    trips = history.trips(records)
    geo = GeoNetwork(load_network(SF_NET))
    partition = GridPartition(*geo.lonlat_bbox, rows=4, cols=4)
    started = time.perf_counter()
    hw = historical_window(records, trips, geo, partition, DATE, 61200, 68400, 600)
    elapsed = time.perf_counter() - started
    s = hw.summary
    fleet = trace_fleet(records, geo, DATE, 61200, 68400, 600, 150)
    assert hw.slots["slot"].nunique() == 12
    assert s["taxis"] == fleet.counts["trace_taxis_in_service_in_window"] > 300
    assert sorted(hw.fleet["trace_taxi"]) == sorted(fleet.taxis["trace_taxi"])
    # the vacant taxis at the first slot are some of those in service then
    in_service = in_service_count(fleet.intervals, np.array([61200.0]))[0]
    assert 0.3 * in_service < hw.slots.query("slot == 0")["vacant"].sum() <= in_service
    # The run's 1,500 requests are these pickups less those whose pickup and drop-off snap to
    # the same edge (the regions of the grid cover the whole box either way).
    run = trace_requests(trips, geo, geo.edge_regions(partition), DATE, 61200, 68400, 150)
    assert run.counts["requests"] == 1500
    assert s["requests_total"] == run.counts["requests"] + run.counts["same_edge_dropped"]
    assert abs(s["requests_total"] - 1500) <= 150
    assert 0 < s["idle_km"] < s["idle_km_unrestricted"]
    assert 0 < s["mismatch_mean"] < 2
    print(
        f"\nhistorical 2008-05-20 17-19: {s['taxis']} taxis, {s['requests_total']} requests, "
        f"idle {s['idle_km']:.1f} km (unrestricted {s['idle_km_unrestricted']:.1f}), "
        f"occupied {s['occupied_km']:.1f} km, mismatch_mean {s['mismatch_mean']:.3f}, "
        f"{elapsed:.2f} s"
    )
