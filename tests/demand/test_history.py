"""Traces -> records, events, trips, segments and idle distance, on a folder the test writes."""

from __future__ import annotations

import gzip
import os
from pathlib import Path

import numpy as np
import pytest

from rhcsumo.demand import history
from rhcsumo.demand.traces import BAD_KINDS, load_traces
from rhcsumo.errors import TraceError

MONDAY = 1211180400  # 2008-05-19 00:00 PDT (a Monday), in Unix seconds
KM_LAT, KM_LON = history.KM_PER_DEG_LAT, history.KM_PER_DEG_LON

# Taxi "a": vacant, pickup at record 2, drop-off at record 4, then a 1 h gap, then vacant again.
A = [
    (37.78, -122.41, 0, MONDAY + 8 * 3600),
    (37.79, -122.41, 0, MONDAY + 8 * 3600 + 60),  # vacant pair: 0.01 deg of latitude
    (37.79, -122.40, 1, MONDAY + 8 * 3600 + 120),  # vacant pair: 0.01 deg of longitude; pickup
    (37.80, -122.40, 1, MONDAY + 8 * 3600 + 180),  # occupied pair
    (37.80, -122.39, 0, MONDAY + 8 * 3600 + 240),  # occupied pair; drop-off
    (37.70, -122.39, 0, MONDAY + 9 * 3600 + 240),  # 3600 s gap: not driving
    (37.70, -122.38, 0, MONDAY + 9 * 3600 + 300),  # vacant pair: 0.01 deg of longitude
]
# Taxi "b": starts occupied (no pickup), drops off, picks up, ends occupied (no trip).
B = [
    (37.78, -122.41, 1, MONDAY + 10 * 3600),
    (37.78, -122.42, 0, MONDAY + 10 * 3600 + 60),  # occupied pair; drop-off
    (37.77, -122.42, 0, MONDAY + 10 * 3600 + 120),  # vacant pair
    (37.77, -122.43, 1, MONDAY + 10 * 3600 + 180),  # vacant pair; pickup
    (37.76, -122.43, 1, MONDAY + 10 * 3600 + 240),  # occupied pair
]


def _lines(rows: list[tuple]) -> str:
    return "".join(f"{lat} {lon} {occ} {t}\n" for lat, lon, occ, t in rows)


def write_folder(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "new_a.txt").write_text(_lines(A[::-1]))  # newest first, as CRAWDAD ships them
    with gzip.open(folder / "new_b.txt.gz", "wt") as handle:
        handle.write(_lines(B))
    (folder / "_cabs.txt").write_text("not a trace file\n")
    return folder


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    return write_folder(tmp_path / "traces")


def test_km_per_degree_at_san_francisco():
    # WGS84 at 37.7749 N: 110.99 km per degree of latitude, 88.10 km per degree of longitude
    assert KM_LAT == pytest.approx(110.992, abs=1e-3)
    assert KM_LON == pytest.approx(88.100, abs=1e-3)
    # at the equator a degree of longitude is the full 111.32 km
    assert history.km_per_degree(0.0)[1] == pytest.approx(111.319, abs=1e-3)


def test_records_sorted_and_complete(folder: Path):
    traces = load_traces(folder)
    rec = traces.records
    assert traces.taxis == ["a", "b"]
    assert len(rec) == len(A) + len(B) == traces.report.records
    assert traces.report.rejected == 0 and traces.report.files == 2
    a = rec[rec["taxi"] == "a"]
    assert a["time"].tolist() == [row[3] for row in A]  # reversed file sorted back
    assert a["occupied"].tolist() == [row[2] for row in A]


