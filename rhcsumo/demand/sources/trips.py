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
  (``DOLocationID``, ...). Coordinates are used when both columns are there;
- ``passengers``: ``passengers``, ``passenger_count`` (an empty cell or 0, as the TLC records
  a count nobody keyed in, is one passenger, counted in the report's notes);
- ``earliest_pickup``: ``earliest_pickup``, ``earliest_pickup_time``.

A row is not used, and is counted with ``file:line`` samples, when its

- ``unparseable_time``: pickup time (or a given drop-off or earliest-pickup time) is not a time
  of 1970-2100;
- ``dropoff_before_pickup``: drop-off is before its pickup;
- ``bad_coordinates``: coordinates are not numbers, out of range, or exactly 0, 0 (the TLC's
  "no fix");
- ``missing_zone`` / ``unknown_zone``: zone id is empty / not in the zone file (the TLC's 264
  and 265, "Unknown" and "Outside of NYC", are not in its zone file);
- ``bad_passengers``: passenger count is not a whole number from 0 to 100.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from rhcsumo.demand.sources.schema import DemandRecords, SourceReport, frame
from rhcsumo.demand.sources.tables import (
    find_columns,
    numbers,
    parse_times,
    read_table,
    require,
    zone_ids,
)
from rhcsumo.errors import DemandSourceError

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
    table, labels = read_table(path, "trip records")
    found = find_columns(table, FIELDS, columns or {}, path)
    require(found, ["pickup_time"], path, table)
    report = SourceReport(source=str(path), format="trip-records", rows=len(table), columns=found)
    keep = np.ones(len(table), dtype=bool)

    def reject(reason: str, bad: np.ndarray) -> None:
        bad = bad & keep
        report.add(reason, labels[bad])
        keep[bad] = False

    day, second, ok = parse_times(table[found["pickup_time"]], time_zone, time_format)
    reject("unparseable_time", ~ok)
    out: dict[str, np.ndarray] = {"day": day, "time_s": second}
    for field, name in (("dropoff_time", "dropoff_s"), ("earliest_pickup", "earliest_pickup_s")):
        if field not in found:
            continue
        cells = table[found[field]]
        given = _given(cells)
        d, s, ok_ = parse_times(cells, time_zone, time_format)
        reject("unparseable_time", given & ~ok_)
        out[name] = np.where(given & ok_, (d - day) * 86_400.0 + s, np.nan)
    if "dropoff_s" in out:
        reject("dropoff_before_pickup", out["dropoff_s"] < second)
    for end, prefix in (("origin", "pickup"), ("destination", "dropoff")):
        lon, lat = f"{prefix}_lon", f"{prefix}_lat"
        if lon in found and lat in found:
            x, y = numbers(table[found[lon]]), numbers(table[found[lat]])
            good = (np.abs(x) <= 180) & (np.abs(y) <= 90) & ~((x == 0) & (y == 0))
            reject("bad_coordinates", ~good)
            out[f"{end}_lon"], out[f"{end}_lat"] = x, y
        elif f"{prefix}_zone" in found:
            ids = zone_ids(table[found[f"{prefix}_zone"]])
            if zones is None:
                raise DemandSourceError(
                    f"{path}: the {end} is a zone id (column {found[f'{prefix}_zone']!r}); "
                    "give source.zone_file, the zones' polygons"
                )
            reject("missing_zone", np.array([z is None for z in ids]))
            reject("unknown_zone", ~np.isin(ids.astype(str), np.array(zones, dtype=str)))
            out[f"{end}_zone"] = ids
        else:
            raise DemandSourceError(
                f"{path}: no {prefix} location: neither {lon}/{lat} nor {prefix}_zone columns "
                f"(the file has {', '.join(map(str, table.columns))}); name them in "
                "source.columns"
            )
    if "passengers" in found:
        cells = table[found["passengers"]]
        count = numbers(cells)
        unknown = ~_given(cells) | (count == 0)  # the TLC records 0 when nobody keyed it in
        good = unknown | ((count >= 1) & (count <= MAX_PASSENGERS) & (count == np.round(count)))
        reject("bad_passengers", ~good)
        if (unknown & keep).any():
            report.notes["passengers_unknown_taken_as_1"] = int((unknown & keep).sum())
        out["passengers"] = np.where(unknown | ~good, 1, np.nan_to_num(count)).astype(np.int64)
    out["source_row"] = labels
    requests = frame({k: v[keep] for k, v in out.items()})
    return DemandRecords(requests=requests, report=report)


def _given(cells: pd.Series) -> np.ndarray:
    """Cells that hold something (not empty, not null)."""
    if pd.api.types.is_object_dtype(cells) or pd.api.types.is_string_dtype(cells):
        text = cells.astype(str).str.strip()
        return (cells.notna() & (text != "") & (text.str.lower() != "nan")).to_numpy()
    return cells.notna().to_numpy()
