"""Taxi requests read from a SUMO route file: the persons whose plan starts with a taxi ride.

A route file (``.rou.xml`` or any ``.xml``; gzip-compressed when it starts with gzip's magic
bytes, whatever its name) has a root ``<routes>`` (or ``<additional>``) holding ``<person>`` and
``<personFlow>`` elements, each with a plan of stages (``<ride>``, ``<personTrip>``, ``<walk>``,
``<stop>``). It is read as a stream (expat): a million persons take memory for their rows only.
A person is a taxi request when the FIRST stage of its plan is

- a ``<ride>`` whose ``lines`` is one taxi line, ``taxi`` or ``taxi:<fleet>`` (SUMO reserves a
  taxi only for a ride with exactly one such line), or
- a ``<personTrip>`` whose ``modes`` (else the person's ``modes``) include ``taxi`` (SUMO may
  route a short one on foot; it is a request here all the same).

Each is one row of the schema (:mod:`rhcsumo.demand.sources.schema`), with ``has_days=False``:

- time: the person's ``depart`` (``12.5``, ``1e3``, ``h:m:s`` or ``d:h:m:s``, as SUMO reads it)
  to the millisecond, in seconds from local midnight of ``date``, the day time 0 stands for:
  ``day`` is the day number of ``date`` plus ``depart // 86400``, ``time_s`` the rest;
- places: the stage's ``from`` edge or ``fromLonLat="lon,lat"``, and its ``to`` or ``toLonLat``.
  Given both, a ride uses the edge and a personTrip the lon/lat, as SUMO 1.28 does (SUMO takes
  lon/lat from personTrips only; here rides may have them too);
- positions: the person's ``departPos`` and the stage's ``arrivalPos`` when they are numbers (a
  negative one counts from the edge's end in SUMO and is kept as it is); ``random``, ``max``
  and the like leave NaN, which is no rejection. The personTrip's ``departPos`` and the
  person's ``arrivalPos`` (both ignored by SUMO) and ``group`` are not read;
- one passenger; ``source_row`` is ``<file name>:<line>`` of the ``<person>`` start tag.

A ``<personFlow>`` is expanded as SUMO 1.28 does with ``--begin 0`` and no ``--end``: ``begin``
(default 0), ``end`` (default ``begin`` + 24 h) and ``number``, ``period`` or
``personsPerHour``/``perHour`` give departures whole milliseconds apart (SUMO inserts each at
the next step), each a row with the flow's ``file:line``; ``number="0"`` gives none. The plan
is checked once, and a reason counts all the flow's persons.

``report.rows`` counts the persons read (a flow that cannot be expanded as one); every person
not used is counted under one reason, with ``file:line`` samples:

- ``not_a_taxi_trip``: no stage is a taxi ride (a walk, a bus ride, a ride without ``lines``,
  which is ``ANY``, a personTrip without taxi mode), or there is no stage;
- ``taxi_stage_not_first``: a later stage is a taxi ride, but the plan starts with another (a
  walk to the pick-up, a stop), so the time of the request is unknown;
- ``taxi_among_other_lines``: the ride's ``lines`` list a taxi line with others (``taxi bus``),
  for which SUMO makes no taxi reservation: give ``lines="taxi"`` alone;
- ``unparseable_time``: ``depart`` (a flow's ``begin``, ``end``, ``period``) is missing,
  ``triggered``, negative or not a decimal number or clock time (hex, ``inf``, ``12:00``, white
  space), or beyond SUMO's range (about 2.9e8 years);
- ``time_out_of_range``: ``depart`` falls after 9999-12-31, which has no calendar date;
- ``missing_location``: an end of the stage has no place at all (SUMO stops on it too);
- ``unsupported_location``: an end given only as ``fromXY``/``toXY`` (network x-y),
  ``fromJunction``/``toJunction``, ``fromTaz``/``toTaz`` or a stopping place (``busStop``,
  ``trainStop``, ``parkingArea``, ``containerStop``, ``chargingStation``), which need the
  network or its additional files: give the edge or the lon/lat as well;
- ``bad_coordinates``: a lon/lat that is not two (or three, with a height) finite decimal
  numbers with the longitude in [-180, 180] and the latitude in [-90, 90];
- ``random_person_flow``: a flow with ``probability`` or ``period="exp(...)"``, whose persons
  SUMO draws at random with a seed this reader does not have;
- ``bad_person_flow``: a flow SUMO refuses: two of ``period``, ``personsPerHour``, ``perHour``,
  ``probability``; ``end`` and ``number`` with one of them; neither ``number`` nor a rate; a
  rate that is not positive; a ``number`` not a whole number >= 0; ``end`` before ``begin``;
- ``person_flow_too_large``: a flow of more than ``max_persons_per_flow`` persons.

Vehicles, trips, flows, vTypes, routes, containers and all other elements are skipped, not
counted, as is what lies inside a stage (``<param>``). A file that does not exist, is a folder,
is empty, is not XML (or bad gzip), is malformed XML (its line is named) or has another root (a
network's ``<net>``) is a :class:`~rhcsumo.errors.DemandSourceError`; a route file without
persons gives an empty table (the caller warns).
"""

