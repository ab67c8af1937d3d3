"""``learn-demand``: traces -> events, trips, idle distance -> regions -> the learned model; and
the model file a run reads (:func:`model_file_for_run`: a file, ``auto`` or ``leave-day-out``).

The steps are the pure functions of :mod:`rhcsumo.demand.traces`, :mod:`rhcsumo.demand.history`,
:mod:`rhcsumo.network.regions` and :mod:`rhcsumo.demand.model`; for a scenario with a network
and trace demand, the requests a run replays (:mod:`rhcsumo.demand.replayable`) and the days
(:mod:`rhcsumo.demand.days`). This module wires them to a scenario; what ``learn-demand``
writes (:mod:`rhcsumo.demand.learning_report`):

- the model (:attr:`~rhcsumo.config.scenario.HistoryScenario.model_path`);
- in ``<output.folder>/<name>-history/``: ``summary.json`` (every figure printed),
  ``idle_by_hour.parquet`` (driving per taxi, local day and hour), ``trips.parquet``,
  ``demand.png`` (r_hat and dp_hat per slot, busiest regions), ``mobility.png`` (C_hat at
  17:00 on weekdays) and ``idle.png`` (historical idle km per on-duty taxi-hour by hour of day).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from rhcsumo.config.base import SF_CITY_BOX
from rhcsumo.config.dispatchers import RHC_KINDS
from rhcsumo.config.limits import check_sizes, model_estimates
from rhcsumo.config.scenario import HistoryScenario
from rhcsumo.config.sections import MODEL_KINDS
from rhcsumo.demand import history
from rhcsumo.demand.days import learning_days
from rhcsumo.demand.learning_report import model_summary, plural, quantiles
from rhcsumo.demand.model import (
    MODEL_VERSION,
    DemandModel,
    LearnInputs,
    complete_days,
    fit,
    mobility_cv_error,
    place,
    trip_counts,
)
from rhcsumo.demand.replayable import (
    ReplayArea,
    replay_area,
    replay_counts,
    replay_days,
    replay_key,
    replayed_inputs,
)
from rhcsumo.demand.traces import Traces, fingerprint, load_traces
from rhcsumo.errors import ConfigError, NetworkError, TraceError, TracesMissingError
from rhcsumo.network.regions import (
    GridPartition,
    H3Partition,
    Partition,
    PolygonPartition,
    kmeans_partition,
)

log = logging.getLogger(__name__)

# Bump when what a learned model counts changes: models cached by history.model: auto and
# leave-day-out are then learned again (2: the replayable requests of a network's scenario).
LEARNING_VERSION = 2


@dataclass
class LearnResult:
    model: DemandModel
    summary: dict[str, Any]
    by_hour: pd.DataFrame
    trips: pd.DataFrame


def default_bbox(
    scenario: HistoryScenario, area: ReplayArea | None = None
) -> tuple[float, float, float, float]:
    """Where lon/lat regions go without ``regions.bbox``: the area of the scenario's network
    when it has a geo-referenced one (so a run and its learned model agree), else the San
    Francisco city box."""
    if area is not None:
        return area.geo.lonlat_bbox
    path = getattr(getattr(scenario, "network", None), "path", None)
    if path is not None:
        from rhcsumo.network.geo import GeoNetwork
        from rhcsumo.network.road import load_network

        try:
            return GeoNetwork(load_network(path)).lonlat_bbox
        except NetworkError:
            return SF_CITY_BOX  # not geo-referenced: the traces' own default
    return SF_CITY_BOX


def build_partition(
    scenario: HistoryScenario, pickups: pd.DataFrame | None, area: ReplayArea | None = None
) -> Partition:
    """The scenario's regions in longitude/latitude: a grid over bbox, the polygons of a zone
    file, k-means centres of the pickups or the H3 hexagons covering bbox."""
    regions = scenario.regions
    bbox = list(regions.bbox or default_bbox(scenario, area))
    lon_min, lat_min, lon_max, lat_max = bbox
    if regions.kind in ("geojson", "zones"):
        return PolygonPartition.from_file(regions.zone_file, id_field=regions.zone_id_field)
    if regions.kind == "h3":
        return H3Partition.covering(tuple(bbox), regions.h3)
    if regions.kind == "kmeans":
        xy = np.column_stack([pickups["lon"].to_numpy(), pickups["lat"].to_numpy()])
        return kmeans_partition(
            xy,
            regions.kmeans,
            seed=scenario.history.seed,
            bbox=tuple(bbox),
            scale=(history.KM_PER_DEG_LON, history.KM_PER_DEG_LAT),
        )
    return GridPartition(lon_min, lat_min, lon_max, lat_max, rows=regions.rows, cols=regions.cols)


def learn_demand(
    scenario: HistoryScenario,
    progress: bool = True,
    held_out: str | None = None,
    tables: bool = True,
) -> LearnResult:
    """Load the traces, derive the tables, learn the model; nothing is written here.

    For a scenario with a network and trace demand the model counts the requests a run
    replays (:mod:`rhcsumo.demand.replayable`). ``held_out`` is a date left out besides
    ``history.exclude_dates`` (``leave-day-out``); ``tables=False`` skips the idle-distance
    table and its summary (a cached model needs neither)."""
    cfg = scenario.history
    if cfg.source is not None:  # trip records, zone-hours, OD matrices or SUMO routes
        from rhcsumo.demand.sources.learning import learn_from_source

        return learn_from_source(scenario, held_out)  # no progress bar, no idle table
    t2 = scenario.mobility_slot_s()
    check_sizes(model_estimates(scenario, scenario.regions.n))
    started = time.perf_counter()
    area = replay_area(scenario)
    traces: Traces = load_traces(
        cfg.traces,
        taxis=cfg.taxis,
        area=tuple(cfg.area),
        cache_dir=cfg.cache_dir,
        progress=progress,
    )
    load_s = time.perf_counter() - started
    traces_print = fingerprint(Path(cfg.traces))
    for line in traces.report.summary_lines():
        log.info("%s", line)
    records = traces.records
    bar = tqdm(total=3, desc="learning", unit="step", disable=not progress)
    bar.set_postfix_str("events and trips")
    ev = history.events(records)
    trips = history.trips(records, cfg.gap_s)
    by_hour = history.driving_by_hour(records, cfg.gap_s) if tables else pd.DataFrame()
    idle = history.idle_summary(by_hour) if tables else {}
    bar.update()
    bar.set_postfix_str("regions")
    pickups = ev[ev["kind"] == "pickup"]
    partition = build_partition(scenario, pickups, area)
    selection = complete_days(records, cfg.min_day_share)
    days, excluded = learning_days(cfg, selection, held_out)
    replay: dict[str, Any] | None = None
    if area is not None:
        bar.set_postfix_str("replaying days")
        traces_key = {
            **traces_print,
            "taxis": cfg.taxis,
            "area": list(cfg.area),
            "gap_s": cfg.gap_s,
        }
        labels = [history.day_label(int(d)) for d in days]
        replayed = replay_days(trips, area, labels, cfg.cache_dir, traces_key, progress)
        edge_region = area.geo.edge_regions(partition)
        inputs = replayed_inputs(replayed, edge_region)
        replay = {**area.describe(), "days": len(labels), **replay_counts(replayed, edge_region)}
    else:
        inputs = place(ev, trips, partition)
    bar.update()
    bar.set_postfix_str("bootstrap")
    model = fit(
        inputs,
        days,
        partition,
        slot_s=cfg.slot_s,
        mobility_slot_s=t2,
        bootstrap=cfg.bootstrap,
        seed=cfg.seed,
        cv=cfg.cross_validate,
    )
    cv_hourly: dict[str, Any] = {}
    if cfg.cross_validate:
        cv_hourly = _hourly_cv(inputs, days, partition.n, cfg.bootstrap, cfg.seed)
    bar.update()
    bar.close()

    in_region = inputs.pickup_region >= 0
    learning = {
        **(area.describe() if area is not None else {"replayable": False}),
        "exclude_dates": list(cfg.exclude_dates or []),
        "held_out": held_out,
        "traces": {k: v for k, v in traces_print.items() if k != "bytes"},
    }
    model = DemandModel(**{**model.__dict__, "learning": learning})
    summary = {
        "traces": {
            "folder": str(cfg.traces),
            "files": traces.report.files,
            "lines": traces.report.lines,
            "records": traces.report.records,
            "rejected": traces.report.bad,
            "rejected_samples": traces.report.samples,
            "from_cache": traces.report.from_cache,
            "load_time_s": round(load_s, 3),
        },
        "events": {
            "pickups": int((ev["kind"] == "pickup").sum()),
            "trips": len(trips),
            "pickups_in_regions": int(in_region.sum()),
            "trip_duration_s": quantiles(trips["duration_s"]),
            "trip_distance_km": quantiles(trips["distance_km"]),
        },
        "replay": replay,
        "idle": {
            **idle,
            "gap_s": cfg.gap_s,
            "km_per_degree_lat": history.KM_PER_DEG_LAT,
            "km_per_degree_lon": history.KM_PER_DEG_LON,
        },
        **model_summary(scenario, partition, model, inputs, excluded, learning, cv_hourly),
        "elapsed_s": round(time.perf_counter() - started, 3),
    }
    info = {
        **model.info,
        "source": {
            "files": traces.report.files,
            "records": traces.report.records,
            "pickups_in_regions": int(in_region.sum()),
        },
    }
    model = DemandModel(**{**model.__dict__, "info": info})
    return LearnResult(model=model, summary=summary, by_hour=by_hour, trips=trips)


def _hourly_cv(
    inputs: LearnInputs, days: np.ndarray, n: int, bootstrap: int, seed: int
) -> dict[str, Any]:
    """Leave-one-day-out error of hourly weekday C_hat: the paper's h2 = 1..24 setting."""
    weekdays = days[~history.is_weekend_day(days)]
    counts = trip_counts(inputs, weekdays, 3600, n)
    return {"weekday": mobility_cv_error(counts, bootstrap, seed + 10)}


