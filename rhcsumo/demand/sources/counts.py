"""Demand given as counts: zone-hour tables of pickups (and drop-offs), and OD matrices per time
slice, read into the schema by drawing the counted requests (seeded).

**The slot of a row** is either a ``time`` column (the slot's start, a date-time), or ``date``
and ``hour`` columns, or only ``hour`` (0-23, a table of a typical day: its rows are of
``source.date``, and the source has no days). A slot lasts ``slot_s`` (default 3600 s), which
must be 3600 with an ``hour`` column.

**Zone-hour tables** (``zone-hours``): ``zone``, ``pickups`` and optionally ``dropoffs`` per
slot. Each pickup becomes a request at a uniform time in its slot from its zone; its
destination zone is drawn in proportion to the slot's drop-offs per zone, or, without
drop-offs (or none in the slot), to the slot's pickups. The drop-offs themselves are counted
as drop-off events of the slot (for ``pd`` in a learned model).

**OD matrices** (``od-matrix``): one row per slot, origin and destination zone, with a
``count``: that many requests at uniform times in the slot, from the origin zone to the
destination zone.

A count that is not a whole number gives its whole part and one more with the probability of
its fraction. Default columns (``source.columns`` names others): ``time`` (``slot_start``,
``datetime``, ``hour_start``, ``start_time``, ``interval_start``, ``pickup_hour``), ``date``,
``hour``; zone-hours: ``zone`` (``zone_id``, ``LocationID``, ``PULocationID``,
``community_area``, ``taz``), ``pickups`` (``pickup_count``, ``trips``, ``count``, ``rides``),
``dropoffs`` (``dropoff_count``; an empty cell is 0, noted in the report); OD: ``origin``
(``origin_zone``, ``from_zone``, ``PULocationID``), ``destination`` (``destination_zone``,
``to_zone``, ``DOLocationID``), ``count`` (``trips``, ``flow``, ``demand``).

A row is not used, counted with ``file:line`` samples, when its ``unparseable_time`` (time,
date or hour not readable, an hour not a whole number 0-23), ``missing_zone``,
``unknown_zone`` (not in the zone file) or ``bad_count`` (not a number from 0 to 1,000,000);
and, when the caller reads only some days (a run), ``other_days``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from rhcsumo.demand.history import day_number
from rhcsumo.demand.sources.schema import DROPOFF_SCHEMA, DemandRecords, SourceReport, frame
from rhcsumo.demand.sources.tables import (
    given,
    match_zones,
    numbers,
    parse_times,
    read_table,
    require,
    zone_ids,
)
from rhcsumo.errors import DemandSourceError

SLOT_FIELDS: dict[str, tuple[str, ...]] = {
    "time": (
        "time",
        "slot_start",
        "datetime",
        "hour_start",
        "start_time",
        "interval_start",
        "pickup_hour",
    ),
    "date": ("date",),
    "hour": ("hour", "hour_of_day"),
}
ZONE_HOUR_FIELDS: dict[str, tuple[str, ...]] = {
    **SLOT_FIELDS,
    "zone": ("zone", "zone_id", "LocationID", "PULocationID", "community_area", "taz"),
    "pickups": ("pickups", "pickup_count", "trips", "count", "rides"),
    "dropoffs": ("dropoffs", "dropoff_count"),
}
OD_FIELDS: dict[str, tuple[str, ...]] = {
    **SLOT_FIELDS,
    "origin": ("origin", "origin_zone", "from_zone", "PULocationID"),
    "destination": ("destination", "destination_zone", "to_zone", "DOLocationID"),
    "count": ("count", "trips", "flow", "demand"),
}
MAX_COUNT = 1_000_000
MAX_DRAWN = 10_000_000  # requests drawn from one table at once (about 5 GB)


class _Rows:
    """A table being read: its columns, labels, report and the rows still kept."""

    def __init__(self, path: Path, fmt: str, fields: dict, columns: dict | None) -> None:
        self.path = path
        t = read_table(path, fmt, fields, columns or {})
        self.table, self.labels, self.found, self.names = t.frame, t.labels, t.found, t.names
        self.report = SourceReport(
            source=str(path), format=fmt, rows=len(self.table), columns=self.found
        )
        self.keep = np.ones(len(self.table), dtype=bool)

    def reject(self, reason: str, bad: np.ndarray) -> None:
        bad = np.asarray(bad, dtype=bool) & self.keep
        self.report.add(reason, self.labels[bad])
        self.keep[bad] = False

    def zones(self, field: str, zones: tuple[str, ...] | None) -> np.ndarray:
        require(self.found, [field], self.path, self.names)
        if zones is None:
            raise DemandSourceError(f"{self.path}: zone ids need source.zone_file")
        ids = match_zones(zone_ids(self.table[self.found[field]]), zones)
        self.reject("missing_zone", pd.isna(ids))
        self.reject("unknown_zone", ~np.isin(ids.astype(str), np.array(zones, dtype=str)))
        return ids

    def counts(self, field: str, optional: bool = False) -> np.ndarray:
        """A count column; in an ``optional`` one (drop-offs) an empty cell is 0, noted."""
        require(self.found, [field], self.path, self.names)
        cells = self.table[self.found[field]]
        value = numbers(cells)
        if optional:
            empty = ~given(cells)
            if (empty & self.keep).any():
                self.report.notes[f"{field}_empty_taken_as_0"] = int((empty & self.keep).sum())
            value = np.where(empty, 0.0, value)
        self.reject("bad_count", ~((value >= 0) & (value <= MAX_COUNT)))
        return np.nan_to_num(value)

    def slots(
        self, time_zone: str, time_format: str | None, date: str | None, slot_s: float
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """Local day and start second of each row's slot, and whether the rows have days."""
        found, table = self.found, self.table
        if "time" in found:
            day, start, ok, _ = parse_times(table[found["time"]], time_zone, time_format)
            self.reject("unparseable_time", ~ok)
            self.report.span(day[ok])
            return day, start, True
        if "hour" not in found:
            raise DemandSourceError(
                f"{self.path}: no column for the slot: give a time column (the slot's start) "
                "or date and hour columns; name them in source.columns"
            )
        if slot_s != 3600:
            raise DemandSourceError(
                f"{self.path}: an hour column gives slots of an hour, but source.slot_s is "
                f"{slot_s:g} s; set slot_s: 3600, or give each slot's start in a time column"
            )
        hour = numbers(table[found["hour"]])
        good = (hour >= 0) & (hour <= 23) & (hour == np.round(hour))
        self.reject("unparseable_time", ~good)
        start = np.nan_to_num(hour) * 3600.0
        if "date" in found:
            day, _, ok, _ = parse_times(table[found["date"]], time_zone, time_format)
            self.reject("unparseable_time", ~ok)
            self.report.span(day[ok & good])
            return day, start, True
        if date is None:
            raise DemandSourceError(
                f"{self.path}: its slots are hours of a day without a date; set source.date "
                "to the day they stand for"
            )
        day = np.full(len(table), day_number(date), dtype=np.int64)
        self.report.span(day[:1])
        return day, start, False

    def only_days(self, day: np.ndarray, days: tuple[int, int] | None) -> None:
        if days is not None:
            self.reject("other_days", (day < days[0]) | (day > days[1]))


