"""Zone-hour tables and OD matrices: counts become exactly that many requests in their slots and
zones (seeded), destinations follow the slot's drop-offs, and bad rows are counted by reason."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rhcsumo.demand.history import day_number
from rhcsumo.demand.sources import counts
from rhcsumo.demand.sources.counts import read_od_matrix, read_zone_hours
from rhcsumo.demand.sources.schema import REQUEST_SCHEMA
from rhcsumo.errors import DemandSourceError

ZONES = ("A", "B", "C")
TABLE = """time,zone,pickups,dropoffs
2024-01-05 17:00,A,30,0
2024-01-05 17:00,B,20,40
2024-01-05 18:00,A,5,1
2024-01-05 18:00,C,7,0
2024-01-06 09:00,C,4,4
junk,A,1,1
2024-01-05 18:00,D,1,1
2024-01-05 18:00,,1,1
2024-01-05 18:00,B,-1,1
2024-01-05 18:00,B,many,1
"""


def _write(tmp_path: Path, text: str, name: str = "table.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_zone_hours_counts_slots_destinations_and_bad_rows(tmp_path):
    path = _write(tmp_path, TABLE)
    records = read_zone_hours(path, np.random.default_rng(1), ZONES, "America/Chicago")
    r = records.requests
    assert dict(r.dtypes.astype(str)) == REQUEST_SCHEMA
    report = records.report
    assert report.rows == 10
    assert report.bad == {
        "unparseable_time": 1,
        "unknown_zone": 1,
        "missing_zone": 1,
        "bad_count": 2,
    }
    assert report.samples["unknown_zone"] == ["table.csv:8"]
    assert report.samples["bad_count"] == ["table.csv:10", "table.csv:11"]
    # exactly the counted pickups, per zone and slot, at times inside their slot
    d0 = day_number("2024-01-05")
    slot = (r["day"] - d0) * 24 + r["time_s"] // 3600
    got = r.groupby([slot, "origin_zone"]).size().to_dict()
    assert got == {(17, "A"): 30, (17, "B"): 20, (18, "A"): 5, (18, "C"): 7, (33, "C"): 4}
    # 17:00: only B has drop-offs, so every destination is B; 18:00: only A has them
    assert set(r.loc[slot == 17, "destination_zone"]) == {"B"}
    assert set(r.loc[slot == 18, "destination_zone"]) == {"A"}
    assert r["dropoff_s"].isna().all() and records.has_days
    # the drop-offs are their own events, per zone and slot
    drops = records.dropoffs
    d_slot = (drops["day"] - d0) * 24 + drops["time_s"] // 3600
    assert drops.groupby([d_slot, "zone"]).size().to_dict() == {
        (17, "B"): 40,
        (18, "A"): 1,
        (33, "C"): 4,
    }
    # sorted by time, and the same draws from the same seed
    assert (np.diff(r["day"] * 86_400 + r["time_s"]) >= 0).all()
    again = read_zone_hours(path, np.random.default_rng(1), ZONES, "America/Chicago").requests
    assert again.equals(r)


def test_zone_hours_without_dropoffs_and_fractional_counts(tmp_path):
    text = "date,hour,zone,trips\n2024-01-05,8,A,2.5\n2024-01-05,8,B,7.5\n"
    sizes, dest_b = [], []
    for seed in range(200):
        r = read_zone_hours(_write(tmp_path, text), np.random.default_rng(seed), ZONES, "UTC")
        r = r.requests
        sizes.append(len(r))
        dest_b.append((r["destination_zone"] == "B").mean())
        assert ((r["time_s"] >= 8 * 3600) & (r["time_s"] < 9 * 3600)).all()
    # 2 or 3 plus 7 or 8 requests; a count's fraction is the chance of one more
    assert set(sizes) == {9, 10, 11}
    drawn = counts._whole(np.random.default_rng(0), np.full(40_000, 2.25), path=Path("t"))
    assert set(drawn) == {2, 3} and drawn.mean() == pytest.approx(2.25, abs=0.01)
    # without drop-offs, destinations follow the slot's pickups: B takes 7.5 / 10
    assert np.mean(dest_b) == pytest.approx(0.75, abs=0.03)


def test_hours_of_a_typical_day_need_a_date(tmp_path):
    path = _write(tmp_path, "hour,zone,pickups\n0,A,1\n23,B,2\n24,B,1\n7.5,A,1\n")
    with pytest.raises(DemandSourceError, match=r"set source.date"):
        read_zone_hours(path, np.random.default_rng(0), ZONES, "UTC")
    records = read_zone_hours(path, np.random.default_rng(0), ZONES, "UTC", date="2024-02-01")
    assert not records.has_days
    assert (records.requests["day"] == day_number("2024-02-01")).all()
    assert records.report.bad == {"unparseable_time": 2}
    assert records.report.samples["unparseable_time"] == ["table.csv:4", "table.csv:5"]


def test_od_matrix_counts_per_pair_other_days_and_errors(tmp_path):
    text = """slot_start,origin,destination,count
