"""What the trace replay takes from one day of the traces (pure over the ``records`` frame of
:mod:`rhcsumo.demand.traces`; conventions of :mod:`rhcsumo.demand.history`).

- **Shifts.** Each presence interval of a cab (records less than ``gap_s`` apart) that overlaps
  the window is a shift of that cab's replay taxi: it enters at ``from_s`` where and in the
  state the traces have it then (sample and hold); a taxi entering occupied stays so until the
  traces' next drop-off (``busy_until_s``, at ``busy_lon/lat``), and leaves service at ``to_s``.
- **Requests.** The traces' trips picked up in the window inside the regions, each with its
  traced drop-off and duration; a trip that spans an outage (``max_gap_s > gap_s``) is not one,
  nor the trip a taxi enters on. Pickups outside every region are counted, not replayed.
- **The traces' own record** (the paper's "no dispatch"): their vacant taxis and busy taxis at
  every plan tick, and their vacant driving per pair of records, in degrees and km.

Times are seconds since the day's local midnight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rhcsumo.demand import history
from rhcsumo.demand.fleet import presence_intervals
from rhcsumo.demand.replay import local_midnight

# the longest trip the replay waits for after the window's end
_TRIP_MARGIN_S = 4 * 3600


@dataclass(frozen=True)
class ReplayDay:
    """One day's window of the traces, as the replay uses it."""

    date: str
    begin_s: float
    end_s: float
    cabs: list[str]  # the replay taxi i is the traces' cab cabs[i]
    shifts: pd.DataFrame  # taxi, from_s, to_s, lon, lat, occupied, busy_until_s, busy_lon/lat
    requests: pd.DataFrame  # request_id, time_s, lon, lat, region, dest_*, duration_s
    vacant_pairs: pd.DataFrame  # time_s, deg, km, inside: the traces' vacant driving in the window
    counts: dict[str, int] = field(default_factory=dict)


def _day_records(records: pd.DataFrame, lo: float, hi: float) -> pd.DataFrame:
    time = records["time"].to_numpy()
    return records[(time >= lo) & (time <= hi)].reset_index(drop=True)


