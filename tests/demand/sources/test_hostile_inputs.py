"""Other cities' files, as an audit threw them at the readers: empty tables, zero-padded zone
ids, dates that end in an offset-like -05, trailing commas, semicolons, portal headers, blank
drop-offs, the repeated DST hour, dates outside the source, and drop-offs on another continent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.demand.history import day_number
from rhcsumo.demand.sources.counts import read_zone_hours
from rhcsumo.demand.sources.placement import check_covered
from rhcsumo.demand.sources.tables import match_zones, parse_times
from rhcsumo.demand.sources.trips import read_trip_records
from rhcsumo.errors import DemandSourceError


def _write(tmp_path: Path, text: str, name: str = "t.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_an_empty_table_is_zero_rows_and_then_a_clear_error(tmp_path):
    csv = _write(tmp_path, "pickup_time,pickup_zone,dropoff_zone\n")
    pd.DataFrame(
        {
            "pickup_time": pd.Series([], dtype="datetime64[ns]"),
            "PULocationID": [],
            "DOLocationID": [],
        }
    ).to_parquet(tmp_path / "t.parquet")
    for path in (csv, tmp_path / "t.parquet"):
        records = read_trip_records(path, "UTC", zones=("1", "2"))
        assert records.report.rows == 0 and records.requests.empty
        with pytest.raises(DemandSourceError, match=r"outside demand.source .*: it has no row"):
            check_covered(records, "2024-01-05", 0, 86_400, path)


def test_zero_padded_zone_ids_match_either_way():
    ids = np.array(["7", "007", "6075010100", "42", None, "x"], dtype=object)
    got = match_zones(ids, ("007", "06075010100", "42"))
    assert list(got) == ["007", "007", "06075010100", "42", None, "x"]
    assert list(match_zones(np.array(["007"], dtype=object), ("7", "8"))) == ["7"]
    # two zones of one number: no guess
    assert list(match_zones(np.array(["7"], dtype=object), ("07", "007"))) == ["7"]


def test_a_date_alone_is_local_midnight_not_an_offset():
    day, second, ok, _ = parse_times(
        pd.Series(["2024-01-05", "2024-01-05T00:00:00-05:00"]), "America/New_York"
    )
    assert ok.all() and list(day) == [day_number("2024-01-05")] * 2 and list(second) == [0.0, 0.0]
    dates = pd.Series([pd.Timestamp("2024-01-05").date()], dtype=object)  # Parquet date32
    assert parse_times(dates, "America/New_York")[1][0] == 0.0


def test_numbers_with_a_time_format_and_the_repeated_dst_hour(tmp_path):
    day, second, ok, _ = parse_times(pd.Series([2024010517]), "UTC", "%Y%m%d%H")
    assert ok.all() and day[0] == day_number("2024-01-05") and second[0] == 17 * 3600
    text = """pickup_time,dropoff_time,pickup_lon,pickup_lat,dropoff_lon,dropoff_lat
2024-11-03T01:30:00-07:00,2024-11-03T01:10:00-08:00,-122.41,37.79,-122.40,37.80
2024-11-03T01:30:00-08:00,2024-11-03T01:10:00-08:00,-122.41,37.79,-122.40,37.80
"""
    records = read_trip_records(_write(tmp_path, text), "America/Los_Angeles")
    # 01:30 PDT to 01:10 PST is 40 minutes later; 01:30 PST to 01:10 PST is before its pickup
    assert len(records.requests) == 1 and records.report.bad == {"dropoff_before_pickup": 1}
    assert records.report.samples["dropoff_before_pickup"] == ["t.csv:3"]


def test_trailing_commas_semicolons_and_portal_headers(tmp_path):
    text = (
        "pickup_time,pickup_zone,dropoff_zone\n2024-01-05 17:00:00,a,b,\n2024-01-05 18:00:00,a,b\n"
    )
    records = read_trip_records(_write(tmp_path, text), "UTC", zones=("a", "b"))
    assert len(records.requests) == 2 and not records.report.bad
    text = (
        "pickup_time;pickup_lon;pickup_lat;dropoff_lon;dropoff_lat\n"
        "2024-01-05 17:00;-87.6;41.8;-87.7;41.9\n"
    )
    assert len(read_trip_records(_write(tmp_path, text, "s.csv"), "UTC").requests) == 1
    text = (
        "Trip ID,Trip Start Timestamp,Pickup Centroid Latitude,Pickup Centroid Longitude,"
        "Dropoff Centroid Latitude,Dropoff Centroid Longitude\n"
        "x1,01/05/2024 05:00:00 PM,41.88,-87.63,41.89,-87.62\n"
    )
    records = read_trip_records(
        _write(tmp_path, text, "chicago.csv"), "America/Chicago", time_format="%m/%d/%Y %I:%M:%S %p"
    )
    assert records.report.columns["pickup_time"] == "Trip Start Timestamp"
    assert list(records.requests["time_s"]) == [17 * 3600.0]
    both = "pickup_time,PICKUP_TIME,pickup_zone,dropoff_zone\n2024-01-05 17:00,bad,a,b\n"
    records = read_trip_records(_write(tmp_path, both, "both.csv"), "UTC", zones=("a", "b"))
    assert records.report.columns["pickup_time"] == "pickup_time"  # the first one found
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table([[1], [2]], names=["a", "a"]), tmp_path / "d.parquet")
    with pytest.raises(DemandSourceError, match="more than one column named a"):
        read_trip_records(tmp_path / "d.parquet", "UTC")


def test_a_row_without_coordinates_falls_back_to_its_zone(tmp_path):
    text = """pickup_time,pickup_lon,pickup_lat,dropoff_lon,dropoff_lat,dropoff_zone
