"""Requests and fleet for a run on a geo-referenced network, from the traces or the learned model.

The simulation clock of these runs is seconds since local midnight of the chosen date, so a
window 17:00-19:00 is ``begin_s = 61200``, ``end_s = 68400``.

**From the traces** (:func:`trace_requests`; the fleet is :mod:`rhcsumo.demand.fleet`):

- every trip (:func:`rhcsumo.demand.history.trips`) picked up in the window inside the
  network's area (the lon/lat box around its roads, with a taxi-usable edge within
  ``max_snap_m``) becomes a request at its trace pickup time, from the nearest edge to the
  nearest edge of its trace drop-off. A drop-off outside the area goes to the edge whose
  midpoint is nearest, at the network's boundary, and is flagged ``dropoff_outside``. A
  request whose two edges coincide is dropped (a SUMO ride needs two edges) and counted.
- a window outside the traces' trips (another year, say) is a :class:`TraceError` that names
  the range they cover; a window only partly inside them, and a window without any request,
  are logged as warnings.

**From the model** (:func:`model_requests`): per region j and slot h1 of the day type, Poisson
requests with mean ``r_hat_j(h1)`` times the share of the slot inside the window, at uniform
times; origin a uniform edge of region j, destination region drawn from row j of ``C_hat`` of
the request's t2 slot (restricted to regions with edges), then a uniform edge there.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.limits import MAX_REQUESTS
from rhcsumo.demand import history
from rhcsumo.demand.model import DemandModel
from rhcsumo.demand.synthetic import REQUEST_COLUMNS, warn_if_no_requests
from rhcsumo.errors import ConfigError, ModelError, TraceWindowError
from rhcsumo.network.geo import GeoNetwork

log = logging.getLogger(__name__)


def local_midnight(date: str) -> int:
    """Unix time of 00:00 local (America/Los_Angeles) on an ISO date."""
    return int(pd.Timestamp(date, tz=history.TIME_ZONE).timestamp())


def clock_text(seconds: float) -> str:
    """hh:mm of seconds since local midnight (24:00 and later for the next day)."""
    return f"{int(seconds // 3600):02d}:{int(seconds % 3600 // 60):02d}"


def _local(unix_s: float) -> str:
    stamp = pd.Timestamp(int(unix_s), unit="s", tz="UTC").tz_convert(history.TIME_ZONE)
    return stamp.strftime("%Y-%m-%d %H:%M")


def check_window_covered(trips: pd.DataFrame, date: str, begin_s: float, end_s: float) -> None:
    """Raise TraceError unless the traces' trips overlap the window of ``date`` (local clock
    ``begin_s`` to ``end_s``); warn when they cover only part of it."""
    times = trips["pickup_time"].to_numpy()
    if times.size == 0:
        raise TraceWindowError(
            "the traces hold no trip (a pickup followed by a drop-off), so trace demand has no "
            "request; check history.traces, or use demand.kind: model"
        )
    midnight = local_midnight(date)
    start, end = midnight + begin_s, midnight + end_s
    first, last = int(times.min()), int(times.max())
    window = f"demand.date {date}, {clock_text(begin_s)}-{clock_text(end_s)}"
    covers = f"the traces' trips run from {_local(first)} to {_local(last)} local time"
    if end <= first or start > last:
        raise TraceWindowError(
            f"{window} is outside the traces: {covers}; choose a date in that range, or "
            "demand.kind: model to draw requests from the learned model"
        )
    if start < first or end > last + 1:
        log.warning("%s is only partly inside the traces: %s", window, covers)


@dataclass
class TraceWindow:
    """Requests and fleet of a window, and what was counted on the way."""

    requests: pd.DataFrame
    counts: dict[str, int] = field(default_factory=dict)
    samples: dict[str, list[str]] = field(default_factory=dict)  # a count's first rows


def _request_frame(
    geo: GeoNetwork,
    times: np.ndarray,
    origin: np.ndarray,
    origin_pos: np.ndarray,
    destination: np.ndarray,
    destination_pos: np.ndarray,
    edge_region: np.ndarray,
    extra: dict[str, np.ndarray] | None = None,
) -> pd.DataFrame:
    order = np.argsort(times, kind="stable")
    net = geo.network
    ids = np.asarray(net.edge_ids)
    o, d = origin[order], destination[order]
    frame = pd.DataFrame(
        {
            "request_id": [f"r{i:06d}" for i in range(order.size)],
            "time_s": np.round(times[order].astype(float), 3),
            "origin_edge": ids[o] if o.size else np.array([], dtype=str),
            "destination_edge": ids[d] if d.size else np.array([], dtype=str),
            "origin_region": edge_region[o].astype(np.int64),
            "destination_region": edge_region[d].astype(np.int64),
            "origin_x": net.edge_mid_xy[o, 0],
            "origin_y": net.edge_mid_xy[o, 1],
            "origin_pos_m": origin_pos[order],
            "destination_pos_m": destination_pos[order],
        },
        columns=REQUEST_COLUMNS,
    )
    for name, values in (extra or {}).items():
        frame[name] = values[order]
    return frame


def place_points(geo: GeoNetwork, lonlat: np.ndarray, max_snap_m: float) -> tuple[np.ndarray, ...]:
    """Edge, position and inside-flag of lon/lat points, the one snapping rule of runs and of
    learning: inside is within the network's area and within ``max_snap_m`` of a taxi-usable
    edge; a point outside gets the edge whose midpoint is nearest (at the boundary)."""
    xy = geo.to_xy(lonlat)
    inside = geo.in_boundary(lonlat)
    edge = np.full(len(xy), -1, dtype=np.int64)
    pos = np.zeros(len(xy))
    if inside.any():
        snapped = geo.snap(xy[inside], max_snap_m)
        edge[inside], pos[inside] = snapped.edge, snapped.pos_m
    inside &= edge >= 0
    out = ~inside
    if out.any():
        edge[out] = geo.nearest_midpoint_edge(xy[out])
        pos[out] = geo.network.edge_length_m[edge[out]] / 2
    return edge, pos, inside


def trace_requests(
    trips: pd.DataFrame,
    geo: GeoNetwork,
    edge_region: np.ndarray,
    date: str,
    begin_s: float,
    end_s: float,
    max_snap_m: float,
) -> TraceWindow:
    """The window's trace trips as requests (see the module docstring)."""
    check_window_covered(trips, date, begin_s, end_s)
    midnight = local_midnight(date)
    t = trips["pickup_time"].to_numpy() - midnight
    window = trips[(t >= begin_s) & (t < end_s)]
    counts: dict[str, int] = {"trace_pickups_in_window": len(window)}
    pickup = np.column_stack([window["pickup_lon"], window["pickup_lat"]])
    origin, origin_pos, inside = place_points(geo, pickup, max_snap_m)
    window, origin, origin_pos = window[inside], origin[inside], origin_pos[inside]
    counts["pickups_outside_network"] = int((~inside).sum())
    dropoff = np.column_stack([window["dropoff_lon"], window["dropoff_lat"]])
    destination, destination_pos, dest_inside = place_points(geo, dropoff, max_snap_m)
    distinct = destination != origin
    counts["same_edge_dropped"] = int((~distinct).sum())
    counts["dropoffs_outside_network"] = int((~dest_inside & distinct).sum())
    keep = distinct
    frame = _request_frame(
        geo,
        (window["pickup_time"].to_numpy() - midnight)[keep],
        origin[keep],
        origin_pos[keep],
        destination[keep],
        destination_pos[keep],
        edge_region,
        extra={
            "trace_taxi": window["taxi"].astype(str).to_numpy()[keep],
            "dropoff_outside": ~dest_inside[keep],
            # the traced twin of each request, for the plant check (rhcsumo.output.plant)
            "trace_ride_s": (window["dropoff_time"] - window["pickup_time"]).to_numpy(float)[keep],
            "trace_path_km": window["path_km"].to_numpy(float)[keep]
            if "path_km" in window
            else np.full(int(keep.sum()), np.nan),
        },
    )
    counts["requests"] = len(frame)
    warn_if_no_requests(frame, begin_s, end_s, f"trace trips of {date}")
    return TraceWindow(frame, counts)


