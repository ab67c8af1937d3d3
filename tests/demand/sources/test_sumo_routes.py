"""The SUMO route file reader (rhcsumo.demand.sources.sumo_routes) on small hand-written files:
which persons become requests, with what times, places and positions; every reason a person is
not used, counted with its file:line samples; personFlows expanded as SUMO 1.28 expands them
(the expected departures were checked against sumo itself); and the files that are errors."""

from __future__ import annotations

import gzip
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rhcsumo.demand.history import day_number
from rhcsumo.demand.sources import sumo_routes
from rhcsumo.demand.sources.schema import REQUEST_SCHEMA, SAMPLES_PER_REASON, DemandRecords
from rhcsumo.demand.sources.sumo_routes import parse_time, read_sumo_routes
from rhcsumo.errors import DemandSourceError

DATE = "2024-03-05"
DAY = day_number(DATE)
NAME = "demand.rou.xml"


def write(tmp_path: Path, body: str, name: str = NAME) -> Path:
    """A route file holding ``body`` from its line 2 on (line 1 is ``<routes>``)."""
    path = tmp_path / name
    path.write_text(f"<routes>\n{body}\n</routes>\n", encoding="utf-8")
    return path


def read(tmp_path: Path, body: str, **options: int) -> DemandRecords:
    return read_sumo_routes(write(tmp_path, body), DATE, **options)


def only_row(records: DemandRecords) -> dict:
    assert len(records.requests) == 1, records.report.summary_lines()
    return records.requests.iloc[0].to_dict()


def test_a_taxi_ride_is_a_request_with_its_edges_and_positions(tmp_path):
    records = read(
        tmp_path,
        '<person id="p" depart="61.5" departPos="5.5" group="g" type="ped">\n'
        '    <ride from="a" to="b" lines="taxi" arrivalPos="20" group="g"/>\n'
        '    <walk from="b" to="c"/>\n'
        "</person>",
    )
    row = only_row(records)
    assert (row["day"], row["time_s"]) == (DAY, 61.5)
    assert (row["origin_edge"], row["origin_pos_m"]) == ("a", 5.5)
    assert (row["destination_edge"], row["destination_pos_m"]) == ("b", 20.0)
    assert row["passengers"] == 1 and row["source_row"] == f"{NAME}:2"
    for name in ("origin_lon", "origin_lat", "destination_lon", "earliest_pickup_s", "dropoff_s"):
        assert math.isnan(row[name])
    assert row["origin_zone"] is None and row["destination_zone"] is None
    assert records.has_days is False
    report = records.report
    assert (report.source, report.format, report.rows, report.bad) == (
        str(tmp_path / NAME),
        "sumo-routes",
        1,
        {},
    )
    assert report.columns["origin_pos_m"] == "departPos"


@pytest.mark.parametrize("lines", ["taxi", "taxi:fleetA", "taxi taxi", "  taxi  "])
def test_a_ride_with_one_taxi_line_is_a_request(tmp_path, lines):
    records = read(
        tmp_path, f'<person id="p" depart="0"><ride from="a" to="b" lines="{lines}"/></person>'
    )
    assert only_row(records)["origin_edge"] == "a"


@pytest.mark.parametrize(
    ("person", "trip"),
    [
        ("", 'modes="taxi"'),
        ("", 'modes="public taxi bicycle"'),
        ('modes="taxi"', ""),  # a personTrip without modes takes the person's (SUMO 1.28)
    ],
)
def test_a_person_trip_with_taxi_mode_is_a_request(tmp_path, person, trip):
    records = read(
        tmp_path,
        f'<person id="p" depart="10" {person}>'
        f'<personTrip from="a" to="b" {trip} departPos="7" arrivalPos="9"/></person>',
    )
    row = only_row(records)
    assert (row["origin_edge"], row["destination_edge"]) == ("a", "b")
    # the personTrip's own departPos is ignored, as by SUMO; its arrivalPos is read
    assert math.isnan(row["origin_pos_m"]) and row["destination_pos_m"] == 9.0


def test_a_person_trip_with_modes_of_its_own_ignores_the_persons(tmp_path):
    records = read(
        tmp_path,
        '<person id="p" depart="0" modes="taxi"><personTrip from="a" to="b" modes="public"/>'
        "</person>",
    )
    assert records.report.bad == {"not_a_taxi_trip": 1}