def test_events_trips_and_idle_distance_are_exact(folder: Path):
    rec = load_traces(folder).records
    ev = history.events(rec)
    pickups = ev[ev["kind"] == "pickup"]
    dropoffs = ev[ev["kind"] == "dropoff"]
    assert pickups["time"].tolist() == [A[2][3], B[3][3]]
    assert dropoffs["time"].tolist() == [A[4][3], B[1][3]]
    assert pickups[["lat", "lon"]].to_numpy().tolist() == [[37.79, -122.40], [37.77, -122.43]]

    trips = history.trips(rec)
    assert len(trips) == 1  # b's last pickup has no drop-off
    trip = trips.iloc[0]
    assert trip["taxi"] == "a" and trip["duration_s"] == 120
    assert trip["distance_km"] == pytest.approx(0.01 * KM_LAT + 0.01 * KM_LON)
    # the traced path: the straight lines between the samples (here two legs at right angles)
    assert trip["path_km"] == pytest.approx(0.01 * KM_LAT + 0.01 * KM_LON)
    assert trip["max_gap_s"] == 60

    by_hour = history.driving_by_hour(rec)
    idle = history.idle_summary(by_hour)
    idle_a = 0.01 * KM_LAT + 0.01 * KM_LON + 0.01 * KM_LON  # the 1 h gap is not driving
    idle_b = 0.01 * KM_LAT + 0.01 * KM_LON
    assert idle["idle_km"] == pytest.approx(idle_a + idle_b)
    per_taxi = by_hour.groupby("taxi", observed=True)["vacant_km"].sum()
    assert per_taxi["a"] == pytest.approx(idle_a) and per_taxi["b"] == pytest.approx(idle_b)
    # on duty: a has 5 pairs of 60 s counted, b 4: 9 minutes; vacant 3 + 2 pairs
    assert idle["on_duty_taxi_hours"] == pytest.approx(9 * 60 / 3600)
    assert idle["vacant_taxi_hours"] == pytest.approx(5 * 60 / 3600)
    # local hours: a drives at 08:xx and 09:xx, b at 10:xx (PDT)
    a_hours = by_hour[by_hour["taxi"] == "a"]
    assert a_hours["hour"].tolist() == [8, 9]
    assert a_hours["vacant_km"].tolist() == pytest.approx(
        [0.01 * KM_LAT + 0.01 * KM_LON, 0.01 * KM_LON]
    )
    assert set(by_hour["date"]) == {"2008-05-19"} and not by_hour["weekend"].any()


def test_segments_split_at_state_changes_and_gaps(folder: Path):
    rec = load_traces(folder).records
    seg = history.segments(rec)
    a = seg[seg["taxi"] == "a"]
    # vacant until the pickup, occupied until the drop-off, vacant, gap, vacant
    assert a["occupied"].tolist() == [False, True, False, False]
    assert a["start_time"].tolist() == [A[0][3], A[2][3], A[4][3], A[5][3]]
    assert a["end_time"].tolist() == [A[2][3], A[4][3], A[4][3], A[6][3]]
    vacant_km = seg.loc[~seg["occupied"], "distance_km"].sum()
    assert vacant_km == pytest.approx(history.idle_summary(history.driving_by_hour(rec))["idle_km"])


def test_local_time_zone_and_day_types():
    summer = np.array([MONDAY, MONDAY + 7 * 3600 - 1])
    assert (history.local_seconds(summer) % 86400).tolist() == [0, 7 * 3600 - 1]  # PDT
    winter = 1228118400  # 2008-12-01 00:00 PST (UTC-8)
    assert history.local_seconds(np.array([winter]))[0] % 86400 == 0
    days = history.local_day(np.array([MONDAY + d * 86400 for d in range(7)]))
    assert history.is_weekend_day(days).tolist() == [False] * 5 + [True, True]
    assert history.slot_of_day(np.array([MONDAY + 3599, MONDAY + 3600]), 600).tolist() == [5, 6]


# ----------------------------------------------------------------------------- bad input


