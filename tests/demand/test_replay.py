"""The request builders (rhcsumo.demand.replay) on hand-made traces and a toy geography: which
trips become requests, where, and what is counted (the fleet: tests/demand/test_fleet.py)."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from rhcsumo.demand import history
from rhcsumo.demand.model import DemandModel
from rhcsumo.demand.replay import (
    check_window_covered,
    local_midnight,
    model_requests,
    trace_requests,
)
from rhcsumo.demand.synthetic import REQUEST_COLUMNS
from rhcsumo.errors import ModelError, TraceError
from rhcsumo.network.geo import Snapped

DATE = "2008-05-20"  # a Tuesday
MIDNIGHT = 1_211_266_800  # 2008-05-20 07:00 UTC (PDT, UTC-7)
BEGIN_S, END_S = 61_200, 64_800  # 17:00-18:00 local
START = MIDNIGHT + BEGIN_S
MAX_SNAP_M = 150.0
GAP_S = 600.0


class ToyGeo:
    """Stands in for :class:`rhcsumo.network.geo.GeoNetwork` with what the builders call.

    The network's box is lon [0, 0.3] x lat [0, 0.1]; x-y is lon/lat times 1e5 (1e-5 degree is
    1 m). Three short edges w, m, e (lengths 100, 200, 300 m) have their midpoints at lon 0.05,
    0.15 and 0.25 on lat 0.05. A point snaps to the edge with the nearest midpoint if it is at
    most ``max_snap_m`` away, at position ``1 + distance`` (so positions tell points apart)."""

    network = SimpleNamespace(
        edge_ids=("w", "m", "e"),
        edge_mid_xy=np.array([[5000.0, 5000.0], [15000.0, 5000.0], [25000.0, 5000.0]]),
        edge_length_m=np.array([100.0, 200.0, 300.0]),
    )

    def to_xy(self, lonlat: np.ndarray) -> np.ndarray:
        return np.asarray(lonlat, dtype=float).reshape(-1, 2) * 1e5

    def in_boundary(self, lonlat: np.ndarray) -> np.ndarray:
        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        return (pts[:, 0] >= 0) & (pts[:, 0] <= 0.3) & (pts[:, 1] >= 0) & (pts[:, 1] <= 0.1)

    def _distances(self, xy: np.ndarray) -> np.ndarray:
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.linalg.norm(pts[:, None, :] - self.network.edge_mid_xy[None], axis=2)

    def snap(self, xy: np.ndarray, max_snap_m: float) -> Snapped:
        dist = self._distances(xy)
        edge = dist.argmin(axis=1)
        best = dist.min(axis=1)
        edge = np.where(best <= max_snap_m, edge, -1)
        return Snapped(edge, best, 1.0 + best)

    def nearest_midpoint_edge(self, xy: np.ndarray) -> np.ndarray:
        return self._distances(xy).argmin(axis=1)


EDGE_REGION = np.array([0, 1, 1])  # w in region 0; m and e in region 1


# the columns a trace request adds: its cab, and its traced twin for the plant check
TRACE_COLUMNS = ["trace_taxi", "dropoff_outside", "trace_ride_s", "trace_path_km"]


def at(edge: str, metres_north: float = 0.0) -> tuple[float, float]:
    """(lon, lat) of a point ``metres_north`` of an edge's midpoint."""
    lon = {"w": 0.05, "m": 0.15, "e": 0.25}[edge]
    return lon, 0.05 + metres_north * 1e-5


OFF_ROAD = (0.09, 0.05)  # in the box, 4 km from w (the nearest midpoint) and 6 km from m
OFF_ROAD_PICKUP = (0.10, 0.05)
OUTSIDE = (0.5, 0.05)  # east of the box: e's midpoint is the nearest
OUTSIDE_WEST_OF_E = (0.4, 0.05)

