"""What ``learn-demand`` writes and prints: the model file, ``summary.json``, the tables, the
three plots (:mod:`rhcsumo.report.plots`) and the lines of its output."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.scenario import HistoryScenario
from rhcsumo.demand.model import DemandModel
from rhcsumo.demand.replayable import consistency, consistency_line
from rhcsumo.files import write_json, write_parquet

BUSIEST_REPORTED = 3


def plural(count: int, noun: str) -> str:
    return f"{count} {noun}" + ("" if count == 1 else "s")


def quantiles(values: pd.Series, qs: tuple[float, ...] = (0.05, 0.5, 0.95)) -> dict[str, float]:
    if values.empty:
        return {f"p{round(q * 100)}": float("nan") for q in qs}
    return {f"p{round(q * 100)}": float(values.quantile(q)) for q in qs}


def busiest(model: DemandModel) -> list[dict[str, Any]]:
    """The regions with the most weekday pickups, with r_hat for every slot of the day."""
    r = model.r_mean[0]
    if np.isnan(r).all():
        return []
    order = np.argsort(-np.nansum(r, axis=0))[:BUSIEST_REPORTED]
    return [
        {
            "region": int(j),
            "pickups_per_day": float(np.nansum(r[:, j])),
            "slot_s": model.slot_s,
            "r_hat_per_slot": r[:, j].round(2).tolist(),
        }
        for j in order
    ]


def model_summary(
    scenario: HistoryScenario,
    partition: Any,
    model: DemandModel,
    inputs: Any,
    excluded: dict[str, str],
    learning: dict[str, Any],
    cv_hourly: dict[str, Any],
) -> dict[str, Any]:
    """The parts of ``summary.json`` every learned model has, whatever it was learned from:
    its days, regions, file and meta, consistency, busiest regions and cross-validation."""
    return {
        "days": {**model.days, "excluded": excluded},
        "regions": {
            "kind": scenario.regions.kind,
            "n": partition.n,
            "centres_lonlat": partition.centres().round(5).tolist(),
        },
        "model": {
            "path": str(scenario.model_path),
            "slot_s": model.slot_s,
            "mobility_slot_s": model.mobility_slot_s,
            "bootstrap": model.bootstrap,
            "seed": model.seed,
            "learning": learning,
        },
        "consistency": consistency(model, inputs),
        "busiest_weekday_regions": busiest(model),
        "cv_error": {"model_slots": model.info.get("cv_error", {}), "hourly": cv_hourly},
    }


def write_outputs(scenario: HistoryScenario, result: Any) -> dict[str, Path]:
    """Write the model, the summary, the tables and the plots of a
    :class:`rhcsumo.demand.learning.LearnResult`; return their paths."""
    from rhcsumo.report.plots import plot_demand, plot_idle_by_hour, plot_mobility

    folder = scenario.history_folder
    folder.mkdir(parents=True, exist_ok=True)
    model_path = scenario.model_path
    model_path.parent.mkdir(parents=True, exist_ok=True)
    result.model.save(model_path)
    paths = {
        "model": model_path,
        "summary": folder / "summary.json",
        "idle_by_hour": folder / "idle_by_hour.parquet",
        "trips": folder / "trips.parquet",
        "demand_plot": folder / "demand.png",
        "mobility_plot": folder / "mobility.png",
        "idle_plot": folder / "idle.png",
    }
    result.summary["model"]["bytes"] = model_path.stat().st_size
    write_json(paths["summary"], result.summary)
    write_parquet(paths["trips"], result.trips)
    plot_demand(result.model, paths["demand_plot"])
    plot_mobility(result.model, paths["mobility_plot"])
    if "source" in result.summary:  # a demand source has no vacant driving to measure
        del paths["idle_by_hour"], paths["idle_plot"]
        return paths
    write_parquet(paths["idle_by_hour"], result.by_hour)
    plot_idle_by_hour(result.by_hour, paths["idle_plot"])
    return paths


def _events_lines(summary: dict[str, Any]) -> list[str]:
    e, r = summary["events"], summary.get("replay")
    trips = (
        f"{e['trips']:,} trips; median trip {e['trip_duration_s']['p50'] / 60:.1f} min, "
        f"{e['trip_distance_km']['p50']:.2f} km"
    )
    if r is None:
        return [
            f"events: {e['pickups']:,} pickups ({e['pickups_in_regions']:,} inside the regions), "
            + trips
        ]
    return [
        f"events: {e['pickups']:,} pickups, {trips}",
        f"replayable on {r['network']} (max_snap_m {r['max_snap_m']:g} m), "
        f"{plural(r['days'], 'day')}: "
        f"{r['replayed']:,} requests of {r['trace_pickups_in_window']:,} trips "
        f"({r['pickups_outside_network']:,} picked up off the network, "
        f"{r['same_edge_dropped']:,} on one edge, {r['requests_outside_regions']:,} outside the "
        f"regions); {r['replayed_dropoffs_outside_network']:,} of them end outside the network "
        "(no supply in any region)",
    ]


def summary_lines(summary: dict[str, Any]) -> list[str]:
    """What the command prints: loads, events, replay, idle distance, days, busiest regions,
    consistency, CV."""
    if "source" in summary:
        return _source_lines(summary)
    t, i, d = summary["traces"], summary["idle"], summary["days"]
    lines = [
        f"traces: {t['records']:,} records from {t['files']} taxis "
        f"({sum(t['rejected'].values()):,} lines rejected), loaded in {t['load_time_s']:.2f} s"
        + (" from the cache" if t["from_cache"] else ""),
    ]
    for kind, count in t["rejected"].items():
        if count:
            samples = ", ".join(t["rejected_samples"].get(kind, []))
            lines.append(f"  rejected {kind}: {count:,} (e.g. {samples})")
    lines += _events_lines(summary)
    if "idle_km" in i:
        lines.append(
            f"idle distance (historical, no dispatch): {i['idle_km']:,.0f} km over "
            f"{i['on_duty_taxi_hours']:,.0f} on-duty taxi-hours = "
            f"{i['idle_km_per_taxi_hour']:.2f} km per taxi-hour "
            f"({i['idle_km_per_vacant_hour']:.1f} km per vacant taxi-hour)"
        )
    lines.append(_days_line(d))
    return lines + _model_lines(summary)


def _days_line(d: dict[str, Any]) -> str:
    return f"days: {len(d['weekday'])} weekdays, {len(d['weekend'])} weekend days" + (
        f"; excluded {', '.join(f'{k} ({v})' for k, v in d['excluded'].items())}"
        if d["excluded"]
        else ""
    )


def _source_lines(summary: dict[str, Any]) -> list[str]:
    """The lines of a model learned from a demand source (``history.source``)."""
    s, e, r = summary["source"], summary["events"], summary.get("replay")
    lines = [
        f"{s['format']} {s['source']}: {s['used']:,} of {s['rows']:,} rows used"
        + (f" (columns {s['columns']})" if s["columns"] else "")
    ]
    for reason, count in s["not_used"].items():
        lines.append(f"  not used, {reason}: {count:,} (e.g. {', '.join(s['samples'][reason])})")
    lines.append(
        f"requests: {e['requests']:,}, {e['pickups_in_regions']:,} counted in the regions; "
        f"{e['dropoffs']:,} drop-offs"
    )
    if r:
        lines.append(
            "placed on the network as a run places them: "
            + ", ".join(f"{k} {v:,}" for k, v in r.items() if v)
        )
    lines.append(_days_line(summary["days"]))
    if not summary["has_days"]:
        lines.append(
            "the source has no days (one typical day): V_hat is zero, so the robust interval "
            "is a point, and C_hat has no cross-validation"
        )
    return lines + _model_lines(summary)


def _model_lines(summary: dict[str, Any]) -> list[str]:
    lines = []
    for row in summary["busiest_weekday_regions"]:
        slots = " ".join(f"{v:.0f}" for v in row["r_hat_per_slot"])
        lines.append(
            f"region {row['region']}: {row['pickups_per_day']:.0f} weekday pickups/day; "
            f"r_hat per {row['slot_s'] / 3600:g} h slot from 00:00: {slots}"
        )
    lines.append(consistency_line(summary["consistency"], summary.get("replay") is not None))
    hourly = summary["cv_error"].get("hourly", {}).get("weekday")
    if hourly:
        lines.append(
            f"C_hat cross-validation (weekdays, hourly, leave one day out): "
            f"{hourly['relative_frobenius']:.1%} relative Frobenius error (paper: 34.8%), "
            f"{hourly['total_variation']:.1%} of trips' destinations misassigned"
        )
    return lines