def _whole(rng: np.random.Generator, count: np.ndarray, path: Path) -> np.ndarray:
    total = float(np.ceil(count).sum())
    if total > MAX_DRAWN:
        raise DemandSourceError(
            f"{path}: its counts add up to {total:,.0f} requests, more than the {MAX_DRAWN:,} "
            "that are drawn at once; cut the table to the days needed"
        )
    whole = np.floor(count)
    return (whole + (rng.uniform(size=count.size) < count - whole)).astype(np.int64)


def _draw_in_slot(
    rng: np.random.Generator,
    slot_key: np.ndarray,
    weights: np.ndarray,
    fallback: np.ndarray,
    req_row: np.ndarray,
) -> np.ndarray:
    """For each request (the row ``req_row`` it comes from), a row of the same slot drawn in
    proportion to ``weights``, or to ``fallback`` in a slot whose weights are all zero: one
    cumulative sum over the rows sorted by slot, and a uniform point in the slot's span."""
    if req_row.size == 0:
        return req_row
    order = np.argsort(slot_key, kind="stable")
    keys = slot_key[order]
    starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])  # first sorted row per slot
    slot_of = np.cumsum(np.r_[True, keys[1:] != keys[:-1]]) - 1  # slot of each sorted row
    ends = np.r_[starts[1:], keys.size] - 1
    use = np.add.reduceat(weights[order], starts) > 0
    w = np.where(use[slot_of], weights[order], fallback[order]).astype(float)
    cum = np.cumsum(w)
    span = np.add.reduceat(w, starts)
    base = cum[ends] - span  # the cumulative weight before each slot
    position = np.empty(order.size, dtype=np.int64)
    position[order] = np.arange(order.size)
    slot = slot_of[position[req_row]]
    target = base[slot] + rng.uniform(size=req_row.size) * span[slot]
    drawn = np.searchsorted(cum, target, side="right")
    return order[np.clip(drawn, starts[slot], ends[slot])]