# (seconds after the window's start, (lon, lat), occupied), per taxi.
TAXIS = {
    # vacant 100 s before the start on w; picks up at +600 on w, drops off on m
    "a": [(-100, at("w"), 0), (600, at("w", 30), 1), (1200, at("m", 10), 0)],
    # occupied at the start; drops off on e at +300; a trip e -> off-road (nearest: w)
    "b": [(-50, at("w", 5), 1), (300, at("e"), 0), (900, at("e", 5), 1), (1500, OFF_ROAD, 0)],
    # picks up exactly at the window's start (its record there is occupied, so it is occupied
    # at the start), drops off outside the box at +400: enters there, on e
    "c": [(-300, at("m"), 0), (0, at("m", 20), 1), (400, OUTSIDE, 0)],
    # picks up 1 s before the start and exactly at the end: neither is a request
    "d": [
        (-200, at("w"), 0),
        (-1, at("w"), 1),
        (100, at("m"), 0),
        (3000, at("m"), 0),
        (3600, at("m"), 1),
        (3700, at("w"), 0),
    ],
    # off-road at the start (not in the fleet); picks up off-road, then outside the box
    "e": [
        (-100, OFF_ROAD_PICKUP, 0),
        (1000, OFF_ROAD_PICKUP, 1),
        (1300, at("m"), 0),
        (1800, OUTSIDE_WEST_OF_E, 1),
        (2000, at("w"), 0),
    ],
    # vacant at the start; a trip from w to w (one edge: no SUMO ride)
    "f": [(-100, at("w"), 0), (1200, at("w", 10), 1), (1500, at("w", 60), 0)],
    # its last record before the start is 700 s old: off duty; picks up at +600, like a
    "g": [(-700, at("m"), 0), (600, at("m", 40), 1), (900, at("w"), 0)],
    # vacant, its record exactly gap_s old: on duty; a trip e -> outside (nearest: e again)
    "h": [(-600, at("e"), 0), (2400, at("e"), 1), (2500, OUTSIDE, 0)],
    # occupied at the start, drops off exactly at the window's end: not in the fleet
    "i": [(-10, at("m"), 1), (3600, at("m"), 0)],
    # vacant, outside the box at the start
    "j": [(-5, OUTSIDE, 0), (100, OUTSIDE, 0)],
}


def records_frame(cabs: dict[str, list]) -> pd.DataFrame:
    """The records frame as rhcsumo.demand.traces builds it, sorted by taxi then time, from
    (seconds after the window's start, (lon, lat), occupied) per cab."""
    rows = [
        (taxi, START + t, lat, lon, occ)
        for taxi, recs in cabs.items()
        for t, (lon, lat), occ in recs
    ]
    frame = pd.DataFrame(rows, columns=["taxi", "time", "lat", "lon", "occupied"])
    frame["taxi"] = pd.Categorical(frame["taxi"], categories=sorted(cabs))
    frame["time"] = frame["time"].astype(np.int64)
    frame["occupied"] = frame["occupied"].astype(np.int8)
    return frame.sort_values(["taxi", "time"], ignore_index=True)


def records() -> pd.DataFrame:
    return records_frame(TAXIS)


def requests():
    return trace_requests(
        history.trips(records()), ToyGeo(), EDGE_REGION, DATE, BEGIN_S, END_S, MAX_SNAP_M
    )


# ----------------------------------------------------------------------------- local midnight


@pytest.mark.parametrize(
    ("date", "unix_s"),
    [
        ("2008-05-20", 1_211_266_800),  # PDT: 07:00 UTC
        ("2008-01-15", 1_200_384_000),  # PST: 08:00 UTC
        ("2008-03-09", 1_205_049_600),  # the spring-forward day starts in PST
        ("2008-03-10", 1_205_132_400),  # ... and lasts 23 h
        ("2008-11-02", 1_225_609_200),  # the fall-back day starts in PDT
        ("2008-11-03", 1_225_699_200),  # ... and lasts 25 h
    ],
)
def test_local_midnight_is_los_angeles_wall_clock(date: str, unix_s: int):
    assert local_midnight(date) == unix_s


# ----------------------------------------------------------------------------- requests


