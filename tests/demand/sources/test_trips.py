"""Trip records: the TLC layout by zone id, coordinates with offsets and Unix seconds, Parquet
types, column choices, and every kind of row not used, counted with its file:line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.demand.history import day_number
from rhcsumo.demand.sources.schema import REQUEST_SCHEMA
from rhcsumo.demand.sources.trips import read_trip_records
from rhcsumo.errors import DemandSourceError

TLC = """\
VendorID,tpep_pickup_datetime,tpep_dropoff_datetime,passenger_count,PULocationID,DOLocationID
2,2024-01-05 17:00:00,2024-01-05 17:20:00,1,132,236
2,2024-01-05 17:10:00,2024-01-05 17:05:00,1,132,236
2,not a time,2024-01-05 17:20:00,1,132,236
2,2024-01-05 17:00:00,2024-01-05 17:20:00,0,132,236
2,2024-01-05 17:00:00,2024-01-05 17:20:00,,264,236
2,2024-01-05 23:50:00,2024-01-06 00:20:00,,132.0,236
2,2024-01-05 18:00:00,2024-01-05 18:20:00,2,,236
2,2024-01-05 18:00:00,2024-01-05 18:20:00,2.5,132,236
2,2024-01-05 18:00:00,2024-01-05 18:30:00,3,236,132
"""
ZONES = ("132", "236", "48")


def _write(tmp_path: Path, text: str, name: str = "trips.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_tlc_zone_records_with_every_bad_row_counted(tmp_path):
    records = read_trip_records(_write(tmp_path, TLC), "America/New_York", zones=ZONES)
    r, report = records.requests, records.report
    assert dict(r.dtypes.astype(str)) == REQUEST_SCHEMA
    assert report.rows == 9 and len(r) == 4
    assert report.bad == {
        "unparseable_time": 1,
        "dropoff_before_pickup": 1,
        "bad_passengers": 1,
        "missing_zone": 1,
        "unknown_zone": 1,
    }
    assert report.notes == {"passengers_unknown_taken_as_1": 2}  # a 0 and an empty cell
    assert report.samples["unparseable_time"] == ["trips.csv:4"]
    assert report.samples["dropoff_before_pickup"] == ["trips.csv:3"]
    assert report.samples["bad_passengers"] == ["trips.csv:9"]  # 2.5 persons
    assert report.samples["unknown_zone"] == ["trips.csv:6"]  # 264: the TLC's "Unknown"
    assert report.samples["missing_zone"] == ["trips.csv:8"]
    assert report.columns["pickup_time"] == "tpep_pickup_datetime"
    assert list(r["origin_zone"]) == ["132", "132", "132", "236"]  # 132.0 is zone 132
    assert list(r["passengers"]) == [1, 1, 1, 3]  # 0 and an empty cell are one passenger
    assert (r["day"] == day_number("2024-01-05")).all()
    assert list(r["time_s"]) == [61200.0, 61200.0, 85800.0, 64800.0]  # the wall clock
    assert list(r["dropoff_s"]) == [62400.0, 62400.0, 87600.0, 66600.0]  # past midnight
    assert r["origin_lon"].isna().all() and r["origin_edge"].isna().all()
    assert list(r["source_row"]) == ["trips.csv:2", "trips.csv:5", "trips.csv:7", "trips.csv:10"]


def test_coordinates_with_offsets_unix_seconds_and_bad_coordinates(tmp_path):
    text = """pickup_time,pickup_lon,pickup_lat,dropoff_lon,dropoff_lat