def test_lon_lat_places_and_which_wins_over_an_edge(tmp_path):
    records = read(
        tmp_path,
        '<person id="lonlat" depart="0">\n'
        '    <personTrip fromLonLat="-122.41,37.77" toLonLat=" -122.40 , 37.78 ,12"\n'
        '                modes="taxi"/>\n'
        "</person>\n"
        '<person id="trip-both" depart="0">\n'
        '    <personTrip from="a" fromLonLat="13.4,52.5" to="b" toLonLat="13.5,52.6"\n'
        '                modes="taxi"/>\n'
        "</person>\n"
        '<person id="ride-both" depart="0">\n'
        '    <ride from="a" fromLonLat="13.4,52.5" toLonLat="13.5,52.6" lines="taxi"/>\n'
        "</person>",
    )
    frame = records.requests
    assert len(frame) == 3, records.report.summary_lines()
    lonlat, trip, ride = (frame.iloc[i] for i in range(3))
    assert (lonlat.origin_lon, lonlat.origin_lat) == (-122.41, 37.77)
    assert (lonlat.destination_lon, lonlat.destination_lat) == (-122.40, 37.78)
    assert lonlat.origin_edge is None and lonlat.destination_edge is None
    # given both, a personTrip goes by the lon/lat and a ride by the edge (as SUMO 1.28)
    assert trip.origin_edge is None and (trip.origin_lon, trip.destination_lat) == (13.4, 52.6)
    assert ride.origin_edge == "a" and math.isnan(ride.origin_lon)
    assert ride.destination_edge is None and ride.destination_lon == 13.5


@pytest.mark.parametrize(
    ("depart", "day", "time_s"),
    [
        ("0", DAY, 0.0),
        ("1:30:00", DAY, 5400.0),
        ("0:01:30.5", DAY, 90.5),
        ("0:0:1:5", DAY, 65.0),
        ("0:90:00", DAY, 5400.0),
        ("1e1", DAY, 10.0),
        ("+5", DAY, 5.0),
        (".5", DAY, 0.5),
        ("86399.9994", DAY, 86399.999),  # to the millisecond
        ("86399.9996", DAY + 1, 0.0),
        ("90000", DAY + 1, 3600.0),
        ("1:00:00:05", DAY + 1, 5.0),
        ("25:00:00", DAY + 1, 3600.0),
        ("3:12:00:00", DAY + 3, 43200.0),
    ],
)
def test_clock_times_and_times_past_midnight(tmp_path, depart, day, time_s):
    records = read(
        tmp_path, f'<person id="p" depart="{depart}"><ride from="a" to="b" lines="taxi"/></person>'
    )
    row = only_row(records)
    assert (row["day"], row["time_s"]) == (day, pytest.approx(time_s, abs=1e-9))


@pytest.mark.parametrize("value", ["random", "max", "random_free", "free", "", "1,5", "inf"])
def test_positions_that_are_not_numbers_leave_nan_and_are_no_rejection(tmp_path, value):
    records = read(
        tmp_path,
        f'<person id="p" depart="0" departPos="{value}">'
        f'<ride from="a" to="b" lines="taxi" arrivalPos="{value}"/></person>',
    )
    row = only_row(records)
    assert math.isnan(row["origin_pos_m"]) and math.isnan(row["destination_pos_m"])


def test_a_negative_position_is_kept_as_sumo_counts_it_from_the_edge_end(tmp_path):
    records = read(
        tmp_path,
        '<person id="p" depart="0" departPos="-5"><ride from="a" to="b" lines="taxi"/></person>',
    )
    assert only_row(records)["origin_pos_m"] == -5.0


@pytest.mark.parametrize("name", ["demand.rou.xml.gz", "demand.xml"])
def test_gzip_is_read_by_its_magic_bytes_whatever_the_name(tmp_path, name):
    path = tmp_path / name
    body = '<routes>\n\n<person id="p" depart="3"><ride from="a" to="b" lines="taxi"/></person>\n'
    with gzip.open(path, "wt", encoding="utf-8") as handle:
        handle.write(body + '<person id="w" depart="3"><walk from="a" to="b"/></person>\n</routes>')
    records = read_sumo_routes(path, DATE)
    assert only_row(records)["source_row"] == f"{name}:3"
    assert records.report.samples == {"not_a_taxi_trip": [f"{name}:4"]}