from __future__ import annotations

import datetime as dt
import gzip
import itertools
import math
import re
import zlib
from array import array
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from xml.parsers import expat

import numpy as np

from rhcsumo.demand import history
from rhcsumo.demand.sources import schema
from rhcsumo.errors import DemandSourceError, clip

FORMAT = "sumo-routes"
ROOTS = ("routes", "additional")
PERSONS = frozenset({"person", "personFlow"})
STAGES = frozenset({"ride", "personTrip", "walk", "stop"})
STOPPING_PLACES = ("busStop", "trainStop", "parkingArea", "containerStop", "chargingStation")
UNSUPPORTED = {
    "from": ("fromXY", "fromJunction", "fromTaz"),
    "to": ("toXY", "toJunction", "toTaz", *STOPPING_PLACES),
}
FLOW_RATES = ("period", "personsPerHour", "perHour", "vehsPerHour", "probability")
COLUMNS = {  # where each field comes from (SourceReport.columns)
    "time_s": "depart (personFlow: begin, end, number, period, perHour)",
    "origin_edge": "from",
    "origin_lon": "fromLonLat",
    "origin_lat": "fromLonLat",
    "origin_pos_m": "departPos",
    "destination_edge": "to",
    "destination_lon": "toLonLat",
    "destination_lat": "toLonLat",
    "destination_pos_m": "arrivalPos",
}
_NUMBERS = tuple(f"{end}_{n}" for end in ("origin", "destination") for n in ("lon", "lat", "pos_m"))
DAY_MS = 86_400_000
MAX_TIME_S = 9_223_372_036_854_773  # beyond, SUMO: "exceeds the time value range"
LAST_DAY = history.day_number(dt.date.max)
CHUNK_BYTES = 1 << 20
DEFAULT_MAX_PERSONS_PER_FLOW = 1_000_000
_SIGNED = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_UNSIGNED = re.compile(r"(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_CLOCK_WEIGHTS = {3: (3600, 60, 1), 4: (86_400, 3600, 60, 1)}

Place = tuple[str | None, float, float]  # (edge, lon, lat); the unused way is None or NaN
Schedule = tuple[int, int, int]  # (first departure ms, ms between departures, persons)
Request = tuple[Place, Place, float, float]  # origin, destination, their positions (m)


def parse_time(text: str | None) -> float | None:
    """Seconds of a SUMO time (``12.5``, ``+1e3``, ``h:m:s``, ``d:h:m:s`` with unsigned decimal
    fields); None if it is none of these or is negative or not finite."""
    if text is None:
        return None
    fields = text.split(":")
    if len(fields) == 1 and _SIGNED.fullmatch(text):
        value = float(text)
    elif len(fields) in _CLOCK_WEIGHTS and all(_UNSIGNED.fullmatch(f) for f in fields):
        value = sum(w * float(f) for w, f in zip(_CLOCK_WEIGHTS[len(fields)], fields, strict=True))
    else:
        return None
    return value + 0.0 if 0 <= value <= MAX_TIME_S else None  # + 0.0: no -0.0; NaN fails


def to_ms(seconds: float) -> int:
    """Whole milliseconds of a time, rounded half up (SUMO's TIME2STEPS)."""
    return math.floor(seconds * 1000 + 0.5)


def parse_number(text: str | None) -> float:
    """A position in metres if ``text`` is a finite decimal number, else NaN (``random``)."""
    if text is None or not _SIGNED.fullmatch(text):
        return math.nan
    value = float(text)
    return value if math.isfinite(value) else math.nan


def parse_lonlat(text: str) -> tuple[float, float] | None:
    """``(lon, lat)`` of ``"lon,lat"`` or ``"lon,lat,z"``; None unless finite and in range."""
    fields = [f.strip() for f in text.split(",")]
    if len(fields) not in (2, 3) or not all(_SIGNED.fullmatch(f) for f in fields):
        return None
    lon, lat, *height = (float(f) for f in fields)
    finite = all(math.isfinite(v) for v in (lon, lat, *height))
    return (lon, lat) if finite and abs(lon) <= 180 and abs(lat) <= 90 else None


def taxi_stage(tag: str, attrs: dict[str, str], person_modes: str = "") -> str | None:
    """``"taxi"`` for a stage SUMO serves by taxi, ``"mixed"`` for a ride whose ``lines`` list a
    taxi line among others (SUMO reserves no taxi for it), else None."""
    if tag == "ride":
        lines = set(attrs.get("lines", "").split())
        if any(line == "taxi" or line.startswith("taxi:") for line in lines):
            return "taxi" if len(lines) == 1 else "mixed"
    elif tag == "personTrip" and "taxi" in attrs.get("modes", person_modes).split():
        return "taxi"
    return None


def locate(attrs: dict[str, str], end: str, lonlat_first: bool) -> Place | str:
    """The place of one end (``"from"`` or ``"to"``) of a stage, or the reason it has none."""
    edge = attrs.get(end) or None
    lonlat = attrs.get(f"{end}LonLat")
    if lonlat is not None and (edge is None or lonlat_first):
        point = parse_lonlat(lonlat)
        return "bad_coordinates" if point is None else (None, point[0], point[1])
    if edge is not None:
        return edge, math.nan, math.nan
    if any(attrs.get(name) for name in UNSUPPORTED[end]):
        return "unsupported_location"
    return "missing_location"


def flow_schedule(attrs: dict[str, str], max_persons: int) -> Schedule | str:
    """The departures of a ``<personFlow>`` as SUMO spaces them, or the reason it cannot be
    expanded (SUMO's checks, in its order: SUMOVehicleParserHelper::parseFlowAttributes)."""
    rates = [name for name in FLOW_RATES if name in attrs]
    rate = rates[0] if rates else None
    has_number, has_end = "number" in attrs, "end" in attrs
    if len(rates) > 1 or (rate and has_number and has_end) or not (rate or has_number):
        return "bad_person_flow"
    if rate == "probability" or attrs.get("period", "").startswith("exp("):
        return "random_person_flow"
    begin, end = parse_time(attrs.get("begin", "0")), parse_time(attrs.get("end", "0"))
    if begin is None or end is None:
        return "unparseable_time"
    begin_ms = to_ms(begin)
    end_ms = to_ms(end) if has_end else begin_ms + DAY_MS
    offset_ms = None
    if rate == "period":
        period = parse_time(attrs["period"])
        if period is None:
            return "unparseable_time"
        offset_ms = to_ms(period)
    elif rate:
        per_hour = parse_number(attrs[rate])
        seconds = 3600 / per_hour if per_hour > 0 else 0.0
        offset_ms = to_ms(seconds) if seconds <= MAX_TIME_S else 0
    if end_ms < begin_ms or (offset_ms is not None and offset_ms <= 0):
        return "bad_person_flow"
    if has_number:
        if not _INTEGER.fullmatch(attrs["number"]) or int(attrs["number"]) < 0:
            return "bad_person_flow"
        count = int(attrs["number"])
        if offset_ms is None:
            offset_ms = (end_ms - begin_ms) // count if count else 0
    else:
        count = -(-(end_ms - begin_ms) // offset_ms)  # ceil
    if count > max_persons:
        return "person_flow_too_large"
    return begin_ms, offset_ms or 0, count


@dataclass
class _Person:
    """A ``<person>`` or ``<personFlow>`` being read: its attributes and first stage."""

    tag: str
    attrs: dict[str, str]
    line: int
    first: tuple[str, dict[str, str]] | None = None
    taxi_later: bool = False  # a stage after the first is a taxi ride


class _Rows:
    """The requests read so far, column by column in compact arrays (an edge id is kept once,
    however many rows name it), and the persons not used by reason: [count, samples]."""

    def __init__(self) -> None:
        self.depart_ms, self.lines = array("q"), array("q")
        self.numbers = {name: array("d") for name in _NUMBERS}
        self.edges: dict[str, list[str | None]] = {"origin_edge": [], "destination_edge": []}
        self.known: dict[str, str] = {}
        self.persons = 0
        self.bad: dict[str, list] = {}

    def reject(self, reason: str, line: int, count: int) -> None:
        entry = self.bad.setdefault(reason, [0, []])
        entry[0] += count
        if len(entry[1]) < schema.SAMPLES_PER_REASON:
            entry[1].append(line)

    def add(self, schedule: Schedule, request: Request, line: int) -> None:
        first_ms, offset_ms, count = schedule
        self.depart_ms.extend(first_ms + offset_ms * i for i in range(count))
        self.lines.extend(itertools.repeat(line, count))
        (origin, o_lon, o_lat), (destination, d_lon, d_lat), o_pos, d_pos = request
        for name, value in zip(_NUMBERS, (o_lon, o_lat, o_pos, d_lon, d_lat, d_pos), strict=True):
            self.numbers[name].extend(itertools.repeat(value, count))
        for name, edge in (("origin_edge", origin), ("destination_edge", destination)):
            edge = self.known.setdefault(edge, edge) if edge is not None else None
            self.edges[name].extend(itertools.repeat(edge, count))


class _Reader:
    """expat handlers that turn persons into rows as their end tags go by."""

    def __init__(self, path: Path, first_day: int, max_persons_per_flow: int):
        self.path = path
        self.last_ms = (LAST_DAY - first_day + 1) * DAY_MS - 1
        self.max_persons = max_persons_per_flow
        self.rows = _Rows()
        self.depth, self.rooted = 0, False  # rooted: the root element has begun
        self.person: _Person | None = None
        self.parser = expat.ParserCreate()
        self.parser.StartElementHandler = self._start
        self.parser.EndElementHandler = self._end

    def _start(self, tag: str, attrs: dict[str, str]) -> None:
        self.depth += 1
        line = self.parser.CurrentLineNumber
        if self.depth == 1:
            self.rooted = True
            if tag not in ROOTS:
                raise DemandSourceError(
                    f"{self.path}:{line}: the root element is <{clip(tag, quote=False)}>: "
                    "expected a SUMO route file, whose root is <routes> (or <additional>) "
                    "holding <person> elements; check that the demand names the route file"
                )
        elif self.depth == 2 and tag in PERSONS:
            self.person = _Person(tag, attrs, line)
        elif self.depth == 3 and self.person is not None and tag in STAGES:
            person = self.person
            if person.first is None:
                person.first = (tag, attrs)
            elif taxi_stage(tag, attrs, person.attrs.get("modes", "")):
                person.taxi_later = True

    def _end(self, tag: str) -> None:
        if self.depth == 2 and self.person is not None:
            self._finish(self.person)
            self.person = None
        self.depth -= 1

    def _finish(self, person: _Person) -> None:
        if person.tag == "person":
            depart = parse_time(person.attrs.get("depart"))
            schedule = "unparseable_time" if depart is None else (to_ms(depart), 0, 1)
        else:
            schedule = flow_schedule(person.attrs, self.max_persons)
        count = schedule[2] if isinstance(schedule, tuple) else 1
        self.rows.persons += count
        if count == 0:
            return
        request = _request(person, schedule, self.last_ms)
        if isinstance(request, str):
            self.rows.reject(request, person.line, count)
        else:
            self.rows.add(schedule, request, person.line)


def _plan_reason(person: _Person) -> str | None:
    """Why a person's plan is not a taxi request (None: it is one)."""
    if person.first is not None:
        kind = taxi_stage(*person.first, person.attrs.get("modes", ""))
        if kind == "taxi":
            return None
        if kind == "mixed":
            return "taxi_among_other_lines"
    return "taxi_stage_not_first" if person.taxi_later else "not_a_taxi_trip"


def _request(person: _Person, schedule: Schedule | str, last_ms: int) -> Request | str:
    """A taxi person's places and positions, or the reason it is not a request."""
    reason = _plan_reason(person) or (schedule if isinstance(schedule, str) else None)
    if reason is not None or person.first is None or isinstance(schedule, str):
        return reason or "not_a_taxi_trip"
    first_ms, offset_ms, count = schedule
    if first_ms + offset_ms * (count - 1) > last_ms:
        return "time_out_of_range"
    tag, attrs = person.first
    origin = locate(attrs, "from", lonlat_first=tag == "personTrip")
    destination = locate(attrs, "to", lonlat_first=tag == "personTrip")
    for place in (origin, destination):
        if isinstance(place, str):
            return place
    departure, arrival = person.attrs.get("departPos"), attrs.get("arrivalPos")
    return origin, destination, parse_number(departure), parse_number(arrival)


def _chunks(path: Path) -> Iterator[bytes]:
    """The file's bytes in chunks, gunzipped if it starts with gzip's magic bytes."""
    with path.open("rb") as raw:
        compressed = raw.read(2) == b"\x1f\x8b"
        raw.seek(0)
        stream = gzip.GzipFile(fileobj=raw, mode="rb") if compressed else raw
        while chunk := stream.read(CHUNK_BYTES):
            yield chunk


def _check_path(path: Path) -> None:
    if path.is_dir():
        raise DemandSourceError(
            f"SUMO route file {path} is a folder: expected a route file (.rou.xml, or .rou.xml.gz "
            "compressed); name the file in the folder"
        )
    if not path.exists():
        raise DemandSourceError(
            f"SUMO route file {path} does not exist (a relative path is taken from {Path.cwd()}): "
            "check the path, or write the file (e.g. with SUMO's randomTrips.py --persontrips)"
        )


def _first_day(date: str | dt.date, path: Path) -> int:
    try:
        return history.day_number(date)
    except (TypeError, ValueError):
        raise DemandSourceError(
            f"the date {clip(date)} given for SUMO route file {path} is not an ISO date: give the "
            "day its time 0 stands for as YYYY-MM-DD (e.g. 2008-05-20)"
        ) from None


def _xml_error(path: Path, exc: expat.ExpatError, rooted: bool) -> DemandSourceError:
    what = expat.ErrorString(exc.code)
    if not rooted:
        return DemandSourceError(
            f"SUMO route file {path} is not XML ({what} at line {exc.lineno}, column "
            f"{exc.offset + 1}): expected a route file, <routes> holding <person> elements"
        )
    return DemandSourceError(
        f"{path}:{exc.lineno}: malformed XML at column {exc.offset + 1} ({what}): expected a "
        "well-formed SUMO route file; check that it is complete (not cut off) and fix the line"
    )


def read_sumo_routes(
    path: str | Path,
    date: str | dt.date,
    *,
    max_persons_per_flow: int = DEFAULT_MAX_PERSONS_PER_FLOW,
) -> schema.DemandRecords:
    """The taxi requests of a SUMO route file, with ``date`` the day its time 0 stands for (see
    the module docstring for what is read and what is counted as not used)."""
    path = Path(path)
    first_day = _first_day(date, path)
    _check_path(path)
    reader = _Reader(path, first_day, max_persons_per_flow)
    try:
        blank = True
        for chunk in _chunks(path):
            blank = blank and not chunk.strip()
            reader.parser.Parse(chunk, False)
        if blank:
            raise DemandSourceError(
                f"SUMO route file {path} is empty: expected a route file, at least <routes/> "
                "(one without persons gives no request)"
            )
        reader.parser.Parse(b"", True)
    except expat.ExpatError as exc:
        raise _xml_error(path, exc, reader.rooted) from None
    except (OSError, EOFError, zlib.error) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise DemandSourceError(
            f"cannot read SUMO route file {path} ({reason}): expected a readable route file, "
            "plain XML or gzip-compressed"
        ) from None
    return _records(reader.rows, path, first_day)


def _records(rows: _Rows, path: Path, first_day: int) -> schema.DemandRecords:
    """The rows read as a table of the schema, and the report of the persons not used."""
    ms = np.array(rows.depart_ms, dtype=np.int64)
    labels = np.array([f"{path.name}:{line}" for line in rows.lines], dtype=object)
    columns: dict[str, object] = {
        "day": first_day + ms // DAY_MS,
        "time_s": (ms % DAY_MS) / 1000.0,
        **{name: np.array(values, dtype=np.float64) for name, values in rows.numbers.items()},
        **{name: np.array(edges, dtype=object) for name, edges in rows.edges.items()},
        "source_row": labels,
    }
    report = schema.SourceReport(str(path), FORMAT, rows=rows.persons, columns=dict(COLUMNS))
    for reason, (count, lines) in rows.bad.items():
        report.add(reason, [f"{path.name}:{line}" for line in lines], count)
    return schema.DemandRecords(requests=schema.frame(columns), report=report, has_days=False)