def test_each_kind_of_bad_line_is_counted_with_samples(tmp_path: Path, caplog):
    folder = tmp_path / "bad"
    folder.mkdir()
    t = MONDAY
    lines = [
        "latitude longitude occupancy time",  # 1 header
        f"37.78 -122.41 0 {t}",  # 2 valid
        "37.78 -122.41 0",  # 3 field_count
        f"abc -122.41 0 {t + 60}",  # 4 not_a_number
        f"37.78 -122.41 2 {t + 120}",  # 5 occupancy
        f"0.0 0.0 0 {t + 180}",  # 6 outside_area
        f"37.781 -122.41 0 {t}",  # 7 duplicate_time (of line 2)
        f"37.78 -122.41 1 {t + 240}",  # 8 valid
        "  ",  # 9 blank
        f"37.78 -122.41 0 {t + 300}.5",  # 10 not_a_number (time not an integer)
        f"nan -122.41 0 {t + 360}",  # 11 not_a_number
        f"37.78 -122.41 0 {t + 420} extra",  # 12 field_count
        f"37.78 -122.41 0 {(t + 480) * 1000}",  # 13 time_in_milliseconds
        f"37.78 -122.41 0 {(t + 540) * 1_000_000}",  # 14 time_in_milliseconds (microseconds)
        "37.78 -122.41 0 32503680000",  # 15 time_out_of_range (the year 3000)
        f"37.78 -122.41 0 -{t}",  # 16 time_out_of_range
        f"-122.41 37.78 0 {t + 600}",  # 17 swapped_lat_lon
        f"37.78,-122.41,0,{t + 660}",  # 18 comma_separated
        f"37.78 -122.41 0 0x{t + 720:x}",  # 19 not_a_number (no hexadecimal times)
    ]
    with gzip.open(folder / "new_c.txt.gz", "wt") as handle:
        handle.write("\n".join(lines) + "\n")
    # a file the fast parser reads whole: only the occupancy check rejects
    (folder / "new_d.txt").write_text(f"37.78 -122.41 0 {t}\n37.78 -122.41 3 {t + 60}\n")
    (folder / "cabs.xml").write_text("<cabs/>")  # not a trace file: ignored, and counted
    traces = load_traces(folder)
    report = traces.report
    assert report.bad == {
        "blank": 1,
        "header": 1,
        "comma_separated": 1,
        "field_count": 2,
        "not_a_number": 3,
        "time_not_integer": 1,
        "occupancy": 2,
        "time_in_milliseconds": 2,
        "time_out_of_range": 2,
        "swapped_lat_lon": 1,
        "outside_area": 1,
        "duplicate_time": 1,
    }
    assert report.samples["field_count"] == ["new_c.txt.gz:3", "new_c.txt.gz:12"]
    assert report.samples["not_a_number"] == [
        "new_c.txt.gz:4",
        "new_c.txt.gz:11",
        "new_c.txt.gz:19",
    ]
    assert report.samples["time_not_integer"] == ["new_c.txt.gz:10"]
    assert report.samples["comma_separated"] == ["new_c.txt.gz:18"]
    assert report.samples["occupancy"] == ["new_c.txt.gz:5", "new_d.txt:2"]
    assert report.samples["time_in_milliseconds"] == ["new_c.txt.gz:13", "new_c.txt.gz:14"]
    assert report.samples["time_out_of_range"] == ["new_c.txt.gz:15", "new_c.txt.gz:16"]
    assert report.samples["swapped_lat_lon"] == ["new_c.txt.gz:17"]
    assert report.samples["outside_area"] == ["new_c.txt.gz:6"]
    assert report.samples["duplicate_time"] == ["new_c.txt.gz:7"]
    assert report.samples["header"] == ["new_c.txt.gz:1"]
    assert report.samples["blank"] == ["new_c.txt.gz:9"]
    assert report.lines == 21 and report.records == 3
    assert report.ignored_files == 1 and report.ignored_samples == ["cabs.xml"]
    c = traces.records[traces.records["taxi"] == "c"]
    assert c["lat"].tolist() == [37.78, 37.78]  # the first of the duplicates is kept
    text = "\n".join(report.summary_lines())
    assert "18 of 21 lines rejected" in text and "field_count: 2" in text
    assert "time_in_milliseconds: 2, times in milliseconds" in text
    assert "swapped_lat_lon: 1, longitude first" in text and "ignored files: 1" in text
    assert set(report.bad) == set(BAD_KINDS)
    # every command that reads traces warns with the same line
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warned) == 1 and "18 of 21 lines not used: blank 1" in warned[0]
    assert "1 other file (e.g. cabs.xml)" in warned[0]


def test_a_file_of_one_unit_mistake_is_named_as_such(tmp_path: Path):
    folder = tmp_path / "ms"
    folder.mkdir()
    rows = [f"37.78 -122.41 0 {(MONDAY + 60 * i) * 1000}" for i in range(5)]
    (folder / "new_m.txt").write_text("\n".join(rows) + "\n")
    with pytest.raises(TraceError, match="time_in_milliseconds 5: times in milliseconds"):
        load_traces(folder)
    rows = [f"-122.41 37.78 0 {MONDAY + 60 * i}" for i in range(3)]
    (folder / "new_m.txt").write_text("\n".join(rows) + "\n")
    with pytest.raises(TraceError, match="swapped_lat_lon 3: longitude first"):
        load_traces(folder)