def cached_model(scenario: HistoryScenario, held_out: str | None = None) -> Path:
    """``history.model: auto`` (and ``leave-day-out`` with ``held_out``, the run's date): the
    model learned for this scenario's regions and t2, cached.

    The cache file, ``<history.cache_dir>/models/demand-<key>.npz``, is keyed on everything the
    model depends on: the trace files (:func:`rhcsumo.demand.traces.fingerprint`), the history
    options (``exclude_dates`` among them), the regions (with their box), t2, the held-out date
    and, for a network's scenario, what decides the replayed requests
    (:func:`rhcsumo.demand.replayable.replay_key`). A missing entry is learned once;
    concurrent runs wait for it on a file lock instead of learning it twice. Sweeps over
    ``regions``, ``dispatch.period_s`` or dates rely on this. Missing traces are a
    :class:`~rhcsumo.errors.TracesMissingError`.
    """
    cfg = scenario.history
    kind = "leave-day-out" if held_out is not None else "auto"
    if cfg.cache_dir is None:
        raise ConfigError(f"history.model: {kind} needs history.cache_dir to keep learned models")
    if cfg.source is not None:
        from rhcsumo.demand.sources.learning import source_fingerprint

        traces = source_fingerprint(cfg.source)
    else:
        traces = _traces_fingerprint(scenario, kind)
    resolved = scenario.model_dump(mode="json", include={"history", "regions"})
    for key in ("model", "fallback_model", "cross_validate", "cache_dir"):
        resolved["history"].pop(key, None)
    inputs = {
        "traces": traces,
        "t2": scenario.mobility_slot_s(),
        "version": MODEL_VERSION,
        "learning": LEARNING_VERSION,
        "replay": replay_key(scenario),
        "held_out": held_out,
    }
    key_text = json.dumps({**inputs, **resolved}, sort_keys=True, default=str)
    key = hashlib.sha256(key_text.encode()).hexdigest()[:16]
    target = Path(cfg.cache_dir) / "models" / f"demand-{key}.npz"
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not target.is_file():
            log.info("learning the demand model (history.model: %s) into %s", kind, target)
            learning = scenario.model_copy(
                update={"history": cfg.model_copy(update={"cross_validate": False})}
            )
            learn_demand(learning, progress=False, held_out=held_out, tables=False).model.save(
                target
            )
    return target