STAGE = '<ride from="a" to="b" lines="taxi"/>'
REJECTED = [
    # no taxi stage at all
    ("not_a_taxi_trip", '<person id="p" depart="0"><walk from="a" to="b"/></person>'),
    ("not_a_taxi_trip", '<person id="p" depart="0"><ride from="a" to="b" lines="bus1"/></person>'),
    ("not_a_taxi_trip", '<person id="p" depart="0"><ride from="a" to="b"/></person>'),  # ANY
    ("not_a_taxi_trip", '<person id="p" depart="0"><ride from="a" to="b" lines="Taxi"/></person>'),
    ("not_a_taxi_trip", '<person id="p" depart="0"><ride from="a" to="b" lines="taxis"/></person>'),
    ("not_a_taxi_trip", '<person id="p" depart="0"><personTrip from="a" to="b"/></person>'),
    ("not_a_taxi_trip", '<person id="p" depart="0"><param key="k" value="v"/></person>'),
    ("not_a_taxi_trip", '<person id="p" depart="0"/>'),
    # a taxi stage, but not the first one
    ("taxi_stage_not_first", f'<person id="p" depart="0"><walk from="x" to="a"/>{STAGE}</person>'),
    (
        "taxi_stage_not_first",
        f'<person id="p" depart="0"><stop lane="a_0" duration="9"/>{STAGE}</person>',
    ),
    # a taxi line among others: SUMO makes no reservation
    (
        "taxi_among_other_lines",
        '<person id="p" depart="0"><ride from="a" to="b" lines="taxi bus"/></person>',
    ),
    (
        "taxi_among_other_lines",
        '<person id="p" depart="0"><ride from="a" to="b" lines="taxi:x taxi:y"/></person>',
    ),
    # times
    ("unparseable_time", f'<person id="p">{STAGE}</person>'),
    *(
        ("unparseable_time", f'<person id="p" depart="{depart}">{STAGE}</person>')
        for depart in (
            "triggered",
            "abc",
            "",
            "-5",
            "-0.5",
            "inf",
            "nan",
            "1e999",
            " 7 ",
            "0x10",
            "12:00",
            "1:2:3:4:5",
            "0:-1:30",
            "1,5",
            "1e16",
        )
    ),
    ("time_out_of_range", f'<person id="p" depart="1e12">{STAGE}</person>'),
    # places
    ("missing_location", '<person id="p" depart="0"><ride to="b" lines="taxi"/></person>'),
    ("missing_location", '<person id="p" depart="0"><ride from="a" lines="taxi"/></person>'),
    ("missing_location", '<person id="p" depart="0"><ride from="" to="b" lines="taxi"/></person>'),
    ("missing_location", '<person id="p" depart="0"><personTrip to="b" modes="taxi"/></person>'),
    *(
        (
            "unsupported_location",
            f'<person id="p" depart="0"><personTrip {where} modes="taxi"/></person>',
        )
        for where in (
            'fromXY="10,20" to="b"',
            'fromJunction="j1" to="b"',
            'fromTaz="z1" to="b"',
            'from="a" toXY="10,20"',
            'from="a" toJunction="j2"',
            'from="a" toTaz="z2"',
            'from="a" busStop="bs1"',
            'from="a" parkingArea="pa1"',
        )
    ),
    (
        "unsupported_location",
        '<person id="p" depart="0"><ride from="a" trainStop="t1" lines="taxi"/></person>',
    ),
    *(
        (
            "bad_coordinates",
            f'<person id="p" depart="0"><personTrip fromLonLat="{lonlat}" to="b" '
            'modes="taxi"/></person>',
        )
        for lonlat in (
            "200,10",
            "13.4,95",
            "13.4",
            "13.4;52.5",
            "a,b",
            "nan,1",
            "1,inf",
            "1,2,3,4",
            "",
            "13.4,52.5,nan",
        )
    ),
    (
        "bad_coordinates",
        '<person id="p" depart="0"><ride from="a" toLonLat="13.4 52.5" lines="taxi"/></person>',
    ),
]


