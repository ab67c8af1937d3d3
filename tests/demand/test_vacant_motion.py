"""The traced cabs' vacant movement (pure, hand-made traces): the path along the GPS samples,
transitions over a horizon only while a cab stays vacant and on duty, the pools a draw falls
back through, the days a run learns from."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rhcsumo.demand import history
from rhcsumo.demand.replay import local_midnight
from rhcsumo.demand.vacant_motion import (
    Transitions,
    affine_lonlat_to_xy,
    apply_affine,
    learn_for_window,
    learn_vacant_motion,
    vacant_transitions,
)

DLON = 0.001  # one step east: 88.10 m at San Francisco's latitude
STEP_KM = DLON * history.KM_PER_DEG_LON


def _records(rows: list[tuple[str, int, float, float, int]]) -> pd.DataFrame:
    """(taxi, time, lon, lat, occupied) rows, sorted by taxi then time."""
    frame = pd.DataFrame(rows, columns=["taxi", "time", "lon", "lat", "occupied"])
    frame["taxi"] = frame["taxi"].astype("category")
    frame["time"] = frame["time"].astype(np.int64)
    frame["occupied"] = frame["occupied"].astype(np.int8)
    return frame.sort_values(["taxi", "time"], kind="stable").reset_index(drop=True)


def test_the_path_is_straight_lines_between_samples_not_manhattan():
    # a: 3-4-5 triangle legs in km (east 3 km, then north 4 km: one leg of 5 km straight);
    # b's second record comes after a gap
    lon3 = 3 / history.KM_PER_DEG_LON
    lat4 = 4 / history.KM_PER_DEG_LAT
    records = _records(
        [
            ("a", 0, 0.0, 0.0, 0),
            ("a", 60, lon3, lat4, 0),
            ("b", 0, 0.0, 0.0, 0),
            ("b", 700, 1, 0, 0),
        ]
    )
    assert history.pair_values_per_record(records, 600, ("straight_km",))[
        0
    ].tolist() == pytest.approx([5.0, 0, 0, 0])
    assert history.pair_km_per_record(records, 600)[0] == pytest.approx(7.0)


def test_a_transition_ends_at_the_horizon_or_at_a_pickup_while_the_cab_is_on_duty():
    # a drives east one step a minute; at 180 s it picks up a passenger
    records = _records(
        [("a", 60 * k, DLON * k, 37.8, 1 if k == 3 else 0) for k in range(5)]
        + [("b", 0, 0.0, 37.8, 0), ("b", 60, DLON, 37.8, 0), ("b", 900, 2 * DLON, 37.8, 0)]
    )
    found = vacant_transitions(records, horizon_s=90.0, gap_s=600)
    # a's record 0 ends at 90 s, halfway from record 1 to 2 (1.5 steps); record 1 at 150 s,
    # halfway from record 2 to the occupied record 3 (still vacant then); record 2's horizon
    # (270 s) comes after the pickup at 180 s: it ends there, after 60 s. Record 3 (occupied)
    # and a's last start none; b's would cross a gap
    assert found.origin.tolist() == [0, 1, 2]
    assert found.lonlat1[:, 0].tolist() == pytest.approx([1.5 * DLON, 2.5 * DLON, 3 * DLON])
    assert found.path_km.tolist() == pytest.approx([1.5 * STEP_KM, 1.5 * STEP_KM, STEP_KM])
    assert found.duration_s.tolist() == pytest.approx([90.0, 90.0, 60.0])
    # only from cabs that stayed vacant through the record after the horizon: record 0 alone
    vacant_only = vacant_transitions(records, 90.0, 600, until_pickup=False)
    assert vacant_only.origin.tolist() == [0]
    assert vacant_only.duration_s.tolist() == [90.0]
    assert vacant_transitions(records, 90.0, 600, origins=np.arange(8) != 0).origin.tolist() == [
        1,
        2,
    ]
    assert len(vacant_transitions(records, 90.0, 600, np.arange(8) != 0, until_pickup=False)) == 0
    with pytest.raises(ValueError, match="horizon_s must be > 0"):
        vacant_transitions(records, 0.0)


def test_a_pickup_after_a_gap_or_by_another_cab_ends_no_transition():
    # c: vacant at 0 and 60, then its next record (occupied) only after a gap; d: vacant at 0
    # and its only other record is occupied 30 s later; e: occupied first, then vacant
    records = _records(
        [
            ("c", 0, 0.0, 37.8, 0),
            ("c", 60, DLON, 37.8, 0),
            ("c", 1000, 2 * DLON, 37.8, 1),
            ("d", 0, 0.0, 37.8, 0),
            ("d", 30, DLON, 37.8, 1),
            ("e", 0, 0.0, 37.8, 1),
            ("e", 20, DLON, 37.8, 0),
        ]
    )
    found = vacant_transitions(records, horizon_s=120.0, gap_s=600)
    # c's pickup lies beyond the gap; d's comes after 30 s; e's vacant record is its last
    assert found.origin.tolist() == [3]
    assert found.duration_s.tolist() == [30.0]
    assert found.path_km.tolist() == pytest.approx([STEP_KM])


def test_an_affine_map_is_recovered_exactly():
    rng = np.random.default_rng(3)
    lonlat = rng.random((10, 2))
    matrix = np.array([[88_000.0, 1.0], [2.0, 111_000.0], [5.0, -7.0]])
    fitted = affine_lonlat_to_xy(lonlat, apply_affine(matrix, lonlat))
    assert fitted == pytest.approx(matrix)


def _transitions(origins: list[tuple[float, float]], ends: list[tuple[float, float]], time: int):
    n = len(origins)
    return Transitions(
        np.arange(n),
        np.full(n, time, np.int64),
        np.array(origins),
        np.array(ends),
        np.ones(n),
        np.full(n, 120.0),
    )


def test_a_draw_uses_the_cell_then_the_region_then_the_hour_then_everything():
    # network x-y = lon/lat in km; at 17:00 local: 4 transitions from cell (0, 0) going east
    # 500 m, 1 from cell (1, 0) going north 20 m (a stay, shorter than dwell_m)
    t17 = int(local_midnight("2008-05-20")) + 17 * 3600
    origins = [(0.1, 0.1)] * 4 + [(1.2, 0.1)]
    ends = [(0.6, 0.1)] * 4 + [(1.2, 0.12)]
    motion = learn_vacant_motion(
        _transitions(origins, ends, t17),
        lambda p: np.asarray(p) * 1000.0,
        lambda xy: np.zeros(len(xy), np.int64),  # one region
        1,
        horizon_s=120.0,
        cell_m=1000.0,
        min_samples=2,
        dwell_m=50.0,
    )
    assert motion.grid_shape == (2, 1) and motion.cell.tolist() == [0, 0, 0, 0, 1]
    xy = np.array([[500.0, 500.0], [1500.0, 500.0], [5000.0, 0.0]])
    dxy, stay, level, _ = motion.draw(np.random.default_rng(0), xy, 17, np.zeros(3, np.int64))
    # cell 0 has 4 >= 2; cell 1 only 1: its region's 5; outside the grid: the region too
    assert level.tolist() == [0, 1, 1]
    assert dxy[0].tolist() == pytest.approx([500.0, 0.0]) and not stay[0]
    # at 18:00 nothing was learned: every transition
    _, _, level, _ = motion.draw(np.random.default_rng(0), xy, 18, np.zeros(3, np.int64))
    assert level.tolist() == [3, 3, 3]
    # the same seed, the same draws; stays are the short ones
    many = np.repeat(xy[1:2], 200, axis=0)
    a = motion.draw(np.random.default_rng(5), many, 17, np.zeros(200, np.int64))
    b = motion.draw(np.random.default_rng(5), many, 17, np.zeros(200, np.int64))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.array_equal(a[1], np.hypot(a[0][:, 0], a[0][:, 1]) < 50.0)
    assert 0 < a[1].sum() < 200


class _Geo:
    """A network whose x-y are lon/lat times 1000 and whose box is lon, lat in [0, 1]."""

    def __init__(self) -> None:
        lonlat = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
        self._lonlat = lonlat
        self.network = type("Net", (), {"edge_mid_xy": lonlat * 1000.0})()

    def edge_lonlat(self) -> np.ndarray:
        return self._lonlat

    def in_boundary(self, lonlat: np.ndarray) -> np.ndarray:
        p = np.asarray(lonlat).reshape(-1, 2)
        return (p >= 0).all(axis=1) & (p <= 1).all(axis=1)


def test_a_run_learns_from_its_day_type_and_hours_without_its_own_date_when_held_out():
    rows = []
    for date, cab in [("2008-05-20", "tue"), ("2008-05-21", "wed"), ("2008-05-24", "sat")]:
        t = int(local_midnight(date)) + 17 * 3600
        rows += [(cab, t + 60 * k, 0.1 + 0.01 * k, 0.5, 0) for k in range(4)]
    t = int(local_midnight("2008-05-21")) + 12 * 3600  # noon: outside the window's hours
    rows += [("noon", t + 60 * k, 0.1, 0.5, 0) for k in range(4)]
    t = int(local_midnight("2008-05-21")) + 17 * 3600  # leaves the box
    rows += [("out", t + 60 * k, 0.5 + 0.25 * k, 0.5, 0) for k in range(5)]
    records = _records(rows)

    def learn(**kw):
        return learn_for_window(
            records,
            _Geo(),
            lambda xy: np.zeros(len(xy), np.int64),
            1,
            "2008-05-20",
            61_200.0,
            64_800.0,
            horizon_s=60.0,
            cell_m=500.0,
            min_samples=1,
            dwell_m=5.0,
            **kw,
        )

    # a cab's 4 records give 2 transitions of 60 s (one ending on the last record needs the
    # record after it); 'out' has 3 from inside the box, the third ending outside it
    held = learn(held_out=True)
    assert held.counts == {
        "days": 1,
        "transitions": 2 + 2,
        "transitions_leaving_area": 1,
        "transitions_to_pickup": 0,
    }
    assert sorted(held.dxy[:, 0].tolist()) == pytest.approx([10.0] * 2 + [250.0] * 2)
    assert learn().counts["transitions"] == 2 + 2 + 2
    assert learn(exclude_dates=["2008-05-21"]).counts["days"] == 1
    with pytest.raises(ValueError, match="no vacant transition of the traces"):
        learn(held_out=True, exclude_dates=["2008-05-21"])