def _traces_fingerprint(scenario: HistoryScenario, kind: str) -> dict[str, Any]:
    """The traces' fingerprint; TracesMissingError naming the folder and how to get them."""
    folder = Path(scenario.history.traces)
    try:
        return fingerprint(folder)
    except TraceError as exc:
        if folder.is_dir() and any(folder.glob("new_*.txt*")):  # there, but unusable
            raise ConfigError(
                f"history.model: {kind} learns from history.traces, which cannot be read ({exc})"
            ) from None
        what = "no trace file in it" if folder.is_dir() else "no such folder"
        raise TracesMissingError(
            f"history.model: {kind} learns the demand model from the taxi traces, which are "
            f"missing (history.traces = {folder}: {what}); get the cabspotting traces "
            "(CRAWDAD epfl/mobility, see docs/history-model.md) and point history.traces at "
            "their folder, or give a model file (history.fallback_model or history.model)"
        ) from None
    except OSError as exc:
        raise ConfigError(
            f"history.model: {kind} learns from history.traces, which cannot be read ({exc})"
        ) from None


def model_file_for_run(scenario: HistoryScenario) -> Path:
    """The demand model file a run of ``scenario`` reads, by ``history.model``:

    - a file (or unset: the default of :attr:`HistoryScenario.model_path`): that file, with a
      warning when the run's ``demand.date`` is one of its days (the run is then in sample);
    - ``auto``: learned for the run's regions and t2 and cached (:func:`cached_model`);
    - ``leave-day-out``: the same, learned without the run's ``demand.date``; a model whose
      days include that date is refused (ConfigError).

    Without the traces, ``auto`` and ``leave-day-out`` use ``history.fallback_model`` if it
    fits the run's regions (and t2, for an RHC dispatcher), with a warning; else they raise
    :class:`~rhcsumo.errors.TracesMissingError`. Logs one line naming the file and its days.
    """
    cfg = scenario.history
    date = getattr(getattr(scenario, "demand", None), "date", None)
    if cfg.model not in MODEL_KINDS:
        path = scenario.model_path
        model = DemandModel.load(path)
        if date is not None and date in model.dates:
            log.warning(
                "the demand model %s was learned on days that include demand.date %s, so "
                "this run is in sample; history.model: leave-day-out learns one without it",
                path,
                date,
            )
        log.info("demand model: %s, %s", path, describe_days(model, date))
        return path
    held_out = date if cfg.model == "leave-day-out" else None
    try:
        path = cached_model(scenario, held_out=held_out)
    except TracesMissingError as exc:
        return _fallback(scenario, exc, date)
    model = DemandModel.load(path)
    if held_out is not None and held_out in model.dates:
        raise ConfigError(
            f"{path}: history.model is leave-day-out, but this model was learned on "
            f"{held_out}, the run's demand.date; delete the file to learn it again"
        )
    log.info(
        "demand model: %s (history.model: %s), %s", path, cfg.model, describe_days(model, date)
    )
    return path