def model_requests(
    rng: np.random.Generator,
    model: DemandModel,
    geo: GeoNetwork,
    edge_region: np.ndarray,
    date: str,
    begin_s: float,
    end_s: float,
    scale: float = 1.0,
) -> TraceWindow:
    """Poisson requests of the window from the learned model (see the module docstring), at
    ``scale`` times its rates."""
    day_type = model.day_type(local_midnight(date) + 12 * 3600)
    rates = model.r_mean[day_type] * scale
    if np.isnan(rates).all():
        kind = ("weekday", "weekend")[day_type]
        raise ModelError(
            f"the demand model has no {kind} data for demand.date {date} (it was learned from "
            f"no complete {kind} day); choose another date, or learn the model from traces "
            f"with {kind}s"
        )
    n = model.n
    region_edges = [np.flatnonzero(edge_region == j) for j in range(n)]
    usable = np.array([edges.size > 0 for edges in region_edges])
    expected = sum(
        float(np.nan_to_num(rates[h])[usable].sum())
        * max(0.0, min(end_s, (h + 1) * model.slot_s) - max(begin_s, h * model.slot_s))
        / model.slot_s
        for h in range(rates.shape[0])
    )
    if expected > MAX_REQUESTS:
        raise ConfigError(
            f"demand.kind model: the model's rates give {expected:,.0f} requests expected in "
            f"the window, more than the limit of {MAX_REQUESTS:,}; shorten the window"
        )
    times_, origins = [], []
    for h in range(rates.shape[0]):
        lo, hi = max(begin_s, h * model.slot_s), min(end_s, (h + 1) * model.slot_s)
        if hi <= lo:
            continue
        mean = np.where(usable, np.nan_to_num(rates[h]), 0.0) * (hi - lo) / model.slot_s
        count = rng.poisson(mean)
        region = np.repeat(np.arange(n), count)
        times_.append(rng.uniform(lo, hi, size=region.size))
        origins.append(region)
    times = np.concatenate(times_) if times_ else np.zeros(0)
    origin_region = np.concatenate(origins).astype(np.int64) if origins else np.zeros(0, int)
    slot2 = (times // model.mobility_slot_s).astype(np.int64)
    origin = np.empty(origin_region.size, dtype=np.int64)
    destination = np.empty_like(origin)
    for i, (j, h2) in enumerate(zip(origin_region, slot2, strict=True)):
        row = model.C[day_type, h2, j] * usable
        row = row / row.sum() if row.sum() > 0 else usable / usable.sum()
        dest_region = rng.choice(n, p=row)
        origin[i] = rng.choice(region_edges[j])
        candidates = region_edges[dest_region]
        if candidates.size > 1:
            candidates = candidates[candidates != origin[i]]
        destination[i] = rng.choice(candidates)
    distinct = destination != origin
    lengths = geo.network.edge_length_m
    frame = _request_frame(
        geo,
        times[distinct],
        origin[distinct],
        lengths[origin[distinct]] / 2,
        destination[distinct],
        lengths[destination[distinct]] / 2,
        edge_region,
    )
    counts: dict[str, Any] = {"requests": len(frame), "same_edge_dropped": int((~distinct).sum())}
    warn_if_no_requests(frame, begin_s, end_s, f"the learned model on {date}")
    return TraceWindow(frame, counts)


def scale_requests(requests: pd.DataFrame, scale: float, rng: np.random.Generator) -> pd.DataFrame:
    """``scale`` times the requests: each becomes floor(scale) copies and one more with
    probability frac(scale), at its time and place (below 1: kept with probability ``scale``).
    The copies follow their original; the order by time is kept."""
    if scale == 1.0:
        return requests
    whole, part = divmod(float(scale), 1.0)
    copies = np.full(len(requests), int(whole)) + (rng.uniform(size=len(requests)) < part)
    return requests.loc[requests.index.repeat(copies)].reset_index(drop=True)