def replay_day(
    records: pd.DataFrame,
    date: str,
    begin_s: float,
    end_s: float,
    region_of,
    gap_s: float = history.DEFAULT_GAP_S,
) -> ReplayDay:
    """The day's shifts, requests and vacant driving for the window (see the module doc);
    ``region_of`` maps (m, 2) lon/lat to regions (-1 outside)."""
    midnight = local_midnight(date)
    t0, t1 = midnight + begin_s, midnight + end_s
    # the records that hold a state at t0 (up to gap_s before), to the drop-offs of the trips
    # picked up before the window's end
    day = _day_records(records, t0 - gap_s, t1 + _TRIP_MARGIN_S)
    day["taxi"] = day["taxi"].cat.remove_unused_categories()
    cabs = [str(c) for c in day["taxi"].cat.categories]
    code = day["taxi"].cat.codes.to_numpy()
    time = day["time"].to_numpy()
    lon, lat = day["lon"].to_numpy(), day["lat"].to_numpy()
    occupied = day["occupied"].to_numpy().astype(bool)
    rows = []
    starts = np.searchsorted(code, np.arange(len(cabs)), side="left")
    stops = np.searchsorted(code, np.arange(len(cabs)), side="right")
    for cab, (a, b) in enumerate(zip(starts, stops, strict=True)):
        ts = time[a:b]
        for first, last in presence_intervals(ts, np.ones(b - a, dtype=bool), gap_s):
            if ts[last] < t0 or ts[first] >= t1:
                continue
            enter = max(int(np.searchsorted(ts, t0, side="right")) - 1, first)
            i = a + enter
            busy_until, busy_lon, busy_lat = np.nan, np.nan, np.nan
            if occupied[i]:
                later = np.flatnonzero(~occupied[i : a + last + 1])
                j = i + int(later[0]) if later.size else a + last
                busy_until, busy_lon, busy_lat = time[j] - midnight, lon[j], lat[j]
            rows.append(
                (
                    cab,
                    max(ts[enter], t0) - midnight,
                    ts[last] - midnight,
                    lon[i],
                    lat[i],
                    bool(occupied[i]),
                    busy_until,
                    busy_lon,
                    busy_lat,
                    ts[enter] - midnight,
                )
            )
    shifts = pd.DataFrame(
        rows,
        columns=[
            "taxi",
            "from_s",
            "to_s",
            "lon",
            "lat",
            "occupied",
            "busy_until_s",
            "busy_lon",
            "busy_lat",
            "record_s",
        ],
    )
    trips = history.trips(day, gap_s)
    pick = trips["pickup_time"].to_numpy()
    keep = (pick >= t0) & (pick < t1) & (trips["max_gap_s"].to_numpy() <= gap_s)
    trips = trips[keep].reset_index(drop=True)
    # the trip a taxi enters on is its entry state, not a request
    entered = shifts[shifts["occupied"]]
    entry_keys = {
        (cabs[t], midnight + s) for t, s in zip(entered["taxi"], entered["record_s"], strict=True)
    }
    own = np.array(
        [
            (str(c), int(p)) in entry_keys
            for c, p in zip(trips["taxi"], trips["pickup_time"], strict=True)
        ],
        dtype=bool,
    )
    trips = trips[~own].reset_index(drop=True)
    origin = np.column_stack([trips["pickup_lon"], trips["pickup_lat"]])
    dest = np.column_stack([trips["dropoff_lon"], trips["dropoff_lat"]])
    region = region_of(origin) if len(trips) else np.zeros(0, np.int64)
    inside = region >= 0
    requests = pd.DataFrame(
        {
            "time_s": (trips["pickup_time"].to_numpy() - midnight).astype(float),
            "lon": origin[:, 0],
            "lat": origin[:, 1],
            "region": region,
            "dest_lon": dest[:, 0],
            "dest_lat": dest[:, 1],
            "dest_region": region_of(dest) if len(trips) else np.zeros(0, np.int64),
            "duration_s": trips["duration_s"].to_numpy().astype(float),
        }
    )[inside]
    requests = requests.sort_values("time_s", kind="stable").reset_index(drop=True)
    requests.insert(0, "request_id", np.arange(len(requests)))
    pairs = history._pairs(day, gap_s)
    start = time[:-1]
    vacant = pairs["counted"] & (pairs["state"] == 0) & (start >= t0) & (start < t1)
    ends = np.column_stack([lon, lat])
    in_regions = region_of(ends) >= 0 if len(ends) else np.zeros(0, dtype=bool)
    vacant_pairs = pd.DataFrame(
        {
            "time_s": (start[vacant] - midnight).astype(float),
            "deg": (np.abs(np.diff(lat)) + np.abs(np.diff(lon)))[vacant],
            "km": pairs["km"][vacant],
            # both records inside the regions: driving in the city
            "inside": (in_regions[:-1] & in_regions[1:])[vacant],
        }
    )
    counts = {
        "cabs": len(cabs),
        "shifts": len(shifts),
        "requests": len(requests),
        "requests_outside_regions": int((~inside).sum()),
        "trips_entered_on": int(own.sum()),
    }
    return ReplayDay(date, begin_s, end_s, cabs, shifts, requests, vacant_pairs, counts)


def trace_states(
    records: pd.DataFrame, date: str, ticks_s: np.ndarray, gap_s: float = history.DEFAULT_GAP_S
) -> tuple[list[np.ndarray], np.ndarray]:
    """The traces' fleet at each tick (seconds since midnight): the lon/lat of the vacant cabs
    (a list of (m, 2) arrays) and the number of occupied cabs; a cab holds a record's state
    until its next record when that comes within ``gap_s`` (its shift goes on)."""
    midnight = local_midnight(date)
    ticks = midnight + np.asarray(ticks_s, dtype=float)
    day = _day_records(records, ticks.min() - gap_s, ticks.max())
    code = day["taxi"].cat.codes.to_numpy()
    time = day["time"].to_numpy()
    xy = day[["lon", "lat"]].to_numpy()
    occupied = day["occupied"].to_numpy().astype(bool)
    vacant: list[list[int]] = [[] for _ in ticks]
    busy = np.zeros(len(ticks), dtype=np.int64)
    bounds = np.flatnonzero(np.diff(code)) + 1
    for a, b in zip(np.r_[0, bounds], np.r_[bounds, len(code)], strict=True):
        idx = np.searchsorted(time[a:b], ticks, side="right") - 1
        ok = idx >= 0
        rec = a + np.where(ok, idx, 0)
        # held until the next record, if that comes within gap_s: a cab's last record before
        # an outage ends its shift, as the replay's shifts end
        nxt = np.minimum(rec + 1, b - 1)
        follows = (nxt > rec) & (time[nxt] - time[rec] <= gap_s)
        ok &= (ticks - time[rec] <= gap_s) & (follows | (ticks == time[rec]))
        for k in np.flatnonzero(ok & ~occupied[rec]):
            vacant[k].append(int(rec[k]))
        busy += ok & occupied[rec]
    return [xy[np.asarray(v, dtype=np.int64)].reshape(-1, 2) for v in vacant], busy