def _in_time_order(requests: pd.DataFrame) -> pd.DataFrame:
    order = np.lexsort((requests["time_s"].to_numpy(), requests["day"].to_numpy()))
    return requests.iloc[order].reset_index(drop=True)


def _times(
    rng: np.random.Generator, day: np.ndarray, start: np.ndarray, slot_s: float
) -> tuple[np.ndarray, np.ndarray]:
    t = start + rng.uniform(0.0, slot_s, size=start.size)
    return day + (t // 86_400).astype(np.int64), t % 86_400


def read_zone_hours(
    path: Path,
    rng: np.random.Generator,
    zones: tuple[str, ...] | None,
    time_zone: str,
    slot_s: float = 3600.0,
    columns: dict[str, str] | None = None,
    time_format: str | None = None,
    date: str | None = None,
    days: tuple[int, int] | None = None,
) -> DemandRecords:
    """A zone-hour table's requests and drop-offs (see the module docstring); ``days`` (first,
    last local day number) reads only those days."""
    rows = _Rows(path, "zone-hours", ZONE_HOUR_FIELDS, columns)
    day, start, has_days = rows.slots(time_zone, time_format, date, slot_s)
    zone = rows.zones("zone", zones)
    pickups = rows.counts("pickups")
    dropoffs = None
    if "dropoffs" in rows.found and given(rows.table[rows.found["dropoffs"]]).any():
        dropoffs = rows.counts("dropoffs", optional=True)
    elif "dropoffs" in rows.found:  # an empty column is no drop-off count at all
        rows.report.notes["dropoffs_column_empty"] = len(rows.table)
    rows.only_days(day, days)
    k = rows.keep
    day, start, zone, pickups = day[k], start[k], zone[k].astype(str), pickups[k]
    labels = rows.labels[k]
    n_pick = _whole(rng, pickups, path)
    weights = dropoffs[k] if dropoffs is not None else pickups
    slot_key = day * 86_400 + start.astype(np.int64)
    req_row = np.repeat(np.arange(day.size), n_pick)
    destination = zone[_draw_in_slot(rng, slot_key, weights, pickups, req_row)]
    req_day, req_t = _times(rng, day[req_row], start[req_row], slot_s)
    requests = frame(
        {
            "day": req_day,
            "time_s": req_t,
            "origin_zone": zone[req_row],
            "destination_zone": destination,
            "source_row": labels[req_row],
        }
    )
    drops = None
    if dropoffs is not None:
        n_drop = _whole(rng, dropoffs[k], path)
        drop_row = np.repeat(np.arange(day.size), n_drop)
        d_day, d_t = _times(rng, day[drop_row], start[drop_row], slot_s)
        drops = frame({"day": d_day, "time_s": d_t, "zone": zone[drop_row]}, DROPOFF_SCHEMA)
    return DemandRecords(
        requests=_in_time_order(requests), report=rows.report, has_days=has_days, dropoffs=drops
    )


def read_od_matrix(
    path: Path,
    rng: np.random.Generator,
    zones: tuple[str, ...] | None,
    time_zone: str,
    slot_s: float = 3600.0,
    columns: dict[str, str] | None = None,
    time_format: str | None = None,
    date: str | None = None,
    days: tuple[int, int] | None = None,
) -> DemandRecords:
    """An OD matrix's requests (see the module docstring)."""
    rows = _Rows(path, "od-matrix", OD_FIELDS, columns)
    day, start, has_days = rows.slots(time_zone, time_format, date, slot_s)
    origin = rows.zones("origin", zones)
    destination = rows.zones("destination", zones)
    count = rows.counts("count")
    rows.only_days(day, days)
    k = rows.keep
    n = _whole(rng, count[k], path)
    row = np.repeat(np.arange(int(k.sum())), n)
    req_day, req_t = _times(rng, day[k][row], start[k][row], slot_s)
    requests = frame(
        {
            "day": req_day,
            "time_s": req_t,
            "origin_zone": origin[k].astype(str)[row],
            "destination_zone": destination[k].astype(str)[row],
            "source_row": rows.labels[k][row],
        }
    )
    return DemandRecords(requests=_in_time_order(requests), report=rows.report, has_days=has_days)