@pytest.mark.parametrize(("reason", "person"), REJECTED)
def test_each_reason_is_counted_with_its_file_line_sample(tmp_path, reason, person):
    records = read(tmp_path, f'<vehicle id="v" depart="0"/>\n{person}')
    assert records.requests.empty
    assert records.report.rows == 1
    assert records.report.bad == {reason: 1}
    assert records.report.samples == {reason: [f"{NAME}:3"]}
    assert reason in records.report.summary_lines()[1]


def test_the_reasons_tested_are_those_of_the_docstring():
    documented = set(re.findall(r"^- ``(\w+)``:", sumo_routes.__doc__, flags=re.MULTILINE))
    flows = {"random_person_flow", "bad_person_flow", "person_flow_too_large"}  # tested below
    assert documented == {reason for reason, _ in REJECTED} | flows


def test_samples_are_the_first_few_and_counts_are_all(tmp_path):
    walks = "\n".join(
        f'<person id="w{i}" depart="{i}"><walk from="a" to="b"/></person>' for i in range(9)
    )
    records = read(tmp_path, walks + f'\n<person id="p" depart="1">{STAGE}</person>')
    assert len(records.requests) == 1
    assert records.report.rows == 10 and records.report.bad == {"not_a_taxi_trip": 9}
    expected = [f"{NAME}:{line}" for line in range(2, 2 + SAMPLES_PER_REASON)]
    assert records.report.samples["not_a_taxi_trip"] == expected


def test_vehicles_routes_and_the_rest_are_skipped_uncounted(tmp_path):
    path = tmp_path / NAME
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        "<!-- generated -->\n"
        '<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">\n'
        '    <vType id="taxi" vClass="taxi"><param key="has.taxi.device" value="true"/></vType>\n'
        '    <route id="r" edges="a b"/>\n'
        '    <vehicle id="t0" type="taxi" depart="0" line="taxi"><route edges="a b"/></vehicle>\n'
        '    <trip id="t1" depart="0" from="a" to="b"/>\n'
        '    <flow id="f" begin="0" end="10" number="2" from="a" to="b"/>\n'
        '    <container id="c" depart="0"><transport from="a" to="b" lines="taxi"/></container>\n'
        '    <person id="p1"\n'
        '            depart="7">\n'
        '        <param key="k" value="v"/>\n'
        '        <ride from="a" to="b" lines="taxi"><param key="k" value="v"/></ride>\n'
        "    </person>\n"
        '    <interval begin="0" end="1"><person id="nested" depart="0">'
        f"{STAGE}</person></interval>\n"
        '    <person id="p2" depart="8"><walk from="a" to="b"/></person>\n'
        "</additional>\n",
        encoding="utf-8",
    )
    records = read_sumo_routes(path, DATE)
    assert list(records.requests["source_row"]) == [f"{NAME}:10"]  # where the tag starts
    assert records.report.rows == 2
    assert records.report.samples == {"not_a_taxi_trip": [f"{NAME}:16"]}


@pytest.mark.parametrize(
    "text", ["<routes/>", "<routes>\n  <vehicle id='v' depart='0'/>\n</routes>"]
)
def test_a_file_without_persons_gives_an_empty_table(tmp_path, text):
    path = tmp_path / NAME
    path.write_text(text, encoding="utf-8")
    records = read_sumo_routes(path, DATE)
    assert records.requests.empty and records.report.rows == 0 and records.report.bad == {}
    assert records.requests.dtypes.astype(str).to_dict() == REQUEST_SCHEMA


def test_the_table_has_the_schemas_columns_and_dtypes(tmp_path):
    records = read(
        tmp_path,
        f'<person id="a" depart="1">{STAGE}</person>\n'
        '<person id="b" depart="2"><personTrip fromLonLat="1,2" to="b" modes="taxi"/></person>\n'
        '<personFlow id="f" begin="0" end="4" period="2">' + STAGE + "</personFlow>",
    )
    assert len(records.requests) == 4
    assert records.requests.dtypes.astype(str).to_dict() == REQUEST_SCHEMA
    assert list(records.requests.columns) == list(REQUEST_SCHEMA)