2024-01-05 17:00,-87.6,41.8,-87.7,41.9,
2024-01-05 17:00,-87.6,41.8,,,b
2024-01-05 17:00,-87.6,41.8,,,
2024-01-05 17:00,-87.6,41.8,east,41.9,b
"""
    records = read_trip_records(_write(tmp_path, text), "UTC", zones=("a", "b"))
    r = records.requests
    assert list(r["destination_zone"]) == [None, "b"]
    assert np.isnan(r["destination_lon"].iloc[1]) and r["destination_lon"].iloc[0] == -87.7
    assert records.report.bad == {"bad_coordinates": 2}  # no place at all; a word for a number


def test_zone_hours_blank_dropoffs_hours_with_other_slots_and_null_spellings(tmp_path):
    text = (
        "date,hour,zone,pickups,dropoffs\n"
        "2024-01-05,18,a,4,\n2024-01-05,18,b,2,NA\n2024-01-05,19,a,1,3\n"
    )
    path = _write(tmp_path, text)
    records = read_zone_hours(path, np.random.default_rng(0), ("a", "b"), "UTC")
    assert len(records.requests) == 7 and not records.report.bad
    assert records.report.notes == {"dropoffs_empty_taken_as_0": 2}
    with pytest.raises(DemandSourceError, match="an hour column gives slots of an hour"):
        read_zone_hours(path, np.random.default_rng(0), ("a", "b"), "UTC", slot_s=1800)
    daily = _write(tmp_path, "slot_start,zone,pickups\n2024-01-05,a,3\n", "daily.csv")
    records = read_zone_hours(
        daily, np.random.default_rng(0), ("a",), "America/Los_Angeles", 86_400
    )
    assert (records.requests["day"] == day_number("2024-01-05")).all()


def test_dates_outside_the_source_and_sources_with_no_usable_row(tmp_path):
    text = "pickup_time,pickup_lon,pickup_lat,dropoff_lon,dropoff_lat,earliest_pickup\n"
    rows = "".join(f"2024-01-0{d} 17:00,-87.6,41.8,-87.7,41.9,\n" for d in (4, 5))
    records = read_trip_records(_write(tmp_path, text + rows), "UTC")
    with pytest.raises(DemandSourceError, match="rows run from 2024-01-04 to 2024-01-05"):
        check_covered(records, "2024-01-06", 0, 86_400, "t.csv")
    check_covered(records, "2024-01-05", 0, 86_400, "t.csv")
    # a ride booked on the 5th for the 6th appears in the 6th's window
    booked = text + "2024-01-05 22:00,-87.6,41.8,-87.7,41.9,2024-01-06 08:00\n"
    records = read_trip_records(_write(tmp_path, booked, "b.csv"), "UTC")
    check_covered(records, "2024-01-06", 0, 86_400, "b.csv")
    us = text + "01/05/2024 05:00:00 PM,-87.6,41.8,-87.7,41.9,\n"
    records = read_trip_records(_write(tmp_path, us, "us.csv"), "UTC")
    with pytest.raises(DemandSourceError, match=r"no usable row: unparseable_time 1 .*time_format"):
        check_covered(records, "2024-01-05", 0, 86_400, "us.csv")
    table = _write(
        tmp_path, "date,hour,zone,pickups\n2024-01-04,8,a,2\n2024-01-09,8,a,0\n", "z.csv"
    )
    d = day_number("2024-03-01")
    records = read_zone_hours(table, np.random.default_rng(0), ("a",), "UTC", days=(d - 1, d))
    with pytest.raises(DemandSourceError, match="rows run from 2024-01-04 to 2024-01-09"):
        check_covered(records, "2024-03-01", 0, 86_400, "z.csv")
    # a day inside the source with no request is no error (the run warns)
    d = day_number("2024-01-06")
    records = read_zone_hours(table, np.random.default_rng(0), ("a",), "UTC", days=(d - 1, d))
    check_covered(records, "2024-01-06", 0, 86_400, "z.csv")


def test_the_second_audit(tmp_path):
    # a space after each comma of the header
    text = "pickup_time, pickup_zone, dropoff_zone\n2024-01-05 17:00, a, b\n"
    assert len(read_trip_records(_write(tmp_path, text), "UTC", zones=("a", "b")).requests) == 1
    # coordinates with a zone column but no zone file: the coordinates
    text = "pickup_time,pickup_lon,pickup_lat,pickup_zone,dropoff_lon,dropoff_lat\n"
    text += "2024-01-05 17:00,-87.6,41.8,8,-87.7,41.9\n"
    assert len(read_trip_records(_write(tmp_path, text, "c.csv"), "UTC").requests) == 1
    # offsets after basic-format times; offsets by the time_format
    ny = "America/New_York"
    for cells, fmt, hours in (
        (["20240105T170312Z", "2024-01-05T1703Z"], None, [12, 12]),
        (["2024-01-05 17:03:12 UTC"], "%Y-%m-%d %H:%M:%S %Z", [12]),
        (["20240105170312-0500", "20240105170312-0400"], "%Y%m%d%H%M%S%z", [17, 16]),
        (["05-01-2024 17-03"], "%d-%m-%Y %H-%M", [17]),
    ):
        _, second, ok, _ = parse_times(pd.Series(cells), ny, fmt)
        assert ok.all() and list(second // 3600) == hours, cells
    # a naive drop-off after an aware pickup: compared on the wall clock
    text = "pickup_time,dropoff_time,pickup_lon,pickup_lat,dropoff_lon,dropoff_lat\n"
    text += "2024-01-05T17:00:00-05:00,2024-01-05 17:10:00,-73.9,40.7,-73.8,40.7\n"
    assert len(read_trip_records(_write(tmp_path, text, "m.csv"), ny).requests) == 1
    # Parquet: a column written as the index; 8-digit dates as numbers; fractions and a format
    frame = pd.DataFrame(
        {"pickup_time": ["2024-01-05 17:00"], "pickup_zone": ["a"], "dropoff_zone": ["b"]}
    )
    frame.set_index("pickup_time").to_parquet(tmp_path / "i.parquet")
    assert len(read_trip_records(tmp_path / "i.parquet", "UTC", zones=("a", "b")).requests) == 1
    day, second, ok, _ = parse_times(pd.Series([20240105, 20240106]), "UTC")
    assert ok.all() and list(day - day_number("2024-01-05")) == [0, 1] and (second == 0).all()
    _, _, ok, _ = parse_times(pd.Series([2024010517.0, 2024010517.5]), "UTC", "%Y%m%d%H")
    assert list(ok) == [True, False]
    # a quoted header name full of semicolons does not make them the separator
    text = 'pickup_time,"notes; a; b; c",pickup_zone,dropoff_zone\n2024-01-05 17:00,x,a,b\n'
    assert (
        len(read_trip_records(_write(tmp_path, text, "q.csv"), "UTC", zones=("a", "b")).requests)
        == 1
    )
    # an all-empty drop-offs column is no drop-off count
    text = "date,hour,zone,pickups,dropoffs\n2024-01-05,8,a,3,\n2024-01-05,8,b,1,\n"
    records = read_zone_hours(
        _write(tmp_path, text, "e.csv"), np.random.default_rng(0), ("a", "b"), "UTC"
    )
    assert records.dropoffs is None and records.report.notes == {"dropoffs_column_empty": 2}