def _fallback(scenario: HistoryScenario, exc: TracesMissingError, date: str | None) -> Path:
    """``history.fallback_model`` in place of a model the missing traces cannot give."""
    path = scenario.history.fallback_model
    if path is None:
        raise exc
    model = DemandModel.load(path)
    misfit = None
    if (
        scenario.regions.kind != "kmeans"
        and model.partition != build_partition(scenario, None).to_dict()
    ):
        misfit = "it was learned on other regions"
    rhc = any(d.kind in RHC_KINDS for d in getattr(scenario, "dispatchers", []))
    if rhc and model.mobility_slot_s != scenario.mobility_slot_s():
        misfit = f"its mobility slot is {model.mobility_slot_s} s, not t2"
    if misfit is not None:
        raise TracesMissingError(f"{exc}; history.fallback_model {path} does not fit ({misfit})")
    folder = Path(scenario.history.traces)
    log.warning(
        "history.model: %s needs the taxi traces, which are missing (history.traces = %s); "
        "using history.fallback_model %s, %s (requests are drawn from it, so nothing of that "
        "day is replayed)",
        scenario.history.model,
        folder,
        path,
        describe_days(model, date),
    )
    log.info("demand model: %s (history.fallback_model), %s", path, describe_days(model, date))
    return path


def describe_days(model: DemandModel, date: str | None) -> str:
    """Which days a model was learned on, and whether ``date`` is one of them."""
    dates = model.dates
    if not dates:
        return "learned on no day"
    text = (
        f"learned on {plural(len(model.days.get('weekday', [])), 'weekday')} and "
        f"{plural(len(model.days.get('weekend', [])), 'weekend day')} from {dates[0]} to "
        f"{dates[-1]}"
    )
    held_out = model.learning.get("held_out")
    if held_out:
        text += f" without {held_out}"
    if date is not None and date != held_out:
        text += f" ({date} is one of them)" if date in dates else f" ({date} is not one of them)"
    return text
