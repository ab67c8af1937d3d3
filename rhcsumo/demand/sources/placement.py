"""A source's requests on the road network: the window of a run, and each end of a trip on a
taxi-usable edge (pure but for the seeded draws).

- **The window.** A request appears at its ``time_s`` (its ``earliest_pickup_s`` when that is
  later) on the run's clock, seconds since local midnight of ``date``; requests before
  ``begin_s`` or from ``end_s`` on are counted (``before_window``, ``after_window``).
- **Coordinates** snap by the one rule of trace demand
  (:func:`rhcsumo.demand.replay.place_points`): a pickup outside the network's area, or
  farther than ``max_snap_m`` from a taxi-usable edge, is not used (``pickups_outside_network``);
  such a drop-off goes to the nearest edge at the boundary and is flagged
  ``dropoff_outside``, unless it is more than 300 km from the network's area, which is a wrong
  coordinate (``destination_far_from_network``, not used).
- **Zones.** A zone id becomes a point drawn on the zone's taxi-usable edges (those whose
  midpoint is inside it), an edge with probability proportional to its length and a uniform
  position along it. A drawn destination on the origin's edge is drawn again from the zone's
  other edges. A zone without a taxi-usable edge gives no request
  (``origin_zone_without_edges``, ``destination_zone_without_edges``).
- **Edges** (a SUMO route file) are used as they are, at their given position (a negative one
  from the edge's end, as in SUMO; clipped to the edge) or the middle; an edge that is not a
  taxi-usable edge of the network gives no request (``origin_edge_not_in_network``,
  ``destination_edge_not_in_network``). On a network without a geo-projection only edges can
  be placed (a lon/lat end is ``lonlat_without_projection``).
- A request whose two ends are on one edge is dropped (``same_edge_dropped``): a SUMO ride
  needs two edges.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.limits import MAX_REQUESTS
from rhcsumo.demand.history import day_label, day_number, km_per_degree
from rhcsumo.demand.replay import TraceWindow, _request_frame, place_points
from rhcsumo.demand.sources.schema import SAMPLES_PER_REASON, DemandRecords
from rhcsumo.demand.synthetic import warn_if_no_requests
from rhcsumo.errors import DemandSourceError
from rhcsumo.network.geo import GeoNetwork, PlainNetwork

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ZoneEdges:
    """The taxi-usable edges of each zone (by midpoint)."""

    names: tuple[str, ...]
    edges: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, geo: GeoNetwork, partition) -> ZoneEdges:
        zone = geo.edge_regions(partition)
        names = tuple(partition.names)
        return cls(names, tuple(np.flatnonzero(zone == z) for z in range(len(names))))

    def index(self, ids: np.ndarray) -> np.ndarray:
        """Zone index of each id (-1 for an unknown one)."""
        return pd.Index(self.names).get_indexer(np.asarray(ids, dtype=object).astype(str))

    def draw(
        self,
        rng: np.random.Generator,
        zone: np.ndarray,
        lengths: np.ndarray,
        avoid: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """An edge (length-weighted) and a uniform position on it in each zone (-1 where the
        zone has no edge); with ``avoid``, never that edge where the zone has another."""
        edge = np.full(zone.size, -1, dtype=np.int64)
        order = np.argsort(zone, kind="stable")  # each zone's rows, in row order
        bounds = np.searchsorted(zone[order], np.arange(len(self.names) + 1))
        for z in np.unique(zone[zone >= 0]):
            rows = order[bounds[z] : bounds[z + 1]]
            candidates = self.edges[z]
            if candidates.size == 0:
                continue
            weights = lengths[candidates] / lengths[candidates].sum()
            edge[rows] = candidates[rng.choice(candidates.size, size=rows.size, p=weights)]
            if avoid is not None and candidates.size > 1:
                for i in rows[edge[rows] == avoid[rows]]:
                    others = candidates[candidates != avoid[i]]
                    edge[i] = rng.choice(others, p=lengths[others] / lengths[others].sum())
        pos = np.where(edge >= 0, rng.uniform(size=zone.size) * lengths[np.maximum(edge, 0)], 0.0)
        return edge, pos


def appearance_s(requests: pd.DataFrame, date: str) -> np.ndarray:
    """When each request appears on the run's clock of ``date``: its time, or its earliest
    pickup when later."""
    base = _base(requests, date)
    time = requests["time_s"].to_numpy()
    earliest = requests["earliest_pickup_s"].to_numpy()
    return base + np.where(np.isnan(earliest), time, np.fmax(time, earliest))


# A drop-off this far from the network's lon/lat box is taken for a wrong coordinate (a sign
# lost, another city): the cabspotting area reaches 140 km from sf-north.
FAR_KM = 300.0


def _km_from_box(lon: np.ndarray, lat: np.ndarray, box: tuple[float, ...]) -> np.ndarray:
    """Approximate distance in km of each lon/lat from a lon/lat box (0 inside)."""
    lon_min, lat_min, lon_max, lat_max = box
    with np.errstate(invalid="ignore"):
        dx = np.fmax(np.fmax(lon_min - lon, lon - lon_max), 0.0)
        dy = np.fmax(np.fmax(lat_min - lat, lat - lat_max), 0.0)
    km_lat, km_lon = km_per_degree((lat_min + lat_max) / 2)
    return np.hypot(dx * km_lon, dy * km_lat)


def window_days(date: str, begin_s: float, end_s: float) -> tuple[int, int]:
    """The first and last local day numbers that a run's window on ``date`` touches."""
    first = day_number(date) + int(begin_s // 86_400)
    return first, day_number(date) + int(max(end_s - 1, 0) // 86_400)


def _base(requests: pd.DataFrame, date: str) -> np.ndarray:
    """The run's clock at the local midnight of each request's day."""
    return (requests["day"].to_numpy() - day_number(date)) * 86_400.0


def _end(
    requests: pd.DataFrame,
    prefix: str,
    geo: GeoNetwork,
    zones: ZoneEdges | None,
    max_snap_m: float,
    rng: np.random.Generator,
    avoid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Edge, position and inside-flag of one end of each request, and what failed by why."""
    net = geo.network
    size = len(requests)
    edge = np.full(size, -1, dtype=np.int64)
    pos = np.zeros(size)
    inside = np.ones(size, dtype=bool)
    failed: dict[str, np.ndarray] = {}
    lon = requests[f"{prefix}_lon"].to_numpy()
    lat = requests[f"{prefix}_lat"].to_numpy()
    by_xy = np.isfinite(lon) & np.isfinite(lat)
    if by_xy.any() and not geo.projected:  # a network without lon/lat: edges only
        failed["lonlat_without_projection"] = by_xy.copy()
    elif by_xy.any():
        e, p, ok = place_points(geo, np.column_stack([lon[by_xy], lat[by_xy]]), max_snap_m)
        edge[by_xy], pos[by_xy], inside[by_xy] = e, p, ok
        if prefix == "destination":  # a drop-off far away is a wrong one, not a long trip
            far = by_xy & (_km_from_box(lon, lat, geo.lonlat_bbox) > FAR_KM)
            edge[far] = -1
            failed["far_from_network"] = far
    zone_ids = requests[f"{prefix}_zone"].to_numpy()
    by_zone = ~by_xy & pd.notna(zone_ids)
    if by_zone.any():
        if zones is None:
            raise ValueError("zone ids need the zones' edges")
        zone = zones.index(zone_ids[by_zone])
        e, p = zones.draw(rng, zone, net.edge_length_m, None if avoid is None else avoid[by_zone])
        edge[by_zone], pos[by_zone] = e, p
        failed["zone_without_edges"] = by_zone & (edge < 0)
    edge_ids = requests[f"{prefix}_edge"].to_numpy()
    by_edge = ~by_xy & ~by_zone & pd.notna(edge_ids)
    if by_edge.any():
        e = pd.Index(net.edge_ids).get_indexer(edge_ids[by_edge].astype(str))
        length = net.edge_length_m[np.maximum(e, 0)]
        given = requests[f"{prefix}_pos_m"].to_numpy()[by_edge]
        given = np.where(given < 0, length + given, given)  # SUMO: negative from the end
        p = np.where(np.isnan(given), length / 2, np.clip(np.nan_to_num(given), 0.0, length))
        edge[by_edge], pos[by_edge] = e, p
        failed["edge_not_in_network"] = by_edge & (edge < 0)
    failed["no_location"] = ~by_xy & ~by_zone & ~by_edge
    return edge, pos, inside, failed


def place_requests(
    records: DemandRecords,
    geo: GeoNetwork,
    edge_region: np.ndarray,
    zones: ZoneEdges | None,
    date: str,
    begin_s: float,
    end_s: float,
    max_snap_m: float,
    rng: np.random.Generator,
) -> TraceWindow:
    """The requests of a run's window on the network (see the module docstring)."""
    requests = records.requests
    appear = appearance_s(requests, date)
    counts: dict[str, int] = {
        "source_rows": records.report.rows,
        "source_rows_not_used": records.report.rejected,
    }
    samples: dict[str, list[str]] = {}
    rows_of = requests["source_row"].to_numpy()

    def count(reason: str, mask: np.ndarray) -> None:
        counts[reason] = int(mask.sum())
        if counts[reason]:
            samples[reason] = [str(r) for r in rows_of[mask][:SAMPLES_PER_REASON]]

    count("before_window", appear < begin_s)
    count("after_window", appear >= end_s)
    window = (appear >= begin_s) & (appear < end_s)
    requests, appear = requests[window].reset_index(drop=True), appear[window]
    rows_of = requests["source_row"].to_numpy()
    counts["source_requests_in_window"] = len(requests)
    origin, origin_pos, inside, failed = _end(requests, "origin", geo, zones, max_snap_m, rng)
    keep = inside & (origin >= 0)
    count("pickups_outside_network", ~inside)
    for reason, rows in failed.items():
        count(f"origin_{reason}", rows)
    destination, destination_pos, dest_inside, failed = _end(
        requests, "destination", geo, zones, max_snap_m, rng, avoid=origin
    )
    for reason, rows in failed.items():
        count(f"destination_{reason}", rows & keep)
    keep &= destination >= 0
    distinct = destination != origin
    count("same_edge_dropped", keep & ~distinct)
    keep &= distinct
    count("dropoffs_outside_network", keep & ~dest_inside)
    frame = _request_frame(
        geo,
        appear[keep],
        origin[keep],
        origin_pos[keep],
        destination[keep],
        destination_pos[keep],
        edge_region,
        extra={
            "dropoff_outside": ~dest_inside[keep],
            "dropoff_clock_s": (_base(requests, date) + requests["dropoff_s"].to_numpy())[keep],
            "passengers": requests["passengers"].to_numpy()[keep],
            "source_row": requests["source_row"].to_numpy()[keep],
        },
    )
    counts = {k: v for k, v in counts.items() if v or not k.startswith(("origin_", "dest"))}
    counts["requests"] = len(frame)
    warn_if_no_requests(frame, begin_s, end_s, f"{records.report.format} {records.report.source}")
    return TraceWindow(frame, counts, samples)


def check_covered(
    records: DemandRecords, date: str, begin_s: float, end_s: float, path: Any
) -> None:
    """Raise DemandSourceError when the source has no usable row at all (naming why, with
    samples), or when the run's window is outside the days it covers (naming them) and no
    request of it (one booked the day before) appears in the window. A day inside the
    source without requests is no error: the run warns that it has none."""
    report = records.report
    unusable = {k: v for k, v in report.bad.items() if k != "other_days"}
    if report.rows and sum(unusable.values()) == report.rows:
        why = "; ".join(
            f"{k} {v:,} (e.g. {', '.join(report.samples.get(k, [])[:2])})"
            for k, v in unusable.items()
        )
        hint = (
            "; times in another layout need source.time_format"
            if "unparseable_time" in unusable
            else ""
        )
        raise DemandSourceError(f"demand.source {path} has no usable row: {why}{hint}")
    lo, hi = report.first_day, report.last_day
    first, last = window_days(date, begin_s, end_s)
    if lo is not None and lo <= last and hi >= first:
        return
    appear = appearance_s(records.requests, date)
    if ((appear >= begin_s) & (appear < end_s)).any():
        return
    span = (
        f"its rows run from {day_label(int(lo))} to {day_label(int(hi))}"
        if lo is not None
        else "it has no row"
    )
    raise DemandSourceError(
        f"demand.date {date} is outside demand.source {path}: {span}; choose a date in that range"
    )


def source_requests(
    demand: Any,
    rng: np.random.Generator,
    geo: GeoNetwork | PlainNetwork,
    edge_region: np.ndarray,
    begin_s: float,
    end_s: float,
) -> TraceWindow:
    """The requests of a run's window from ``demand.source`` (a ``RecordsDemandConfig``): the
    source read for the days the window can touch, then placed (see the module docstring). A
    date outside every day of the source is a DemandSourceError naming the days it has."""
    from rhcsumo.demand.sources import read_source, zone_partition

    cfg = demand.source
    first, last = window_days(demand.date, begin_s, end_s)
    zones = zone_partition(cfg)
    records = read_source(cfg, rng, days=(first - 1, last), zones=zones)  # a booking the day before
    check_covered(records, demand.date, begin_s, end_s, cfg.path)
    if zones is not None and not geo.projected:
        raise DemandSourceError(
            f"demand.source {cfg.path}: zones are lon/lat polygons, and the network has no "
            "geo-projection to place them on; use a network built with build-network"
        )
    zone_edges = ZoneEdges.of(geo, zones) if zones is not None else None
    window = place_requests(
        records, geo, edge_region, zone_edges, demand.date, begin_s, end_s, demand.max_snap_m, rng
    )
    window.counts.update({f"source_{k}": v for k, v in records.report.bad.items()})
    log.info("%s", counts_line(window.counts, window.samples))
    if len(window.requests) > MAX_REQUESTS:
        raise DemandSourceError(
            f"demand.source {cfg.path} gives {len(window.requests):,} requests in the window, "
            f"more than the limit of {MAX_REQUESTS:,}; shorten the window"
        )
    return window


def counts_line(counts: dict[str, int], samples: dict[str, list[str]] | None = None) -> str:
    """One line of what became of a source's rows in a run's window (for ``validate`` and the
    run's log), with the first rows of what was not placed."""
    samples = samples or {}
    reasons = {k[len("source_") :]: v for k, v in counts.items() if k.startswith("source_")}
    rows, unused = reasons.pop("rows", 0), reasons.pop("rows_not_used", 0)
    in_window = reasons.pop("requests_in_window", 0)
    other = reasons.pop("other_days", 0)
    why = ", ".join(f"{k} {v:,}" for k, v in reasons.items() if v)
    skip = (
        "requests",
        "requests_outside_regions",
        "before_window",
        "after_window",
        "dropoffs_outside_network",
        "requests_scaled",
    )
    lost = ", ".join(
        f"{k} {v:,}" + (f" (e.g. {', '.join(samples[k][:2])})" if samples.get(k) else "")
        for k, v in counts.items()
        if v and not k.startswith("source_") and k not in skip
    )
    boundary = counts.get("dropoffs_outside_network", 0)
    return (
        f"demand source: {rows:,} rows, {rows - unused:,} used, {unused - other:,} not used"
        + (f" ({why})" if why else "")
        + (f", {other:,} of other days" if other else "")
        + f"; requests: {counts.get('before_window', 0):,} before the window, "
        + f"{counts.get('after_window', 0):,} after it, {in_window:,} in it"
        + (f", of which not placed: {lost}" if lost else "")
        + (f"; {boundary:,} drop-offs outside the network, at its boundary" if boundary else "")
    )
