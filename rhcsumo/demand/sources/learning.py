"""``learn-demand`` from a demand source (``history.source``): the learning inputs of the
paper's model (pickups, drop-offs and trips by local day, second and region), and the days.

- **With a geo-referenced network** (``network.path``) the source's requests are placed as a
  run places them (:mod:`rhcsumo.demand.sources.placement`, over every day of the source), so
  the model counts what a run can replay: a pickup off the network is not counted, a request's
  region is its edge's, and a trip whose drop-off is outside the network has no destination.
  Zone draws use ``history.seed``.
- **Without a network**, coordinates go to their region directly, and a zone to the region of a
  point inside it (shapely's ``point_on_surface``); SUMO edges need the network.
- **Drop-offs** are the source's own (a zone-hour table's counts, or the recorded drop-off
  times of trip records); a source without them (an OD matrix, trips without drop-off times)
  counts each trip's drop-off at its destination in the slot of its pickup.
- **Days.** The bootstrap resamples days, so it needs day-level rows. A day is used when it has
  at least ``history.min_day_share`` of the median day's requests (the first and last days of
  an extract are often partial); ``exclude_dates`` and a held-out date apply as with traces. A
  source without days (hours of a typical day, a SUMO route file) is one day, ``source.date``:
  r_hat, pd and C_hat are that day's counts, V_hat is zero (the robust interval is a point) and
  the cross-validation of C_hat, which leaves a day out, has nothing to test.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import shapely

from rhcsumo.demand.days import learning_days
from rhcsumo.demand.history import day_label, is_weekend_day
from rhcsumo.demand.model import DaySelection, LearnInputs
from rhcsumo.demand.sources import read_source, zone_partition
from rhcsumo.demand.sources.placement import ZoneEdges, place_requests
from rhcsumo.demand.sources.schema import DemandRecords
from rhcsumo.errors import DemandSourceError
from rhcsumo.files import sha256_of


def source_fingerprint(cfg: Any) -> dict[str, Any]:
    """What a learned model depends on of the source: its files' names, sizes and SHA-256."""
    out: dict[str, Any] = {
        "source": cfg.model_dump(mode="json", exclude={"path", "zone_file"}),
        "code": _code_fingerprint(),
    }
    for key in ("path", "zone_file"):
        path = getattr(cfg, key)
        if path is None:
            continue
        if not path.is_file():
            raise DemandSourceError(f"history.source.{key} {path} does not exist")
        digest = sha256_of(path)[:16]  # in blocks: a source may be gigabytes
        out[key] = {"name": path.name, "bytes": path.stat().st_size, "sha256": digest}
    return out


def _code_fingerprint() -> str:
    """SHA-256 of the readers' and the placement's source: a change to them is a new model."""
    import inspect
    import sys

    from rhcsumo.demand.sources import counts, placement, sumo_routes, tables, trips

    modules = (counts, placement, sumo_routes, tables, trips, sys.modules[__name__])
    text = "".join(inspect.getsource(module) for module in modules)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def select_days(records: DemandRecords, min_share: float) -> DaySelection:
    """The days with at least ``min_share`` of the median day's requests, and why the others
    are left out (then :func:`rhcsumo.demand.days.learning_days` applies ``exclude_dates`` and
    the held-out date, as for traces)."""
    days, counts = np.unique(records.requests["day"].to_numpy(), return_counts=True)
    if not records.has_days or days.size <= 1:
        return DaySelection(days.astype(np.int64), {})
    median = float(np.median(counts))
    used = counts >= min_share * median
    excluded = {
        day_label(int(d)): f"{int(c):,} requests, {c / median:.0%} of the median day"
        for d, c in zip(days[~used], counts[~used], strict=True)
    }
    return DaySelection(days[used].astype(np.int64), excluded)