def test_samples_are_capped(tmp_path: Path):
    folder = tmp_path / "many"
    folder.mkdir()
    rows = [f"37.78 -122.41 5 {MONDAY + i}" for i in range(20)] + [f"37.78 -122.41 0 {MONDAY}"]
    (folder / "new_x.txt").write_text("\n".join(rows) + "\n")
    report = load_traces(folder).report
    assert report.bad["occupancy"] == 20 and len(report.samples["occupancy"]) == 5


@pytest.mark.parametrize(
    ("setup", "message"),
    [
        (lambda f: None, "trace folder not found"),
        (lambda f: f.mkdir(), "no trace files"),
        (lambda f: (f.mkdir(), (f / "new_e.txt").write_text("")), "new_e.txt: no valid record"),
        (
            lambda f: (f.mkdir(), (f / "new_e.txt").write_text("x y z\n1 2 3 4 5\n")),
            "all 2 lines were rejected",
        ),
        (
            lambda f: (
                f.mkdir(),
                (f / "new_e.txt").write_text("1"),
                (f / "new_e.txt.gz").write_bytes(b""),
            ),
            "two trace files",
        ),
        (
            lambda f: (f.mkdir(), (f / "new_e.txt.gz").write_bytes(b"not gzip at all")),
            "cannot read the trace file",
        ),
        (lambda f: f.write_text("37.78 -122.41 0 1\n"), "is a file; give the folder"),
        (lambda f: (f.mkdir(), (f / "new_e.txt").mkdir()), "new_e.txt: a folder, not a trace"),
        (
            lambda f: (f.mkdir(), (f / "new_e.txt").symlink_to(f / "gone.txt")),
            "new_e.txt: a broken symbolic link",
        ),
        (
            lambda f: (
                f.mkdir(),
                (f / "new_e.txt").symlink_to(f / "new_g.txt"),
                (f / "new_g.txt").symlink_to(f / "new_e.txt"),
            ),
            "new_e.txt: a loop of symbolic links",
        ),
        (lambda f: (f.mkdir(), os.mkfifo(f / "new_e.txt")), "new_e.txt: not a regular file"),
    ],
)
def test_unusable_folders_and_files_are_errors(tmp_path: Path, setup, message):
    folder = tmp_path / "f"
    setup(folder)
    with pytest.raises(TraceError, match=message) as info:
        load_traces(folder)
    assert str(folder) in str(info.value)


def test_unknown_taxi_subset_is_an_error(folder: Path):
    assert load_traces(folder, taxis=["b"]).taxis == ["b"]
    with pytest.raises(TraceError, match="no trace file for taxi"):
        load_traces(folder, taxis=["zz"])


# ----------------------------------------------------------------------------- cache


def test_cache_is_reused_and_invalidated_by_a_changed_file(folder: Path, tmp_path: Path):
    cache = tmp_path / "cache"
    first = load_traces(folder, cache_dir=cache)
    assert not first.report.from_cache and len(list(cache.iterdir())) == 1
    second = load_traces(folder, cache_dir=cache)
    assert second.report.from_cache
    assert second.records.equals(first.records)
    assert second.report.bad == first.report.bad and second.report.lines == first.report.lines

    # change one record of b (same size, later mtime): the cache must not be used
    path = folder / "new_b.txt.gz"
    changed = [(lat, lon, occ, t) for lat, lon, occ, t in B]
    changed[0] = (37.79, -122.41, 1, B[0][3])
    with gzip.open(path, "wt") as handle:
        handle.write(_lines(changed))
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    third = load_traces(folder, cache_dir=cache)
    assert not third.report.from_cache
    assert third.records.loc[third.records["taxi"] == "b", "lat"].iloc[0] == 37.79
    assert len(list(cache.iterdir())) == 1  # replaced, not added
    # a different valid area is a different key too
    assert not load_traces(folder, cache_dir=cache, area=(-123, 37, -122, 38)).report.from_cache


def test_unwritable_cache_only_warns(folder: Path, tmp_path: Path, caplog):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    traces = load_traces(folder, cache_dir=blocker / "sub")
    assert len(traces.records) == len(A) + len(B)
    assert "could not write the trace cache" in caplog.text


def test_a_folder_that_cannot_be_listed_is_an_error_naming_it(tmp_path: Path, monkeypatch):
    folder = tmp_path / "locked"
    folder.mkdir()

    def refuse(self):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "iterdir", refuse)  # chmod 000 does not stop root, who runs CI
    with pytest.raises(TraceError, match=r"locked: cannot list the trace folder \(Permission"):
        load_traces(folder)