def test_requests_in_the_window_by_hand():
    window = requests()
    frame = window.requests
    assert list(frame.columns) == [*REQUEST_COLUMNS, *TRACE_COLUMNS]
    # c at the window's start (begin included); a and g at +600 (tie: trips' order, a first);
    # b at +900. d's pickups at -1 s and exactly at the end are out.
    assert frame["request_id"].tolist() == ["r000000", "r000001", "r000002", "r000003"]
    assert frame["trace_taxi"].tolist() == ["c", "a", "g", "b"]
    assert frame["time_s"].tolist() == [61200.0, 61800.0, 61800.0, 62100.0]
    assert frame["origin_edge"].tolist() == ["m", "w", "m", "e"]
    assert frame["destination_edge"].tolist() == ["e", "m", "w", "w"]
    assert frame["origin_region"].tolist() == [1, 0, 1, 1]
    assert frame["destination_region"].tolist() == [1, 1, 0, 0]
    # origins at the snapped position (1 + distance); x-y of the origin edge's midpoint
    assert frame["origin_pos_m"].to_numpy() == pytest.approx([21.0, 31.0, 41.0, 6.0])
    assert frame["origin_x"].tolist() == [15000.0, 5000.0, 15000.0, 25000.0]
    assert frame["origin_y"].tolist() == [5000.0] * 4
    # drop-offs outside the area (c: east of the box; b: off-road in the box) go to the edge
    # with the nearest midpoint, at its middle, and are flagged
    assert frame["destination_pos_m"].to_numpy() == pytest.approx([150.0, 11.0, 1.0, 50.0])
    assert frame["dropoff_outside"].tolist() == [True, False, False, True]


def test_request_counts_by_hand():
    counts = requests().counts
    assert counts == {
        # c, a, g, b, e (off-road), f, e (outside the box), h
        "trace_pickups_in_window": 8,
        "pickups_outside_network": 2,  # e's two: off-road and outside the box
        # f (w -> w) and h (e -> outside, whose nearest edge is e again)
        "same_edge_dropped": 2,
        # c and b; h's outside drop-off is counted as a same-edge drop only
        "dropoffs_outside_network": 2,
        "requests": 4,
    }


def test_pickup_beyond_max_snap_is_dropped_and_counted():
    # with max_snap_m = 35 m: g's pickup (40 m from m) is off-road, a's (30 m) and c's (20 m)
    # are not; f's drop-off (60 m from w) is now off-road too, goes to w, its origin: same edge
    tight = trace_requests(
        history.trips(records()), ToyGeo(), EDGE_REGION, DATE, BEGIN_S, END_S, 35.0
    )
    assert tight.requests["trace_taxi"].tolist() == ["c", "a", "b"]
    assert tight.requests["request_id"].tolist() == ["r000000", "r000001", "r000002"]
    assert tight.counts == {
        "trace_pickups_in_window": 8,
        "pickups_outside_network": 3,
        "same_edge_dropped": 2,
        "dropoffs_outside_network": 2,
        "requests": 3,
    }


def test_request_ids_are_deterministic_and_follow_time_then_trip_order():
    first, second = requests().requests, requests().requests
    pd.testing.assert_frame_equal(first, second)
    # the same trips in another row order: the times without ties keep their ids, and the tie
    # at +600 s (a, g) follows the order of the rows
    trips = history.trips(records())
    shuffled = trace_requests(
        trips.iloc[::-1].reset_index(drop=True),
        ToyGeo(),
        EDGE_REGION,
        DATE,
        BEGIN_S,
        END_S,
        MAX_SNAP_M,
    ).requests
    assert shuffled["trace_taxi"].tolist() == ["c", "g", "a", "b"]
    assert shuffled["request_id"].tolist() == first["request_id"].tolist()


def test_window_without_any_request_is_an_empty_frame_and_a_warning(caplog):
    trips = history.trips(records())
    caplog.set_level(logging.WARNING, logger="rhcsumo.demand.synthetic")
    # 17:45-17:50: d's trip at the end of the hour is later, h's at +2400 is earlier
    window = trace_requests(
        trips, ToyGeo(), EDGE_REGION, DATE, BEGIN_S + 2700, BEGIN_S + 3000, MAX_SNAP_M
    )
    assert window.requests.empty
    assert list(window.requests.columns) == [*REQUEST_COLUMNS, *TRACE_COLUMNS]
    assert window.counts["requests"] == 0
    assert "no requests in the window" in caplog.text


