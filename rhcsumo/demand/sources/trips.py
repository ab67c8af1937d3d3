"""Trip records (CSV or Parquet): one row per trip, with its pickup time and, per end, either
coordinates or a zone id of the source's zone file. The New York TLC layout is read as it is.

Fields, with the column names tried by default (``source.columns`` names others):

- ``pickup_time`` (required): ``pickup_time``, ``pickup_datetime``, ``tpep_pickup_datetime``,
  ``lpep_pickup_datetime``, ``request_datetime``, ``trip_start_timestamp``;
- ``dropoff_time``: ``dropoff_time``, ``dropoff_datetime``, ``tpep_dropoff_datetime``,
  ``lpep_dropoff_datetime``, ``trip_end_timestamp``;
- the origin, either ``pickup_lon``/``pickup_lat`` (``pickup_longitude``/``pickup_latitude``,
  ``pickup_centroid_longitude``/``..._latitude``) or ``pickup_zone`` (``PULocationID``,
  ``pickup_zone_id``, ``pickup_community_area``); the destination alike with ``dropoff_``
  (``DOLocationID``, ...). Coordinates are used when both columns are there, and a row whose
  coordinate cells are empty falls back to its zone when there is a zone column;
- ``passengers``: ``passengers``, ``passenger_count`` (an empty cell or 0, as the TLC records
  a count nobody keyed in, is one passenger, counted in the report's notes);
- ``earliest_pickup``: ``earliest_pickup``, ``earliest_pickup_time``.

A row is not used, and is counted with ``file:line`` samples, when its

- ``unparseable_time``: pickup time (or a given drop-off or earliest-pickup time) is not a time
  of 1970-2100;
- ``dropoff_before_pickup``: drop-off is before its pickup (as instants where both times fix
  one, by an offset or as Unix seconds: a trip across the repeated hour of a DST change is
  kept; else on the wall clock);
- ``bad_coordinates``: coordinates are not numbers, out of range, or exactly 0, 0 (the TLC's
  "no fix");
- ``missing_zone`` / ``unknown_zone``: zone id is empty / not in the zone file, as written or
  as the same whole number (``7`` is ``007``); the TLC's 264 and 265, "Unknown" and "Outside of
  NYC", are not in its zone file;
- ``bad_passengers``: passenger count is not a whole number from 0 to 100.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from rhcsumo.demand.sources.schema import DemandRecords, SourceReport, frame
from rhcsumo.demand.sources.tables import (
    given,
    match_zones,
    numbers,
    parse_times,
    read_table,
    require,
    zone_ids,
)
from rhcsumo.errors import DemandSourceError, clip

FIELDS: dict[str, tuple[str, ...]] = {
    "pickup_time": (
        "pickup_time",
        "pickup_datetime",
        "tpep_pickup_datetime",
        "lpep_pickup_datetime",
        "request_datetime",
        "trip_start_timestamp",
    ),
    "dropoff_time": (
        "dropoff_time",
        "dropoff_datetime",
        "tpep_dropoff_datetime",
        "lpep_dropoff_datetime",
        "trip_end_timestamp",
    ),
    "pickup_lon": ("pickup_lon", "pickup_longitude", "pickup_centroid_longitude"),
    "pickup_lat": ("pickup_lat", "pickup_latitude", "pickup_centroid_latitude"),
    "dropoff_lon": ("dropoff_lon", "dropoff_longitude", "dropoff_centroid_longitude"),
    "dropoff_lat": ("dropoff_lat", "dropoff_latitude", "dropoff_centroid_latitude"),
    "pickup_zone": ("pickup_zone", "PULocationID", "pickup_zone_id", "pickup_community_area"),
    "dropoff_zone": (
        "dropoff_zone",
        "DOLocationID",
        "dropoff_zone_id",
        "dropoff_community_area",
    ),
    "passengers": ("passengers", "passenger_count"),
    "earliest_pickup": ("earliest_pickup", "earliest_pickup_time"),
}
MAX_PASSENGERS = 100


def read_trip_records(
    path: Path,
    time_zone: str,
    columns: dict[str, str] | None = None,
    zones: tuple[str, ...] | None = None,
    time_format: str | None = None,
) -> DemandRecords:
    """The trip records of ``path`` in the schema (see the module docstring); ``zones`` are
    the names of the zone file's zones (needed when an end is given by zone id)."""
    t = read_table(path, "trip records", FIELDS, columns or {})
    table, labels, found = t.frame, t.labels, t.found
    require(found, ["pickup_time"], path, t.names)
    report = SourceReport(source=str(path), format="trip-records", rows=len(table), columns=found)
    keep = np.ones(len(table), dtype=bool)

    def reject(reason: str, bad: np.ndarray) -> None:
        bad = np.asarray(bad, dtype=bool) & keep
        report.add(reason, labels[bad])
        keep[bad] = False

    day, second, ok, picked = parse_times(table[found["pickup_time"]], time_zone, time_format)
    reject("unparseable_time", ~ok)
    report.span(day[ok])
    out: dict[str, np.ndarray] = {"day": day, "time_s": second}
    for field, name in (("dropoff_time", "dropoff_s"), ("earliest_pickup", "earliest_pickup_s")):
        if field not in found:
            continue
        cells = table[found[field]]
        present = given(cells)
        d, sec, ok_, instant = parse_times(cells, time_zone, time_format)
        reject("unparseable_time", present & ~ok_)
        out[name] = np.where(present & ok_, (d - day) * 86_400.0 + sec, np.nan)
        if field == "dropoff_time":  # as instants where both times fix one (DST's repeat)
            both = np.isfinite(instant) & np.isfinite(picked)
            with np.errstate(invalid="ignore"):
                earlier = np.where(both, instant < picked, out[name] < second)
            reject("dropoff_before_pickup", present & ok_ & earlier)
    for end, prefix in (("origin", "pickup"), ("destination", "dropoff")):
        by_xy = _coordinates(table, found, prefix)
        # with coordinates, a zone column is only a fallback, used when there is a zone file
        by_zone = (
            None
            if by_xy is not None and zones is None
            else _zones(table, found, f"{prefix}_zone", zones, path, end)
        )
        if by_xy is None and by_zone is None:
            raise DemandSourceError(
                f"{path}: no {prefix} location: neither {prefix}_lon/{prefix}_lat nor "
                f"{prefix}_zone columns (the file has {clip(', '.join(t.names), 300, quote=False)}"
                "); name them in source.columns"
            )
        use_zone = np.zeros(len(table), dtype=bool)
        if by_xy is not None:
            x, y = by_xy
            blank = np.isnan(x) & np.isnan(y)
            if by_zone is not None:  # a row without coordinates falls back to its zone
                use_zone = blank & pd.notna(by_zone)
            good = (np.abs(x) <= 180) & (np.abs(y) <= 90) & ~((x == 0) & (y == 0))
            reject("bad_coordinates", ~good & ~use_zone)
            out[f"{end}_lon"] = np.where(use_zone, np.nan, x)
            out[f"{end}_lat"] = np.where(use_zone, np.nan, y)
        else:
            use_zone[:] = True
        if by_zone is not None:
            reject("missing_zone", use_zone & pd.isna(by_zone))
            known = np.isin(by_zone.astype(str), np.array(zones, dtype=str))
            reject("unknown_zone", use_zone & ~known)
            out[f"{end}_zone"] = np.where(use_zone, by_zone, None)
    if "passengers" in found:
        cells = table[found["passengers"]]
        count = numbers(cells)
        unknown = ~given(cells) | (count == 0)  # the TLC records 0 when nobody keyed it in
        good = unknown | ((count >= 1) & (count <= MAX_PASSENGERS) & (count == np.round(count)))
        reject("bad_passengers", ~good)
        if (unknown & keep).any():
            report.notes["passengers_unknown_taken_as_1"] = int((unknown & keep).sum())
        out["passengers"] = np.where(unknown | ~good, 1, np.nan_to_num(count)).astype(np.int64)
    out["source_row"] = labels
    requests = frame({k: v[keep] for k, v in out.items()})
    return DemandRecords(requests=requests, report=report)


def _coordinates(
    table: pd.DataFrame, found: dict[str, str], prefix: str
) -> tuple[np.ndarray, np.ndarray] | None:
    lon, lat = f"{prefix}_lon", f"{prefix}_lat"
    if lon not in found or lat not in found:
        return None
    return numbers(table[found[lon]]), numbers(table[found[lat]])


def _zones(
    table: pd.DataFrame,
    found: dict[str, str],
    field: str,
    zones: tuple[str, ...] | None,
    path: Path,
    end: str,
) -> np.ndarray | None:
    if field not in found:
        return None
    if zones is None:
        raise DemandSourceError(
            f"{path}: the {end} is a zone id (column {found[field]!r}); give source.zone_file, "
            "the zones' polygons (or name the coordinates in source.columns)"
        )
    return match_zones(zone_ids(table[found[field]]), zones)