FLOWS = [  # personFlow attributes -> departures (s), as sumo 1.28 spaces them
    ('begin="0" end="10" period="2"', [0, 2, 4, 6, 8]),
    ('begin="0" end="10" period="3"', [0, 3, 6, 9]),
    ('begin="0" end="10" number="4"', [0, 2.5, 5, 7.5]),  # sumo inserts at steps 0, 3, 5, 8
    ('begin="5" period="2" number="3"', [5, 7, 9]),
    ('begin="0" end="7200" personsPerHour="2"', [0, 1800, 3600, 5400]),
    ('begin="0" end="7200" perHour="1.5"', [0, 2400, 4800]),
    ('begin="0" perHour="2" number="3"', [0, 1800, 3600]),
    ('begin="0:0:10" end="0:0:20" period="0:0:5"', [10, 15]),
    ('begin="100" number="2"', [100, 43_300]),  # no end: begin + 24 h
    ('end="10" period="4"', [0, 4, 8]),  # no begin: 0
    ('begin="0" end="1" number="3"', [0, 0.333, 0.666]),  # whole milliseconds apart
    ('begin="0" end="0" period="3"', []),
    ('begin="0" end="10" number="0"', []),
]


@pytest.mark.parametrize(("attrs", "departures"), FLOWS)
def test_person_flows_expand_as_sumo_does(tmp_path, attrs, departures):
    records = read(
        tmp_path, f'<personFlow id="f" {attrs} departPos="4">\n    {STAGE}\n</personFlow>'
    )
    frame = records.requests
    assert frame["time_s"].to_numpy() == pytest.approx(departures)
    assert (frame["day"] == DAY).all() and (frame["origin_pos_m"] == 4.0).all()
    assert set(frame["source_row"]) <= {f"{NAME}:2"}
    assert records.report.rows == len(departures) and records.report.bad == {}


def test_a_person_flow_past_midnight_runs_into_the_next_day(tmp_path):
    records = read(
        tmp_path,
        f'<personFlow id="f" begin="23:00:00" end="25:00:00" period="1800">{STAGE}</personFlow>',
    )
    frame = records.requests
    assert list(frame["day"]) == [DAY, DAY, DAY + 1, DAY + 1]
    assert list(frame["time_s"]) == [82_800.0, 84_600.0, 0.0, 1800.0]


@pytest.mark.parametrize(
    ("attrs", "reason"),
    [
        ('begin="0" end="100" probability="0.1"', "random_person_flow"),
        ('begin="0" end="100" period="exp(0.1)"', "random_person_flow"),
        ('begin="0" end="10" period="3" number="2"', "bad_person_flow"),
        ('begin="0" end="10" period="2" perHour="10"', "bad_person_flow"),
        ('begin="0" end="10" probability="0.5" perHour="10"', "bad_person_flow"),
        ('begin="0" end="10"', "bad_person_flow"),
        ('begin="0" end="10" period="0"', "bad_person_flow"),
        ('begin="0" end="10" perHour="-2"', "bad_person_flow"),
        ('begin="0" end="10" perHour="often"', "bad_person_flow"),
        ('begin="10" end="5" period="1"', "bad_person_flow"),
        ('begin="0" end="10" number="2.5"', "bad_person_flow"),
        ('begin="0" end="10" number="-1"', "bad_person_flow"),
        ('begin="triggered" number="2"', "unparseable_time"),
        ('begin="soon" number="2"', "unparseable_time"),
        ('begin="0" end="later" period="2"', "unparseable_time"),
        ('begin="0" end="10" period="-2"', "unparseable_time"),
        ('begin="0" end="100" period="0.001"', "person_flow_too_large"),
        ('begin="0" number="1e3"', "bad_person_flow"),
    ],
)
def test_person_flows_that_cannot_be_expanded_count_once(tmp_path, attrs, reason):
    records = read(
        tmp_path, f'<personFlow id="f" {attrs}>{STAGE}</personFlow>', max_persons_per_flow=1000
    )
    assert records.requests.empty
    assert records.report.rows == 1 and records.report.bad == {reason: 1}
    assert records.report.samples == {reason: [f"{NAME}:2"]}