# ----------------------------------------------------------------------------- window check


def pickups_at(*seconds: int) -> pd.DataFrame:
    return pd.DataFrame({"pickup_time": np.array([START + s for s in seconds], dtype=np.int64)})


def test_window_check_edges(caplog):
    caplog.set_level(logging.WARNING, logger="rhcsumo.demand.replay")
    # first pickup at +0, last at +3599: the window [0, 3600) is covered exactly, no warning
    check_window_covered(pickups_at(0, 3599), DATE, BEGIN_S, END_S)
    assert caplog.text == ""
    # a window ending at the first pickup holds none of them (the end is excluded)
    with pytest.raises(TraceError, match="is outside the traces"):
        check_window_covered(pickups_at(3600, 5000), DATE, BEGIN_S, END_S)
    # a window starting at the last pickup holds it (the start is included): only partly inside
    check_window_covered(pickups_at(-5000, 0), DATE, BEGIN_S, END_S)
    assert "only partly inside the traces" in caplog.text
    caplog.clear()
    # a window starting 1 s after the last pickup holds none
    with pytest.raises(TraceError, match=r"17:00-18:00 is outside the traces"):
        check_window_covered(pickups_at(-5000, -1), DATE, BEGIN_S, END_S)
    # the last pickup 1 s before the end: the window reaches 1 s past the traces
    check_window_covered(pickups_at(0, 3598), DATE, BEGIN_S, END_S)
    assert "only partly inside" in caplog.text
    with pytest.raises(TraceError, match="hold no trip"):
        check_window_covered(pickups_at(), DATE, BEGIN_S, END_S)


def test_window_check_names_the_range_in_local_time():
    with pytest.raises(TraceError) as err:
        check_window_covered(pickups_at(-86_400, -86_400 + 60), DATE, BEGIN_S, END_S)
    message = str(err.value)
    assert "demand.date 2008-05-20, 17:00-18:00" in message
    assert "from 2008-05-19 17:00 to 2008-05-19 17:01 local time" in message


# ----------------------------------------------------------------------------- model requests


