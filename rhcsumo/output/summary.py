"""A run's summary: the scenario-determined metrics of ``summary.json`` from its tables and
SUMO's tripinfo, and the keys that depend on the machine's clock instead."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.output.metrics import mismatch_summary, space_mean_speed, wait_statistics
from rhcsumo.output.repositions import reposition_summary

# Why an order was refused, in the order the loop's order gate (rhcsumo.control.gate) checks
# them; the simulator's own refusals last.
REFUSAL_REASONS = (
    "malformed",
    "unknown_taxi",
    "second_order",
    "taxi_not_vacant",
    "under_way",
    "unknown_edge",
    "position_not_finite",
    "position_outside_edge",
    "reservation_not_open",
    "refused_by_simulator",
)

# Summary keys that depend on the machine and the clock, not on the scenario and seed.
WALL_CLOCK_KEYS = (
    "wall_time_s",
    "real_time_factor",
    "peak_rss_mb",
    "started_at",
    "finished_at",
    "rhc_solve_mean_s",
)


def _mean_speed(vehicles: list[dict[str, Any]]) -> float:
    """Space-mean speed of vehicles from tripinfo: their distance over their moving time."""
    return space_mean_speed(
        np.array([v["route_length_m"] for v in vehicles]),
        np.array([v["duration_s"] - v["stop_time_s"] for v in vehicles]),
    )


def summarize(
    tables: dict[str, pd.DataFrame],
    tripinfo: dict[str, Any],
    n_taxis: int,
    teleports: int,
    refusals: Mapping[str, int],
) -> dict[str, Any]:
    """The scenario-determined metrics of a run (no wall-clock values). ``refusals`` are the
    orders refused, by reason (:mod:`rhcsumo.control.gate`)."""
    requests, taxis, slots = tables["requests"], tables["taxis"], tables["slots"]
    outcome = requests["outcome"]
    served = int(outcome.isin(["onboard", "delivered"]).sum())
    total = len(requests)
    abandoned = outcome == "abandoned"
    after_assignment = (
        requests["abandoned_assigned"].to_numpy(bool)
        if "abandoned_assigned" in requests
        else np.zeros(total, bool)
    )
    vehicles = tripinfo["vehicles"]
    taxi_set = set(taxis["taxi_id"])
    background = [v for k, v in vehicles.items() if k not in taxi_set]
    taxi_vehicles = [v for k, v in vehicles.items() if k in taxi_set]
    all_vehicles = list(vehicles.values())
    km = {
        key: float(taxis[key].sum(min_count=1))  # NaN when not measured (meso)
        for key in ("vacant_km", "to_pickup_km", "idle_km", "occupied_km")
    }
    sumo_occupied = sum(v["occupied_distance_m"] for k, v in vehicles.items() if k in taxi_set)
    summary: dict[str, Any] = {
        "taxis": n_taxis,
        "requests_total": total,
        "requests_served": served,
        "requests_delivered": int((outcome == "delivered").sum()),
        "requests_abandoned": int(abandoned.sum()),
        "requests_abandoned_unassigned": int((abandoned & ~after_assignment).sum()),
        "requests_abandoned_assigned": int((abandoned & after_assignment).sum()),
        "requests_open_at_end": int((outcome == "open").sum()),
        "requests_unserved": total - served,
        "service_rate": served / total if total else float("nan"),
        **wait_statistics(requests["wait_s"].to_numpy()),
        **km,
        "idle_km_per_taxi": km["idle_km"] / n_taxis,
        "occupied_km_sumo": sumo_occupied / 1000,
        **mismatch_summary(slots),
        "vehicles_total": len(all_vehicles),
        "background_vehicles": len(background),
        "mean_speed_mps": _mean_speed(all_vehicles),
        "time_loss_total_h": float(sum(v["time_loss_s"] for v in all_vehicles)) / 3600,
        "taxi_mean_speed_mps": _mean_speed(taxi_vehicles),
        "taxi_time_loss_h": float(sum(v["time_loss_s"] for v in taxi_vehicles)) / 3600,
        "background_mean_speed_mps": _mean_speed(background),
        "background_time_loss_h": float(sum(v["time_loss_s"] for v in background)) / 3600,
        "background_time_loss_per_vehicle_s": float(np.mean([v["time_loss_s"] for v in background]))
        if background
        else float("nan"),
        **vacant_hours(tables["steps"], km["vacant_km"]),
        **in_service_statistics(tables["steps"]),
        "teleports": teleports,
        "orders_refused": int(sum(refusals.values())),
        "orders_refused_by_reason": {r: int(refusals.get(r, 0)) for r in REFUSAL_REASONS},
    }
    if "repositions" in tables:
        summary.update(reposition_summary(tables["repositions"]))
    return summary


def vacant_hours(steps: pd.DataFrame, vacant_km: float) -> dict[str, float]:
    """Vacant taxi-hours (the vacant taxis of each matching tick times the time to the next
    tick) and the vacant km driven per vacant taxi-hour, parked time included."""
    if "vacant" not in steps or len(steps) < 2:
        return {"vacant_taxi_hours": float("nan"), "vacant_km_per_vacant_hour": float("nan")}
    dt = np.diff(steps["time_s"].to_numpy(float))
    hours = float(np.sum(steps["vacant"].to_numpy(float)[:-1] * dt)) / 3600
    return {
        "vacant_taxi_hours": hours,
        "vacant_km_per_vacant_hour": vacant_km / hours if hours > 0 else float("nan"),
    }


def in_service_statistics(steps: pd.DataFrame) -> dict[str, float]:
    """Taxis in service over the matching ticks, in the run and in the traces (a fleet that
    follows the traces), and their largest gap ``max_t |run(t) - traces(t)| / traces(t)``."""
    if "in_service" not in steps or steps.empty:
        return {}
    run = steps["in_service"].to_numpy(dtype=float)
    out = {"in_service_mean": float(run.mean())}
    traces = steps["in_service_traces"].to_numpy(dtype=float)
    ok = np.isfinite(traces) & (traces > 0)
    if ok.any():
        out["in_service_traces_mean"] = float(traces[ok].mean())
        out["in_service_gap_max"] = float(np.max(np.abs(run[ok] - traces[ok]) / traces[ok]))
    return out