def test_a_person_flow_not_used_counts_all_its_persons(tmp_path):
    records = read(
        tmp_path,
        '<personFlow id="walkers" begin="0" end="100" period="10"><walk from="a" to="b"/>'
        "</personFlow>\n"
        '<personFlow id="nowhere" begin="0" number="3"><ride to="b" lines="taxi"/></personFlow>\n'
        '<personFlow id="random" begin="0" end="9" probability="0.5"><walk from="a" to="b"/>'
        "</personFlow>",
    )
    assert records.requests.empty and records.report.rows == 14
    # a plan that is no taxi trip comes first, even in a flow that cannot be expanded
    assert records.report.bad == {"not_a_taxi_trip": 11, "missing_location": 3}
    assert records.report.samples["not_a_taxi_trip"] == [f"{NAME}:2", f"{NAME}:4"]


def test_a_file_across_many_read_chunks(tmp_path):
    persons = [
        f'<person id="p{i}" depart="{i}" departPos="{i % 7}">{STAGE}</person>'
        for i in range(30_000)
    ]
    path = write(tmp_path, "\n".join(persons))
    assert path.stat().st_size > 2 * sumo_routes.CHUNK_BYTES
    frame = read_sumo_routes(path, DATE).requests
    assert len(frame) == 30_000 and frame["source_row"].iloc[-1] == f"{NAME}:30001"
    assert (frame["time_s"].to_numpy() == np.arange(30_000)).all()


def _error(tmp_path, content: bytes | None, name: str = NAME) -> str:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(DemandSourceError) as caught:
        read_sumo_routes(path, DATE)
    message = str(caught.value)
    assert str(path) in message
    return message


def test_a_missing_file_is_an_error(tmp_path):
    assert "does not exist" in _error(tmp_path, None)


def test_a_folder_is_an_error(tmp_path):
    (tmp_path / "routes").mkdir()
    assert "is a folder" in _error(tmp_path, None, name="routes")


@pytest.mark.parametrize("content", [b"", b"  \n\n"])
def test_an_empty_file_is_an_error(tmp_path, content):
    assert "is empty" in _error(tmp_path, content)


@pytest.mark.parametrize("content", [b"day,time,from,to\n1,2,a,b\n", b"\x00\x01binary", b"{}"])
def test_a_file_that_is_not_xml_is_an_error(tmp_path, content):
    message = _error(tmp_path, content)
    assert "is not XML" in message and "line 1" in message


@pytest.mark.parametrize(
    ("text", "line"),
    [
        (f'<routes>\n<person id="p" depart="0">{STAGE}\n</routes>\n', 3),  # person not closed
        (f'<routes>\n<person id="p" depart="0">{STAGE}</person>\n', 3),  # cut off
        ('<routes>\n\n<person id="p" depart="0" depart="1"/>\n</routes>\n', 3),
        ("<routes>\n</routes>\n<routes/>\n", 3),
    ],
)
def test_malformed_xml_is_an_error_naming_the_line(tmp_path, text, line):
    message = _error(tmp_path, text.encode())
    assert f"{NAME}:{line}: malformed XML" in message


def test_another_root_element_is_an_error(tmp_path):
    message = _error(tmp_path, b'<?xml version="1.0"?>\n<net version="1.20">\n</net>\n')
    assert f"{NAME}:2: the root element is <net>" in message and "<routes>" in message


def test_a_broken_gzip_file_is_an_error(tmp_path):
    data = gzip.compress(f'<routes><person id="p" depart="0">{STAGE}</person></routes>'.encode())
    assert "cannot read" in _error(tmp_path, data[: len(data) // 2], name="d.rou.xml.gz")


def test_a_date_that_is_not_iso_is_an_error(tmp_path):
    with pytest.raises(DemandSourceError, match="not an ISO date"):
        read_sumo_routes(write(tmp_path, ""), "05/03/2024")


@given(st.integers(0, 400), st.integers(0, 23), st.integers(0, 59), st.integers(0, 59_999))
def test_clock_forms_are_the_seconds_they_spell(days, hours, minutes, milliseconds):
    seconds = milliseconds / 1000
    expected = days * 86_400 + hours * 3600 + minutes * 60 + seconds
    assert parse_time(f"{days}:{hours}:{minutes}:{seconds}") == pytest.approx(expected)
    assert parse_time(f"{days * 24 + hours}:{minutes:02d}:{seconds}") == pytest.approx(expected)
    assert parse_time(repr(expected)) == expected
    assert sumo_routes.to_ms(expected) == round(expected * 1000)
