"""The comparison of a scenario's dispatchers: a table of their summaries, written as
``comparison.md`` and ``comparison.csv``. A row with an empty key is a heading for the rows
below it (a metric missing from a summary, e.g. of a run of an older version, shows "-").
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from rhcsumo.report.plots import plot_comparison, plot_dispatch_figures

# Rows of the comparison table: (summary key, label, format); an empty key is a heading.
COMPARISON_ROWS: list[tuple[str, str, str]] = [
    ("status", "status", "{}"),
    ("requests_total", "requests", "{:d}"),
    ("requests_served", "served (picked up)", "{:d}"),
    ("requests_unserved", "unserved", "{:d}"),
    ("requests_abandoned", "  of which abandoned", "{:d}"),
    ("requests_abandoned_unassigned", "    never assigned a taxi", "{:.0f}"),
    ("requests_abandoned_assigned", "    assigned, gave up waiting", "{:.0f}"),
    ("service_rate", "service rate", "{:.1%}"),
    ("wait_mean_s", "wait mean [s]", "{:.1f}"),
    ("wait_median_s", "wait median [s]", "{:.1f}"),
    ("wait_p95_s", "wait p95 [s]", "{:.1f}"),
    ("idle_km", "idle km (empty)", "{:.1f}"),
    ("vacant_km", "  vacant/reposition km", "{:.1f}"),
    ("to_pickup_km", "  to-pickup km", "{:.1f}"),
    ("idle_km_per_taxi", "idle km per taxi", "{:.2f}"),
    ("vacant_km_per_vacant_hour", "vacant km per vacant taxi-hour (traces: GPS path)", "{:.2f}"),
    ("vacant_km_per_vacant_hour_manhattan", "  traces, Manhattan", "{:.2f}"),
    ("occupied_km", "occupied km", "{:.1f}"),
    ("", "repositioning", ""),
    ("repositions_ordered", "  orders", "{:.0f}"),
    ("repositions_arrived", "  arrived", "{:.0f}"),
    ("repositions_intercepted", "  intercepted on the way", "{:.0f}"),
    ("reposition_km_arrived", "  km of arrived orders", "{:.1f}"),
    ("reposition_km_wasted", "  km of orders not arrived", "{:.1f}"),
    ("", "supply-demand mismatch (slots weighted by their vacant taxis)", ""),
    ("mismatch_plan_predicted", "  plan vs predicted r^1 (the paper's)", "{:.3f}"),
    ("mismatch_after_realised", "  after the orders vs realised", "{:.3f}"),
    ("mismatch_mean_realised", "  slot time average vs realised", "{:.3f}"),
    ("mismatch_plan_realised", "  plan vs realised", "{:.3f}"),
    ("mismatch_start_realised", "  slot start vs realised", "{:.3f}"),
    ("mismatch_plan_predicted_unweighted", "  plan vs predicted r^1, unweighted", "{:.3f}"),
    ("mismatch_after_realised_unweighted", "  after the orders vs realised, unweighted", "{:.3f}"),
    ("mismatch_mean_realised_unweighted", "  slot time average vs realised, unweighted", "{:.3f}"),
    ("mismatch_plan_realised_unweighted", "  plan vs realised, unweighted", "{:.3f}"),
    ("mismatch_start_realised_unweighted", "  slot start vs realised, unweighted", "{:.3f}"),
    ("mismatch_mean", "  slot start, unweighted (mismatch_mean, legacy)", "{:.3f}"),
    ("", "RHC rounding (mean over steps)", ""),
    ("rhc_J_E1_relaxed_mean", "  J_E of X^1, relaxed (the LP)", "{:.3f}"),
    ("rhc_J_E1_rounded_mean", "  J_E of X^1, rounded (the orders)", "{:.3f}"),
    ("rhc_rounding_loss_step1_mean", "  rounding loss of X^1 (objective)", "{:.3f}"),
    ("rhc_J_E_relaxed_mean", "  J_E over the horizon, relaxed", "{:.3f}"),
    ("rhc_J_E_rounded_mean", "  J_E over the horizon, every step rounded", "{:.3f}"),
    ("rhc_rounding_loss_mean", "  rounding loss over the horizon", "{:.3f}"),
    ("", "the plant against the traces (traced rides; docs/calibration.md)", ""),
    ("plant_rides", "  rides with a traced twin", "{:.0f}"),
    ("plant_ride_time_ratio_p50", "  ride time, SUMO / traced, median", "{:.3f}"),
    ("plant_ride_time_ratio_p25", "    lower quartile", "{:.3f}"),
    ("plant_ride_time_ratio_p75", "    upper quartile", "{:.3f}"),
    ("plant_ride_distance_ratio_p50", "  ride length, SUMO / traced GPS path, median", "{:.3f}"),
    ("plant_ride_speed_kmh_p50", "  ride speed, SUMO, median [km/h]", "{:.1f}"),
    ("plant_trace_ride_speed_kmh_p50", "    traced [km/h]", "{:.1f}"),
    ("plant_sumo_occupied_moving_kmh", "  occupied moving speed, SUMO [km/h]", "{:.1f}"),
    ("plant_trace_occupied_moving_kmh", "    traced [km/h]", "{:.1f}"),
    ("plant_sumo_vacant_moving_kmh", "  vacant moving speed, SUMO [km/h]", "{:.1f}"),
    ("plant_trace_vacant_moving_kmh", "    traced [km/h]", "{:.1f}"),
    ("demand_source", "demand from", "{}"),
    ("taxis", "taxis", "{:d}"),
    ("mean_speed_mps", "mean speed, all [km/h]", "kmh"),
    ("taxi_mean_speed_mps", "  taxis [km/h]", "kmh"),
    ("background_mean_speed_mps", "  background cars [km/h]", "kmh"),
    ("background_vehicles", "background cars", "{:d}"),
    ("time_loss_total_h", "time loss, all [veh h]", "{:.2f}"),
    ("background_time_loss_per_vehicle_s", "  per background car [s]", "{:.0f}"),
    ("teleports", "teleports", "{:d}"),
    ("teleports_jam", "  of which stuck in a jam (gridlock)", "{:d}"),
    ("peak_rss_mb", "peak memory [MB]", "{:.0f}"),
    ("wall_time_s", "wall time [s]", "{:.1f}"),
    ("real_time_factor", "real-time factor", "{:.0f}x"),
]


def write_comparison(folder: Path, summaries: dict[str, dict[str, Any]]) -> None:
    """``comparison.csv``, ``comparison.md`` and the comparison figures beside the runs."""
    labels = list(summaries)
    comparison_table(summaries).to_csv(folder / "comparison.csv")
    (folder / "comparison.md").write_text(comparison_markdown(summaries) + "\n", encoding="utf-8")
    plot_comparison(folder, labels)
    plot_dispatch_figures(folder, labels)


def _format(value: Any, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    if fmt == "kmh":
        return f"{value * 3.6:.1f}"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def comparison_table(summaries: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """Metrics (rows) by dispatcher (columns), raw values."""
    return pd.DataFrame(
        {
            label: {key: s.get(key) for key, _, _ in COMPARISON_ROWS if key}
            for label, s in summaries.items()
        }
    )


def comparison_markdown(summaries: dict[str, dict[str, Any]]) -> str:
    labels = list(summaries)
    lines = ["| metric | " + " | ".join(labels) + " |", "|---|" + "---:|" * len(labels)]
    for key, name, fmt in COMPARISON_ROWS:
        if not key:
            lines.append(f"| **{name}** |" + " |" * len(labels))
            continue
        cells = [_format(summaries[label].get(key), fmt) for label in labels]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    reasons = [f"- {label}: {s['reason']}" for label, s in summaries.items() if s.get("reason")]
    return "\n".join(lines + (["", *reasons] if reasons else []))