2024-01-05T17:00:00-06:00,A,B,3
2024-01-05T17:30:00-06:00,B,A,2
2024-01-06T08:00:00-06:00,A,C,5
2024-01-05T17:00:00-06:00,A,Z,1
2024-01-05T17:00:00-06:00,A,B,1e9
"""
    path = _write(tmp_path, text)
    d0 = day_number("2024-01-05")
    records = read_od_matrix(
        path, np.random.default_rng(0), ZONES, "America/Chicago", slot_s=1800, days=(d0, d0)
    )
    r = records.requests
    pairs = r.groupby(["origin_zone", "destination_zone"]).size().to_dict()
    assert pairs == {("A", "B"): 3, ("B", "A"): 2}
    first = r["origin_zone"] == "A"
    assert ((r.loc[first, "time_s"] >= 61200) & (r.loc[first, "time_s"] < 63000)).all()
    assert ((r.loc[~first, "time_s"] >= 63000) & (r.loc[~first, "time_s"] < 64800)).all()
    assert records.report.bad == {"unknown_zone": 1, "bad_count": 1, "other_days": 1}
    assert records.report.samples["other_days"] == ["table.csv:4"]
    with pytest.raises(DemandSourceError, match=r"zone ids need source.zone_file"):
        read_od_matrix(path, np.random.default_rng(0), None, "UTC")
    with pytest.raises(DemandSourceError, match="no column for count"):
        read_od_matrix(
            _write(tmp_path, "time,origin,destination\n2024-01-05 17:00,A,B\n", "x.csv"),
            np.random.default_rng(0),
            ZONES,
            "UTC",
        )


def test_a_table_too_big_to_draw_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(counts, "MAX_DRAWN", 100)
    path = _write(tmp_path, "time,zone,pickups\n2024-01-05 17:00,A,60\n2024-01-05 18:00,B,41\n")
    with pytest.raises(DemandSourceError, match="add up to 101 requests, more than the 100"):
        read_zone_hours(path, np.random.default_rng(0), ZONES, "UTC")


def test_destinations_are_drawn_within_their_slot_by_weight():
    slot = np.array([7, 3, 7, 3, 9, 7])
    weights = np.array([1.0, 0.0, 3.0, 0.0, 0.0, 0.0])  # slot 3 and 9: no drop-offs
    fallback = np.array([5.0, 1.0, 5.0, 3.0, 2.0, 5.0])
    rows = np.repeat(np.arange(6), 20_000)
    drawn = counts._draw_in_slot(np.random.default_rng(2), slot, weights, fallback, rows)
    assert (slot[drawn] == slot[rows]).all()
    assert not np.isin(drawn[slot[rows] == 7], [5]).any()  # zero weight, never drawn
    in7 = drawn[slot[rows] == 7]
    assert (in7 == 2).mean() == pytest.approx(0.75, abs=0.01)
    in3 = drawn[slot[rows] == 3]  # all-zero weights: the fallback, 1 : 3
    assert (in3 == 3).mean() == pytest.approx(0.75, abs=0.01)
    assert (drawn[slot[rows] == 9] == 4).all()