def _seconds(day: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.floor(time_s).astype(np.int64)
    return day + t // 86_400, t % 86_400


def _inputs(
    p_day: np.ndarray,
    p_sec: np.ndarray,
    origin: np.ndarray,
    d_day: np.ndarray,
    d_sec: np.ndarray,
    dropoff_region: np.ndarray,
    destination: np.ndarray,
) -> LearnInputs:
    return LearnInputs(
        pickup_day=p_day,
        pickup_second=p_sec,
        pickup_region=origin,
        dropoff_day=d_day,
        dropoff_second=d_sec,
        dropoff_region=dropoff_region,
        trip_day=p_day,
        trip_second=p_sec,
        trip_origin=origin,
        trip_destination=destination,
    )


def on_network(
    records: DemandRecords,
    geo: Any,
    edge_region: np.ndarray,
    zones: Any,
    max_snap_m: float,
    rng: np.random.Generator,
) -> tuple[LearnInputs, dict[str, int]]:
    """The learning inputs of the requests as a run places them (see the module docstring)."""
    first = int(records.days.min())
    span = (int(records.days.max()) - first + 2) * 86_400.0
    zone_edges = ZoneEdges.of(geo, zones) if zones is not None else None
    placed = place_requests(
        records, geo, edge_region, zone_edges, day_label(first), -86_400.0, span, max_snap_m, rng
    )
    r = placed.requests
    clock = r["time_s"].to_numpy()
    p_day, p_sec = _seconds(np.full(clock.size, first, dtype=np.int64), clock)
    origin = r["origin_region"].to_numpy()
    destination = np.where(r["dropoff_outside"].to_numpy(), -1, r["destination_region"])
    if records.dropoffs is not None:
        drops = records.dropoffs
        zone = zone_edges.index(drops["zone"].to_numpy())
        edge, _ = zone_edges.draw(rng, zone, geo.network.edge_length_m)
        d_region = np.where(edge >= 0, edge_region[np.maximum(edge, 0)], -1)
        d_day, d_sec = _seconds(drops["day"].to_numpy(), drops["time_s"].to_numpy())
    else:
        at = r["dropoff_clock_s"].to_numpy()
        d_day, d_sec = _seconds(
            np.full(clock.size, first, dtype=np.int64), np.where(np.isnan(at), clock, at)
        )
        d_region = destination
    return _inputs(p_day, p_sec, origin, d_day, d_sec, d_region, destination), placed.counts


def _regions(frame: pd.DataFrame, prefix: str, partition: Any, zones: Any) -> np.ndarray:
    """Region of one end of each row, by coordinates or by a point inside its zone."""
    key = "" if prefix == "" else f"{prefix}_"
    lon, lat = frame[f"{key}lon"].to_numpy(), frame[f"{key}lat"].to_numpy()
    region = np.full(len(frame), -1, dtype=np.int64)
    xy = np.isfinite(lon) & np.isfinite(lat)
    if xy.any():
        region[xy] = partition.region_of(np.column_stack([lon[xy], lat[xy]]), clip=False)
    zone_ids = frame[f"{key}zone"].to_numpy()
    by_zone = ~xy & pd.notna(zone_ids)
    if by_zone.any():
        points = shapely.get_coordinates(shapely.point_on_surface(zones.shapes))
        zone_region = partition.region_of(points, clip=False)
        region[by_zone] = zone_region[pd.Index(zones.names).get_indexer(zone_ids[by_zone])]
    if (~xy & ~by_zone).any():
        raise DemandSourceError(
            "a source that places requests on SUMO edges needs the scenario's network "
            "(network.path) to learn from"
        )
    return region


def off_network(records: DemandRecords, partition: Any, zones: Any) -> LearnInputs:
    """The learning inputs without a network (see the module docstring)."""
    r = records.requests
    p_day, p_sec = _seconds(r["day"].to_numpy(), r["time_s"].to_numpy())
    origin = _regions(r, "origin", partition, zones)
    destination = _regions(r, "destination", partition, zones)
    drops = records.dropoff_events()
    d_day, d_sec = _seconds(drops["day"].to_numpy(), drops["time_s"].to_numpy())
    d_region = _regions(drops, "", partition, zones)
    return _inputs(p_day, p_sec, origin, d_day, d_sec, d_region, destination)


def learning_inputs(
    scenario: Any, partition: Any, geo: Any
) -> tuple[LearnInputs, DemandRecords, dict[str, Any]]:
    """Read ``history.source`` and turn it into learning inputs (see the module docstring)."""
    cfg = scenario.history.source
    rng = np.random.default_rng([scenario.history.seed, 1])
    zones = zone_partition(cfg)
    records = read_source(cfg, rng, zones=zones)
    if records.requests.empty:
        raise DemandSourceError(
            f"history.source {cfg.path} has no usable request ({records.report.rejected:,} "
            f"of {records.report.rows:,} rows not used); see the log for why"
        )
    if geo is None:
        return off_network(records, partition, zones), records, {}
    max_snap_m = getattr(getattr(scenario, "demand", None), "max_snap_m", 150.0)
    edge_region = geo.edge_regions(partition)
    inputs, counts = on_network(records, geo, edge_region, zones, max_snap_m, rng)
    return inputs, records, counts


def learn_from_source(scenario: Any, held_out: str | None = None) -> Any:
    """``learn-demand`` with ``history.source``: a :class:`rhcsumo.demand.learning.LearnResult`
    (no idle-distance table: a source has no vacant driving)."""
    import time

    from rhcsumo.config.limits import check_sizes, model_estimates
    from rhcsumo.demand.learning import LearnResult, build_partition
    from rhcsumo.demand.learning_report import model_summary
    from rhcsumo.demand.model import fit, mobility_cv_error, trip_counts
    from rhcsumo.errors import NetworkError

    started = time.perf_counter()
    cfg = scenario.history
    if scenario.regions.kind == "kmeans":
        raise DemandSourceError(
            "regions.kmeans places its centres on the traces' pickups; with history.source use "
            "regions grid, zones, geojson or h3"
        )
    check_sizes(model_estimates(scenario, scenario.regions.n))
    geo = None
    path = getattr(getattr(scenario, "network", None), "path", None)
    if path is not None:
        from rhcsumo.network.geo import GeoNetwork
        from rhcsumo.network.road import load_network

        try:
            geo = GeoNetwork(load_network(path))
        except NetworkError:
            geo = None  # not geo-referenced: the regions' own placement
    partition = build_partition(scenario, None)
    inputs, records, placed = learning_inputs(scenario, partition, geo)
    days, excluded = learning_days(
        cfg, select_days(records, cfg.min_day_share), held_out, f"history.source {cfg.source.path}"
    )
    model = fit(
        inputs,
        days,
        partition,
        slot_s=cfg.slot_s,
        mobility_slot_s=scenario.mobility_slot_s(),
        bootstrap=cfg.bootstrap,
        seed=cfg.seed,
        cv=cfg.cross_validate and records.has_days,
    )
    learning = {
        "replayable": geo is not None,
        **({"network": Path(path).name} if geo is not None else {}),
        "source": source_fingerprint(cfg.source),
        "has_days": records.has_days,
        "exclude_dates": list(cfg.exclude_dates or []),
        "held_out": held_out,
    }
    hourly: dict[str, Any] = {}
    weekdays = days[~is_weekend_day(days)]
    if cfg.cross_validate and records.has_days and weekdays.size > 1:
        counts = trip_counts(inputs, weekdays, 3600, partition.n)
        hourly = {"weekday": mobility_cv_error(counts, cfg.bootstrap, cfg.seed + 10)}
    in_region = inputs.pickup_region >= 0
    summary = {
        "source": records.report.to_dict(),
        "has_days": records.has_days,
        "events": {
            "requests": len(records.requests),
            "pickups_in_regions": int(in_region.sum()),
            "dropoffs": len(inputs.dropoff_day),
        },
        "replay": placed or None,
        **model_summary(scenario, partition, model, inputs, excluded, learning, hourly),
        "elapsed_s": round(time.perf_counter() - started, 3),
    }
    info = {**model.info, "source": {"rows": records.report.rows, "format": cfg.source.format}}
    model = dataclasses.replace(model, learning=learning, info=info)
    return LearnResult(model=model, summary=summary, by_hour=pd.DataFrame(), trips=records.requests)