2008-05-20T17:03:12-07:00,-122.41,37.79,-122.40,37.80
2008-05-21T00:03:12Z,-122.41,37.79,-122.40,37.80
1211328192,-122.41,37.79,-122.40,37.80
2008-05-20 17:03:12,0,0,-122.40,37.80
2008-05-20 17:03:12,-122.41,95,-122.40,37.80
2008-05-20 17:03:12,-122.41,37.79,east,37.80
"""
    records = read_trip_records(_write(tmp_path, text), "America/Los_Angeles")
    r = records.requests
    # the same instant three ways: with its offset, in UTC (00:03:12 Z is 17:03:12 PDT), and
    # as Unix seconds; each is 17:03:12 on the Los Angeles wall clock
    assert list(r["time_s"]) == [17 * 3600 + 3 * 60 + 12.0] * 3
    assert (r["day"] == day_number("2008-05-20")).all()
    assert records.report.bad == {"bad_coordinates": 3}
    assert records.report.samples["bad_coordinates"] == [
        "trips.csv:5",
        "trips.csv:6",
        "trips.csv:7",
    ]
    assert r["origin_zone"].isna().all()
    np.testing.assert_array_equal(r["origin_lon"], [-122.41] * 3)


def test_parquet_types_naive_and_aware(tmp_path):
    table = pd.DataFrame(
        {
            "pickup_datetime": pd.to_datetime(["2024-03-10 01:30", "2024-03-10 03:30", None]),
            "dropoff_datetime": pd.to_datetime(
                ["2024-03-10 07:00", "2024-03-10 08:00", "2024-03-10 09:00"], utc=True
            ),
            "PULocationID": pd.array([48, 132, 48], dtype="Int64"),
            "DOLocationID": pd.array([132, 48, 48], dtype="Int64"),
            "passenger_count": [1.0, np.nan, 2.0],
        }
    )
    path = tmp_path / "trips.parquet"
    table.to_parquet(path)
    records = read_trip_records(path, "America/New_York", zones=ZONES)
    r = records.requests
    assert records.report.bad == {"unparseable_time": 1}
    assert records.report.samples["unparseable_time"] == ["trips.parquet:row 3"]
    # naive times are the wall clock; UTC 07:00 on the DST morning is 03:00 EDT (UTC-4)
    assert list(r["time_s"]) == [5400.0, 12600.0]
    assert list(r["dropoff_s"]) == [3 * 3600.0, 4 * 3600.0]
    assert list(r["origin_zone"]) == ["48", "132"] and list(r["passengers"]) == [1, 1]


def test_columns_time_format_and_errors(tmp_path):
    text = "start,o_lon,o_lat,d_zone\n05/20/2008 05:03:12 PM,-122.41,37.79,48\n"
    path = _write(tmp_path, text)
    with pytest.raises(DemandSourceError, match=r"no column for pickup_time.*start, o_lon"):
        read_trip_records(path, "UTC")
    columns = {"pickup_time": "start", "pickup_lon": "o_lon", "pickup_lat": "o_lat"}
    with pytest.raises(DemandSourceError, match="no dropoff location"):
        read_trip_records(path, "UTC", columns=columns)
    columns["dropoff_zone"] = "d_zone"
    with pytest.raises(DemandSourceError, match=r"give source.zone_file"):
        read_trip_records(path, "UTC", columns=columns)
    records = read_trip_records(
        path, "UTC", columns=columns, zones=ZONES, time_format="%m/%d/%Y %I:%M:%S %p"
    )
    assert list(records.requests["time_s"]) == [17 * 3600 + 3 * 60 + 12.0]
    assert list(records.requests["destination_zone"]) == ["48"]
    with pytest.raises(DemandSourceError, match="'nope', which is not a column"):
        read_trip_records(path, "UTC", columns={"pickup_time": "nope"})
    with pytest.raises(DemandSourceError, match="not a field of this format"):
        read_trip_records(path, "UTC", columns={"pickup_when": "start"})
    with pytest.raises(DemandSourceError, match="does not exist"):
        read_trip_records(tmp_path / "missing.csv", "UTC")
    with pytest.raises(DemandSourceError, match="unknown file type"):
        read_trip_records(_write(tmp_path, "x", "trips.xlsx"), "UTC")
    with pytest.raises(DemandSourceError, match="not a Parquet file, or a damaged one"):
        read_trip_records(_write(tmp_path, "not parquet", "trips.parquet"), "UTC")
