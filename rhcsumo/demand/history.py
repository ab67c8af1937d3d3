"""Tables derived from taxi traces: events, trips, segments, local time and the idle distance.

All functions are pure over the ``records`` frame of :mod:`rhcsumo.demand.traces` (sorted by taxi
then
time; columns ``taxi``, ``time``, ``lat``, ``lon``, ``occupied``).

Conventions, stated once:

- **State between records.** A taxi keeps the state of a record until its next record
  (sample and hold), so the pair of records (i, i+1) is driven in the state of record i.
- **Events.** A pickup is a record with occupancy 1 whose previous record of the same taxi has 0;
  a drop-off is 1 -> 0. The event's time and position are those of the first record in the new
  state. A taxi's first record is never an event.
- **Distance.** Between two records, the paper's Manhattan distance of the coordinate
  differences, converted to km at San Francisco's latitude (:data:`SF_LATITUDE`)::

      d = |lat2 - lat1| * KM_PER_DEG_LAT + |lon2 - lon1| * KM_PER_DEG_LON

  with the WGS84 lengths of a degree at 37.7749 N: 110.99 km per degree of latitude and 88.10 km
  per degree of longitude (:func:`km_per_degree`).
- **Gaps.** A pair of records more than ``gap_s`` apart (default 600 s; the taxi may be off duty)
  is not counted as driving: neither its distance nor its time.
- **Local time.** America/Los_Angeles wall clock (PDT, UTC-7, for all of the 2008 data); days
  run from local midnight; Saturdays and Sundays are the weekend.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

TIME_ZONE = "America/Los_Angeles"
SF_LATITUDE = 37.7749
DEFAULT_GAP_S = 600.0
SECONDS_PER_DAY = 86_400


def km_per_degree(latitude_deg: float = SF_LATITUDE) -> tuple[float, float]:
    """Length in km of one degree of latitude and of longitude at a latitude (WGS84 series)."""
    phi = math.radians(latitude_deg)
    lat_m = 111_132.954 - 559.822 * math.cos(2 * phi) + 1.175 * math.cos(4 * phi)
    lon_m = 111_412.84 * math.cos(phi) - 93.5 * math.cos(3 * phi) + 0.118 * math.cos(5 * phi)
    return lat_m / 1000.0, lon_m / 1000.0


KM_PER_DEG_LAT, KM_PER_DEG_LON = km_per_degree()


def manhattan_km(dlat: np.ndarray, dlon: np.ndarray) -> np.ndarray:
    return np.abs(dlat) * KM_PER_DEG_LAT + np.abs(dlon) * KM_PER_DEG_LON


def straight_km(dlat: np.ndarray, dlon: np.ndarray) -> np.ndarray:
    """The straight line of coordinate differences in km (a GPS path is a sum of these)."""
    return np.hypot(np.asarray(dlat) * KM_PER_DEG_LAT, np.asarray(dlon) * KM_PER_DEG_LON)


# ----------------------------------------------------------------------------- local time


def local_seconds(unix_s: np.ndarray) -> np.ndarray:
    """Local wall-clock time as seconds since 1970-01-01 00:00 local (int64).

    The UTC offset is looked up once per UTC hour of the time range (offsets change on the hour):
    a few hundred lookups for a month of records.
    """
    unix_s = np.asarray(unix_s, dtype=np.int64)
    if unix_s.size == 0:
        return unix_s.copy()
    hour = unix_s // 3600
    first = int(hour.min())
    hours = np.arange(first, int(hour.max()) + 1, dtype=np.int64)
    stamps = pd.to_datetime(hours * 3600, unit="s", utc=True).tz_convert(TIME_ZONE)
    naive = stamps.tz_localize(None).to_numpy().astype("datetime64[s]").astype(np.int64)
    offset = naive - hours * 3600
    return unix_s + offset[hour - first]


def local_day(unix_s: np.ndarray) -> np.ndarray:
    """Local day number (days since 1970-01-01 local)."""
    return local_seconds(unix_s) // SECONDS_PER_DAY


def slot_of_day(unix_s: np.ndarray, slot_s: float) -> np.ndarray:
    """Index of the slot of length ``slot_s`` within the local day (0 from midnight)."""
    return (local_seconds(unix_s) % SECONDS_PER_DAY) // int(slot_s)


def is_weekend_day(day: np.ndarray) -> np.ndarray:
    """True for Saturdays and Sundays (day numbers from :func:`local_day`; day 0 was a Thursday)."""
    return (np.asarray(day) + 3) % 7 >= 5


def day_label(day: int) -> str:
    """The ISO date of a local day number."""
    return str(np.datetime64(int(day), "D"))


def day_number(date: Any) -> int:
    """The local day number (days since 1970-01-01) of an ISO date or a ``datetime.date``."""
    return int(np.datetime64(date, "D").astype(np.int64))


# ----------------------------------------------------------------------------- pairs of records


def _pairs(records: pd.DataFrame, gap_s: float, straight: bool = False) -> dict[str, np.ndarray]:
    """Per consecutive pair (i, i+1), i = 0..m-2: state, dt, km (and with ``straight`` the
    straight line, ``straight_km``) and whether it counts as driving.

    ``counted`` is False across two taxis and over gaps longer than ``gap_s``.
    """
    taxi = records["taxi"].cat.codes.to_numpy()
    time = records["time"].to_numpy()
    lat = records["lat"].to_numpy()
    lon = records["lon"].to_numpy()
    dt = np.diff(time)
    counted = (taxi[1:] == taxi[:-1]) & (dt <= gap_s)
    km = manhattan_km(np.diff(lat), np.diff(lon))
    state = records["occupied"].to_numpy()[:-1]
    out = {"state": state, "dt": dt, "km": km, "counted": counted}
    if straight:
        out["straight_km"] = straight_km(np.diff(lat), np.diff(lon))
    return out


def pair_values_per_record(
    records: pd.DataFrame, gap_s: float = DEFAULT_GAP_S, measures: tuple[str, ...] = ("km",)
) -> list[np.ndarray]:
    """From each record to the next of the same taxi (0 over gaps and at the end), one array per
    measure, from one pass over the pairs: ``km`` (Manhattan, the paper's), ``straight_km``
    (the straight line: summed, the GPS path) or ``dt`` (seconds)."""
    pairs = _pairs(records, gap_s, straight="straight_km" in measures)
    out = []
    for measure in measures:
        values = np.zeros(len(records))
        values[:-1] = np.where(pairs["counted"], pairs[measure], 0.0)
        out.append(values)
    return out


def pair_km_per_record(records: pd.DataFrame, gap_s: float = DEFAULT_GAP_S) -> np.ndarray:
    """Driven km (Manhattan) from each record to the next of the same taxi (0 over gaps and at
    the end)."""
    return pair_values_per_record(records, gap_s)[0]


# ----------------------------------------------------------------------------- events and trips


def events(records: pd.DataFrame) -> pd.DataFrame:
    """Pickups (0 -> 1) and drop-offs (1 -> 0): taxi, time, lat, lon, kind, record index."""
    taxi = records["taxi"].cat.codes.to_numpy()
    occupied = records["occupied"].to_numpy()
    change = np.flatnonzero((taxi[1:] == taxi[:-1]) & (occupied[1:] != occupied[:-1])) + 1
    kind = np.where(occupied[change] == 1, "pickup", "dropoff")
    out = records.iloc[change][["taxi", "time", "lat", "lon"]].reset_index(drop=True)
    out["kind"] = pd.Categorical(kind, categories=["pickup", "dropoff"])
    out["record"] = change
    return out


def trips(records: pd.DataFrame, gap_s: float = DEFAULT_GAP_S) -> pd.DataFrame:
    """Each pickup with the drop-off that follows it (same taxi), with duration and distance.

    ``distance_km`` sums the driven pairs from the pickup record to the drop-off record (gaps
    longer than ``gap_s`` excluded), in the paper's Manhattan distance; ``path_km`` the same
    pairs along the straight lines between the GPS samples (the traced path); ``max_gap_s`` is
    the longest time between two records of the trip, so trips spanning an outage can be told
    apart. A pickup with no drop-off before the taxi's last record is not a trip.
    """
    ev = events(records)
    taxi = ev["taxi"].cat.codes.to_numpy()
    is_pickup = (ev["kind"] == "pickup").to_numpy()
    # States alternate, so a pickup's drop-off is the next event when it is of the same taxi.
    p = np.flatnonzero(is_pickup[:-1] & (taxi[1:] == taxi[:-1]))
    q = p + 1
    km, path = (
        np.concatenate([[0.0], np.cumsum(values)])
        for values in pair_values_per_record(records, gap_s, ("km", "straight_km"))
    )
    time = records["time"].to_numpy()
    rp, rq = ev["record"].to_numpy()[p], ev["record"].to_numpy()[q]
    # gaps[i] = time[i+1] - time[i]; the trip's gaps are gaps[rp:rq] (rq > rp, and trips of a
    # taxi do not overlap, so the interleaved bounds are sorted as reduceat needs).
    gaps = np.append(np.diff(time), 0)
    bounds = np.column_stack([rp, rq]).reshape(-1)
    max_gap = np.maximum.reduceat(gaps, bounds)[::2] if rp.size else np.zeros(0, np.int64)
    return pd.DataFrame(
        {
            "taxi": ev["taxi"].to_numpy()[p],
            "pickup_time": ev["time"].to_numpy()[p],
            "pickup_lat": ev["lat"].to_numpy()[p],
            "pickup_lon": ev["lon"].to_numpy()[p],
            "dropoff_time": ev["time"].to_numpy()[q],
            "dropoff_lat": ev["lat"].to_numpy()[q],
            "dropoff_lon": ev["lon"].to_numpy()[q],
            "duration_s": ev["time"].to_numpy()[q] - ev["time"].to_numpy()[p],
            "distance_km": km[rq] - km[rp],
            "path_km": path[rq] - path[rp],
            "max_gap_s": max_gap,
        }
    )


def segments(records: pd.DataFrame, gap_s: float = DEFAULT_GAP_S) -> pd.DataFrame:
    """Maximal runs of one state per taxi, split where the state changes or at a gap.

    A segment ending in a state change runs until the first record of the next state (the pair
    between them is driven in this segment's state); one ending at a gap or at the taxi's last
    record ends at its own last record. So vacant segments' ``distance_km`` add up to the idle
    distance exactly.
    """
    taxi = records["taxi"].cat.codes.to_numpy()
    time = records["time"].to_numpy()
    occupied = records["occupied"].to_numpy()
    m = time.size
    if m == 0:
        return pd.DataFrame(
            columns=["taxi", "occupied", "start_time", "end_time", "records", "distance_km"]
        )
    same = taxi[1:] == taxi[:-1]
    changes = same & (occupied[1:] != occupied[:-1])
    breaks = ~same | changes | (np.diff(time) > gap_s)
    first = np.concatenate([[0], np.flatnonzero(breaks) + 1])
    last = np.concatenate([first[1:] - 1, [m - 1]])
    # A segment that ends in a state change (no gap) extends to the next record.
    ends_in_change = np.zeros(first.size, dtype=bool)
    ends_in_change[:-1] = changes[last[:-1]] & (np.diff(time)[last[:-1]] <= gap_s)
    end_record = np.where(ends_in_change, last + 1, last)
    km = np.concatenate([[0.0], np.cumsum(pair_km_per_record(records, gap_s))])
    return pd.DataFrame(
        {
            "taxi": records["taxi"].to_numpy()[first],
            "occupied": occupied[first].astype(bool),
            "start_time": time[first],
            "end_time": time[end_record],
            "records": last - first + 1,
            "distance_km": km[end_record] - km[first],
        }
    )


# ----------------------------------------------------------------------------- idle distance


def driving_by_hour(records: pd.DataFrame, gap_s: float = DEFAULT_GAP_S) -> pd.DataFrame:
    """Driven km and seconds per taxi, local day and hour, vacant and occupied.

    A pair of records is attributed to the local hour in which it starts. Columns: ``taxi``,
    ``day`` (local day number), ``date``, ``hour``, ``weekend``, ``vacant_km``, ``vacant_s``,
    ``occupied_km``, ``occupied_s`` (pairs over gaps excluded). Only (taxi, day, hour) cells with
    counted driving are listed.
    """
    columns = ["taxi", "day", "date", "hour", "weekend"]
    values = ["vacant_km", "vacant_s", "occupied_km", "occupied_s"]
    pairs = _pairs(records, gap_s)
    counted = pairs["counted"]
    if not counted.any():
        return pd.DataFrame(columns=columns + values)
    taxi = records["taxi"].cat.codes.to_numpy()[:-1]
    local = local_seconds(records["time"].to_numpy()[:-1])
    day = local // SECONDS_PER_DAY
    first_day = int(day[counted].min())
    days = int(day[counted].max()) - first_day + 1
    cell = (taxi.astype(np.int64) * days + (day - first_day)) * 24 + (
        local % SECONDS_PER_DAY
    ) // 3600
    cell = cell[counted]
    size = len(records["taxi"].cat.categories) * days * 24
    vacant = pairs["state"][counted] == 0
    km, dt = pairs["km"][counted], pairs["dt"][counted]
    sums = {
        "vacant_km": np.bincount(cell, np.where(vacant, km, 0.0), size),
        "vacant_s": np.bincount(cell, np.where(vacant, dt, 0), size),
        "occupied_km": np.bincount(cell, np.where(vacant, 0.0, km), size),
        "occupied_s": np.bincount(cell, np.where(vacant, 0, dt), size),
    }
    used = np.flatnonzero(np.bincount(cell, minlength=size))
    taxi_code, rest = np.divmod(used, days * 24)
    day_of, hour = np.divmod(rest, 24)
    day_of = day_of + first_day
    labels = {d: day_label(d) for d in np.unique(day_of)}
    out = pd.DataFrame(
        {
            "taxi": pd.Categorical.from_codes(taxi_code, categories=records["taxi"].cat.categories),
            "day": day_of,
            "date": [labels[d] for d in day_of],
            "hour": hour,
            "weekend": is_weekend_day(day_of),
        }
    )
    for name in values:
        data = sums[name][used]
        out[name] = data.astype(np.int64) if name.endswith("_s") else data
    return out


def idle_summary(by_hour: pd.DataFrame) -> dict[str, float]:
    """The historical ("no dispatch") idle distance in a few figures.

    - ``idle_km``: total vacant km; ``on_duty_taxi_hours``: hours of counted driving, any state;
    - ``idle_km_per_taxi_hour`` = idle_km / on_duty_taxi_hours;
    - ``idle_km_per_vacant_hour`` = idle_km / vacant hours (the mean vacant cruising speed);
    - ``vacant_share`` = vacant hours / on-duty hours.
    """
    vacant_h = by_hour["vacant_s"].sum() / 3600.0
    on_duty_h = vacant_h + by_hour["occupied_s"].sum() / 3600.0
    idle = float(by_hour["vacant_km"].sum())
    return {
        "idle_km": idle,
        "occupied_km": float(by_hour["occupied_km"].sum()),
        "on_duty_taxi_hours": float(on_duty_h),
        "vacant_taxi_hours": float(vacant_h),
        "idle_km_per_taxi_hour": idle / on_duty_h if on_duty_h else float("nan"),
        "idle_km_per_vacant_hour": idle / vacant_h if vacant_h else float("nan"),
        "vacant_share": float(vacant_h / on_duty_h) if on_duty_h else float("nan"),
    }
