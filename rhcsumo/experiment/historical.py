"""The paper's "historical" (no dispatch) reference for a run's window, from the traces alone.

What the cabs really did in the window of a simulated run, measured so that it can stand in a
run's comparison table. No SUMO is involved. The clock is the runs' clock: seconds since local
midnight of ``date`` (:func:`rhcsumo.demand.replay.local_midnight`). Distances and time follow
:mod:`rhcsumo.demand.history` (sample and hold, the Manhattan km of a pair of records, the gap
rule).

- **Fleet.** The cabs in service in the network's area at some time of the window, as a
  trace-following run has them (:mod:`rhcsumo.demand.fleet`: a presence interval of records
  inside the network's lon/lat box, less than ``gap_s`` apart, that overlaps the window).
- **Distance.** Over the pairs of records (i, i+1) of fleet taxis whose start time lies in
  [window start, window end): the pair's km in the state of record i, pairs longer than ``gap_s``
  not counted. ``idle_km`` (vacant) and ``occupied_km`` count only pairs that start inside the
  network's lon/lat box (``geo.in_boundary`` of record i; not snapped to a road, which would
  cost a road lookup per record), because a simulated taxi cannot leave the network;
  ``idle_km_unrestricted`` and ``occupied_km_unrestricted`` count every pair. A trace cannot
  tell cruising from driving to a pickup, so ``idle_km`` is all vacant driving, as a run's
  ``idle_km`` (vacant plus to-pickup) is. A taxi that goes off duty (a gap) simply stops adding
  distance; in a run it stays in the fleet.
- **Slots.** Slot k starts at ``begin_s + k * period_s`` (k = 0 .. ceil((end_s - begin_s) /
  period_s) - 1), as in a run. ``vacant`` counts, per region, the fleet taxis whose last record
  at or before the slot's start is vacant, at most ``gap_s`` old, in the network's area (as a
  simulated taxi can only be) and in a region
  (``lonlat_partition.region_of(lon/lat, clip=False)``; -1 is not counted; a run clips a grid's
  rim inwards, a trace point is not clipped). ``requests`` counts the trace pickups of the slot
  (below) by the region of their pickup point. The table, and the slot's
  ``supply_demand_mismatch``, come from :func:`rhcsumo.output.metrics.slot_table`, as a run's do.
- **Requests.** The pickups of ``trips`` (:func:`rhcsumo.demand.history.trips`, the set
  :func:`rhcsumo.demand.replay.trace_requests` starts from) in [begin_s, end_s) in the network's
  area as a run has it (inside the lon/lat box and within ``max_snap_m`` of a taxi-usable edge:
  a pickup in a park or on the water is no request) and in a region. A run's requests differ in
  two ways, so ``requests_total`` is close to a trace run's but not equal: (1) a run drops a
  request whose pickup and drop-off snap to the same edge (a SUMO ride needs two edges; 24 of
  about 1,500 on 2008-05-20 17:00-19:00); (2) a run takes the region of the snapped edge's
  midpoint, here the region of the pickup point, so a pickup near a region border may count in
  the neighbouring region.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.demand import history
from rhcsumo.demand.fleet import trace_fleet
from rhcsumo.demand.replay import local_midnight
from rhcsumo.network.regions import Partition
from rhcsumo.output.metrics import mismatch_summary, slot_table

# Slot counts like ``ceil(7200 / 600)`` must not gain a slot from rounding.
_EPS = 1e-9


@dataclass
class HistoricalWindow:
    """The traces' own figures for a window.

    ``slots``: one row per (slot, region) with ``slot``, ``start_s``, ``region``, ``vacant``,
    ``requests``, ``mismatch`` (a run's ``slots.parquet`` layout). ``summary``: the run-summary
    keys that make sense without SUMO (``taxis``, ``requests_total``, ``idle_km``,
    ``occupied_km``, ``idle_km_per_taxi``, ``mismatch_mean``, ``mismatch_slots``), the
    unrestricted distances, ``demand_source: "trace"`` and ``kind: "historical"``.
    ``idle_by_hour``: ``hour`` (local), ``idle_km``, ``idle_km_unrestricted`` for each hour the
    window touches. ``fleet``: :func:`trace_fleet`'s table. ``counts``: the fleet's counts and how
    many trace pickups were left out and why.
    """

    slots: pd.DataFrame
    summary: dict[str, Any]
    idle_by_hour: pd.DataFrame
    fleet: pd.DataFrame
    counts: dict[str, int] = field(default_factory=dict)


def slot_starts(begin_s: float, end_s: float, period_s: float) -> np.ndarray:
    """Starts of the dispatch slots of a window: ``begin_s + k * period_s`` while < ``end_s``."""
    count = max(math.ceil((end_s - begin_s) / period_s - _EPS), 0)
    return begin_s + period_s * np.arange(count, dtype=float)


def _window_records(records: pd.DataFrame, lo: float, hi: float) -> pd.DataFrame:
    """The records with lo <= time <= hi. Each taxi's kept records stay consecutive (a time
    range of a frame sorted by taxi, then time), so pairs and events inside the range are
    those of the full frame."""
    time = records["time"].to_numpy()
    return records[(time >= lo) & (time <= hi)].reset_index(drop=True)


def _vacant_per_slot(
    window: pd.DataFrame,
    fleet_codes: np.ndarray,
    slot_times: np.ndarray,
    partition: Partition,
    gap_s: float,
    present: np.ndarray,
    occupied: int = 0,
) -> np.ndarray:
    """(times, regions) counts of fleet taxis vacant (``occupied`` 1: occupied), in the
    network's area (``present``, per record) and in a region at each time (unix)."""
    k, n = slot_times.size, partition.n
    vacant = np.zeros((k, n), dtype=np.int64)
    if len(window) == 0 or fleet_codes.size == 0 or k == 0:
        return vacant
    codes = window["taxi"].cat.codes.to_numpy().astype(np.int64)
    time = window["time"].to_numpy().astype(np.int64)
    t0 = int(time.min())
    span = int(time.max()) - t0 + 2
    key = codes * span + (time - t0)  # sorted, as the frame is sorted by taxi then time
    # records have whole seconds: at or before t is at or before floor(t)
    query_t = np.floor(slot_times).astype(np.int64)
    code_q = np.repeat(fleet_codes.astype(np.int64), k)
    slot_q = np.tile(np.arange(k), fleet_codes.size)
    t_q = np.clip(query_t[slot_q] - t0, -1, span - 1)
    idx = np.searchsorted(key, code_q * span + t_q, side="right") - 1
    ok = idx >= 0
    idx = np.where(ok, idx, 0)
    ok &= codes[idx] == code_q
    ok &= slot_times[slot_q] - time[idx] <= gap_s
    ok &= window["occupied"].to_numpy()[idx] == occupied
    ok &= present[idx]
    lonlat = np.column_stack([window["lon"].to_numpy()[idx], window["lat"].to_numpy()[idx]])
    region = partition.region_of(lonlat, clip=False) if idx.size else np.zeros(0, np.int64)
    ok &= region >= 0
    np.add.at(vacant, (slot_q[ok], region[ok]), 1)
    return vacant