class RecordingRng:
    """A numpy Generator that records the Poisson means and destination weights it is given."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.means: list[np.ndarray] = []
        self.uniform_bounds: list[tuple[float, float]] = []
        self.weights: list[np.ndarray] = []

    def poisson(self, mean):
        self.means.append(np.array(mean, dtype=float))
        return self.rng.poisson(mean)

    def uniform(self, lo, hi, size):
        self.uniform_bounds.append((lo, hi))
        return self.rng.uniform(lo, hi, size=size)

    def choice(self, a, p=None):
        if p is not None:
            self.weights.append(np.array(p, dtype=float))
        return self.rng.choice(a, p=p)


def toy_model(weekend_rates: float = np.nan) -> DemandModel:
    """Three regions, one-hour demand slots and half-hour mobility slots. Weekday rates per
    hour h: region 0 h, region 1 10 h, region 2 (no edge in the toy network) 50; NaN in
    region 0 at 18:00. Mobility: from region 0 half to region 1 and half to region 2 in the
    first half of each hour, all to region 0 in the second half; region 1 all to region 0."""
    n, s1, s2 = 3, 24, 48
    r = np.full((2, s1, n), weekend_rates)
    hours = np.arange(s1, dtype=float)
    r[0] = np.column_stack([hours, 10 * hours, np.full(s1, 50.0)])
    r[0, 18, 0] = np.nan
    C = np.broadcast_to(np.eye(n), (2, s2, n, n)).copy()
    C[0, 0::2, 0] = [0.0, 0.5, 0.5]
    C[0, 1::2, 0] = [1.0, 0.0, 0.0]
    C[0, :, 1] = [1.0, 0.0, 0.0]
    zeros = np.zeros((2, s1, n))
    return DemandModel(
        slot_s=3600,
        mobility_slot_s=1800,
        bootstrap=1,
        seed=0,
        partition={"kind": "grid"},
        days={"weekday": [DATE], "weekend": []},
        r_mean=r,
        r_var=zeros,
        r_lo=r,
        r_hi=r,
        dp_mean=zeros,
        dp_var=zeros,
        pd=zeros,
        C=C,
        C_no_trips=np.zeros((2, s2, n), dtype=bool),
    )


# edges w (region 0), m and e (region 1); region 2 has none
MODEL_EDGE_REGION = np.array([0, 1, 1])


def test_model_requests_means_are_the_rates_times_the_share_of_each_slot():
    rng = RecordingRng(1)
    # 16:30-18:15: half of slot 16, all of 17, a quarter of 18
    begin, end = 16 * 3600 + 1800, 18 * 3600 + 900
    window = model_requests(rng, toy_model(), ToyGeo(), MODEL_EDGE_REGION, DATE, begin, end)
    np.testing.assert_allclose(rng.means[0], [8.0, 80.0, 0.0])  # region 2 has no edge
    np.testing.assert_allclose(rng.means[1], [17.0, 170.0, 0.0])
    np.testing.assert_allclose(rng.means[2], [0.0, 45.0, 0.0])  # NaN is no demand
    assert len(rng.means) == 3
    assert rng.uniform_bounds == [(begin, 17 * 3600), (17 * 3600, 18 * 3600), (18 * 3600, end)]
    frame = window.requests
    assert frame["time_s"].is_monotonic_increasing
    assert frame["time_s"].between(begin, end, inclusive="left").all()
    assert frame["request_id"].tolist() == [f"r{i:06d}" for i in range(len(frame))]
    assert set(frame["origin_region"]) <= {0, 1} and set(frame["destination_region"]) <= {0, 1}


def test_model_requests_draw_destinations_from_the_row_of_their_mobility_slot():
    rng = RecordingRng(2)
    begin, end = 17 * 3600, 18 * 3600
    window = model_requests(rng, toy_model(), ToyGeo(), MODEL_EDGE_REGION, DATE, begin, end)
    frame = window.requests
    # region 0's row is [0, .5, .5] in the first half hour: region 2 has no edge, so all of it
    # goes to region 1; in the second half hour [1, 0, 0]: to region 0, on w, its only edge,
    # which is the origin itself, so those requests are dropped as same-edge
    from_0 = frame[frame["origin_region"] == 0]
    assert (from_0["time_s"] < 17 * 3600 + 1800).all()
    assert (from_0["destination_region"] == 1).all()
    # region 1 goes to region 0 (w) in both halves
    from_1 = frame[frame["origin_region"] == 1]
    assert (from_1["destination_edge"] == "w").all()
    assert window.counts["same_edge_dropped"] >= 1
    assert window.counts["requests"] == len(frame)
    expected_rows = {(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)}
    assert {tuple(w) for w in rng.weights} == expected_rows


def test_model_requests_are_reproducible_by_seed():
    model, geo = toy_model(), ToyGeo()
    one = model_requests(np.random.default_rng(5), model, geo, MODEL_EDGE_REGION, DATE, 0, 7200)
    two = model_requests(np.random.default_rng(5), model, geo, MODEL_EDGE_REGION, DATE, 0, 7200)
    pd.testing.assert_frame_equal(one.requests, two.requests)


def test_model_without_the_dates_day_type_is_an_error():
    # 2008-05-24 is a Saturday; the model has no weekend data
    with pytest.raises(ModelError, match=r"no weekend data for demand\.date 2008-05-24"):
        model_requests(
            np.random.default_rng(0), toy_model(), ToyGeo(), MODEL_EDGE_REGION, "2008-05-24", 0, 60
        )
    # with weekend rates of 0 there is simply no request
    window = model_requests(
        np.random.default_rng(0),
        toy_model(weekend_rates=0.0),
        ToyGeo(),
        MODEL_EDGE_REGION,
        "2008-05-24",
        0,
        3600,
    )
    assert window.requests.empty and window.counts == {"requests": 0, "same_edge_dropped": 0}