def historical_window(
    records: pd.DataFrame,
    trips: pd.DataFrame,
    geo: Any,
    lonlat_partition: Partition,
    date: str,
    begin_s: float,
    end_s: float,
    period_s: float,
    gap_s: float = history.DEFAULT_GAP_S,
    max_snap_m: float = 150.0,
    matching_period_s: float | None = None,
    forecast: Any = None,
) -> HistoricalWindow:
    """The historical reference of the window [begin_s, end_s) of ``date`` (module docstring).

    ``records`` is the traces' records frame (sorted by taxi, then time), ``trips`` its
    :func:`rhcsumo.demand.history.trips` (with the same ``gap_s``), ``geo`` a
    :class:`rhcsumo.network.geo.GeoNetwork` (or anything with its ``in_boundary``, ``to_xy``,
    ``snap``, ``nearest_midpoint_edge`` and ``network.edge_length_m``, which :func:`trace_fleet`
    uses) and ``lonlat_partition`` the run's regions in lon/lat. With ``matching_period_s``
    the vacant taxis are also averaged over the slot's matching ticks (``mean_supply``); with
    ``forecast`` each slot gets the r^1 an RHC would plan on at its first matching tick, with
    n_o the fleet's occupied taxis in the area then (``predicted``).
    """
    if not end_s > begin_s:
        raise ValueError(f"the window must end after it begins (got {begin_s} .. {end_s})")
    if not period_s > 0:
        raise ValueError(f"period_s must be > 0 (got {period_s})")
    midnight = local_midnight(date)
    start, end = midnight + begin_s, midnight + end_s
    # Every record the window's figures can touch: the last one at or before the start (at most
    # gap_s old) to the end of the last counted pair (at most gap_s after the end).
    window = _window_records(records, start - gap_s, end + gap_s)
    fleet = trace_fleet(window, geo, date, begin_s, end_s, gap_s, max_snap_m)
    fleet_codes = np.unique(fleet.intervals["cab"].to_numpy(dtype=np.int64))
    n_taxis = int(fleet_codes.size)

    # ------------------------------------------------------------ distance
    codes = window["taxi"].cat.codes.to_numpy()
    time = window["time"].to_numpy()
    # Manhattan km, the traced path (straight lines between the GPS samples) and the seconds
    # of each pair, in one pass
    km, path_km, pair_s = (
        history.pair_values_per_record(window, gap_s, ("km", "straight_km", "dt"))
        if len(window)
        else (np.zeros(0),) * 3
    )
    chosen = np.isin(codes, fleet_codes) & (time >= start) & (time < end)
    lonlat = np.column_stack([window["lon"].to_numpy(), window["lat"].to_numpy()])[chosen]
    inside = geo.in_boundary(lonlat) if lonlat.size else np.zeros(0, dtype=bool)
    km, path_km, pair_s = km[chosen], path_km[chosen], pair_s[chosen]
    vacant_pair = window["occupied"].to_numpy()[chosen] == 0
    idle_km = float(km[vacant_pair & inside].sum())
    occupied_km = float(km[~vacant_pair & inside].sum())

    local = history.local_seconds(np.array([start, end - 1], dtype=np.int64))
    hours = np.arange(local[0] // 3600, local[1] // 3600 + 1) % 24
    pair_hour = (history.local_seconds(time[chosen]) % history.SECONDS_PER_DAY) // 3600
    idle_by_hour = pd.DataFrame(
        {
            "hour": hours.astype(np.int64),
            "idle_km": np.bincount(pair_hour, np.where(vacant_pair & inside, km, 0.0), 24)[hours],
            "idle_km_unrestricted": np.bincount(pair_hour, np.where(vacant_pair, km, 0.0), 24)[
                hours
            ],
        }
    )

    # ------------------------------------------------------------ requests
    pickup_s = trips["pickup_time"].to_numpy() - midnight
    in_window = (pickup_s >= begin_s) & (pickup_s < end_s)
    pickups = trips[in_window]
    pickup_lonlat = np.column_stack([pickups["pickup_lon"], pickups["pickup_lat"]])
    in_box = geo.in_boundary(pickup_lonlat) if len(pickups) else np.zeros(0, dtype=bool)
    in_area = in_box.copy()
    if in_box.any():
        in_area[in_box] = geo.snap(geo.to_xy(pickup_lonlat[in_box]), max_snap_m).edge >= 0
    region = (
        lonlat_partition.region_of(pickup_lonlat, clip=False)
        if len(pickups)
        else np.zeros(0, dtype=np.int64)
    )
    is_request = in_area & (region >= 0)
    request_times = pickup_s[in_window][is_request].astype(float)
    request_regions = region[is_request]

    # ------------------------------------------------------------ slots
    starts = slot_starts(begin_s, end_s, period_s)
    every = np.column_stack([window["lon"].to_numpy(), window["lat"].to_numpy()])
    present = geo.near_network(every, max_snap_m) if len(window) else np.zeros(0, dtype=bool)
    vacant = _vacant_per_slot(
        window, fleet_codes, midnight + starts, lonlat_partition, gap_s, present
    )
    supply: dict[str, np.ndarray] = {"plan": vacant}  # no plan: what the dispatcher would see
    predicted = None
    if matching_period_s:
        ticks = np.arange(begin_s + matching_period_s, end_s - 1e-6, matching_period_s)
        tick_vacant = _vacant_per_slot(
            window, fleet_codes, midnight + ticks, lonlat_partition, gap_s, present
        )
        tick_slot = np.floor((ticks - begin_s) / period_s + 1e-9).astype(np.int64)
        mean = np.full(vacant.shape, np.nan)
        for k in range(len(starts)):
            if (tick_slot == k).any():
                mean[k] = tick_vacant[tick_slot == k].mean(axis=0)
        supply["mean"] = mean
    if forecast is not None:
        from rhcsumo.control.rhc.bookkeeping import ForecastDemand

        busy = _vacant_per_slot(
            window, fleet_codes, midnight + starts, lonlat_partition, gap_s, present, occupied=1
        ).sum(axis=1)
        demand = ForecastDemand(forecast, period_s)
        plan_s = starts + (matching_period_s or 0.0)
        predicted = np.array(
            [demand.steps(t, int(n_o), 1)[0] for t, n_o in zip(plan_s, busy, strict=True)]
        ).reshape(len(starts), -1)
    slots = slot_table(
        starts, vacant, request_times, request_regions, period_s, supply=supply, predicted=predicted
    )

    counts = {
        **fleet.counts,
        "trace_pickups_in_window": int(in_window.sum()),
        "pickups_outside_box": int((~in_box).sum()),
        "pickups_off_road": int((in_box & ~in_area).sum()),
        "pickups_outside_regions": int((in_area & (region < 0)).sum()),
        "requests": int(is_request.sum()),
    }
    summary: dict[str, Any] = {
        "kind": "historical",
        "demand_source": "trace",
        "taxis": n_taxis,
        "requests_total": int(is_request.sum()),
        "idle_km": idle_km,
        "occupied_km": occupied_km,
        "idle_km_per_taxi": idle_km / n_taxis if n_taxis else float("nan"),
        "idle_km_unrestricted": float(km[vacant_pair].sum()),
        "occupied_km_unrestricted": float(km[~vacant_pair].sum()),
        **_per_vacant_hour(km, path_km, pair_s, vacant_pair & inside),
        **mismatch_summary(slots),
    }
    return HistoricalWindow(slots, summary, idle_by_hour, fleet.taxis, counts)


def _per_vacant_hour(km, path_km, pair_s, vacant) -> dict[str, float]:
    """Vacant driving per vacant taxi-hour: along the GPS samples (what a run's odometer is
    held against) and in the paper's Manhattan distance; parked time counts as vacant time."""
    hours = float(pair_s[vacant].sum()) / 3600
    return {
        "vacant_taxi_hours": hours,
        "vacant_path_km": float(path_km[vacant].sum()),
        "vacant_km_per_vacant_hour": float(path_km[vacant].sum()) / hours if hours else np.nan,
        "vacant_km_per_vacant_hour_manhattan": float(km[vacant].sum()) / hours if hours else np.nan,
    }
