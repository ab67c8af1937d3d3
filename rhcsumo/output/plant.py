"""The plant held against the traces: SUMO's rides and driving speeds beside the traced cabs'.

A trace-driven run replays each request from one traced trip, so every delivered request has a
twin in the traces. Pure functions over arrays and frames (no SUMO):

- **Rides** (:func:`ride_table`): per delivered trace request, SUMO's ride time (tripinfo's
  ride ``duration``: from boarding, after the pickup stop, to arrival at the destination, before
  the drop-off stop) against the cab's traced ride time (drop-off record minus pickup record),
  and SUMO's ride distance (the ride's ``routeLength``) against the traced path (straight lines
  between the trip's GPS samples, :func:`rhcsumo.demand.history.trips` ``path_km``). Ratios are
  SUMO over traces: 1 is a plant as slow, and as long, as the city the cabs drove.
- **Moving speeds** (:class:`MovingSpeed`): distance over time of the intervals in which a taxi
  kept its state (vacant, or occupied) and moved at least :data:`MOVING_MPS` on average. In SUMO
  the intervals are the matching ticks (the odometer's increase); in the traces the pairs of
  consecutive GPS records (the straight line between them). Parking, and waiting for a fare,
  are left out on both sides; stops at lights inside a moving interval are not.
- **Summary** (:func:`plant_summary`): per run and per local hour of the pickup, the median and
  quartiles of each ratio, the rides' speeds, and the moving speeds of both sides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.demand import history

# An interval counts as moving when its mean speed is at least this (3.6 km/h): a parked taxi's
# GPS drifts by a few metres, a taxi in slow traffic covers 30 m in 30 s.
MOVING_MPS = 1.0
# Ride-time ratios over this many traced rides of an hour are reported; fewer give quartiles of
# nothing much, and the hour is left out of the per-hour table.
MIN_RIDES_PER_HOUR = 5

RIDE_COLUMNS = [
    "request_id",
    "hour",
    "sumo_ride_s",
    "trace_ride_s",
    "sumo_ride_km",
    "trace_path_km",
    "time_ratio",
    "distance_ratio",
    "sumo_speed_kmh",
    "trace_speed_kmh",
]

STATES = ("vacant", "occupied")


def ride_table(requests: pd.DataFrame, rides: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per delivered request that has a traced twin (``trace_ride_s`` and
    ``trace_path_km`` columns) and a SUMO ride in ``rides`` (tripinfo's, by person id), with the
    columns of :data:`RIDE_COLUMNS`. Requests without the trace columns give an empty table."""
    needed = {"trace_ride_s", "trace_path_km", "outcome", "pickup_s"}
    if not needed <= set(requests.columns):
        return pd.DataFrame(columns=RIDE_COLUMNS)
    delivered = requests[(requests["outcome"] == "delivered").to_numpy(bool)]
    rows = [
        (rid, rides[rid]) for rid in delivered["request_id"] if "duration_s" in rides.get(rid, {})
    ]
    if not rows:
        return pd.DataFrame(columns=RIDE_COLUMNS)
    ids = [rid for rid, _ in rows]
    sumo_s = np.array([ride["duration_s"] for _, ride in rows], float)
    sumo_km = np.array([ride["route_length_m"] for _, ride in rows], float) / 1000
    traced = delivered.set_index("request_id").loc[ids]
    trace_s = traced["trace_ride_s"].to_numpy(float)
    trace_km = traced["trace_path_km"].to_numpy(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = pd.DataFrame(
            {
                "request_id": ids,
                "hour": (traced["pickup_s"].to_numpy(float) // 3600).astype(np.int64),
                "sumo_ride_s": sumo_s,
                "trace_ride_s": trace_s,
                "sumo_ride_km": sumo_km,
                "trace_path_km": trace_km,
                "time_ratio": np.where(trace_s > 0, sumo_s / trace_s, np.nan),
                "distance_ratio": np.where(trace_km > 0, sumo_km / trace_km, np.nan),
                "sumo_speed_kmh": np.where(sumo_s > 0, sumo_km / sumo_s * 3600, np.nan),
                "trace_speed_kmh": np.where(trace_s > 0, trace_km / trace_s * 3600, np.nan),
            }
        )
    return out


@dataclass
class MovingSpeed:
    """Moving distance and time per state and local hour, added up over intervals."""

    metres: dict[tuple[str, int], float] = field(default_factory=dict)
    seconds: dict[tuple[str, int], float] = field(default_factory=dict)

    def add(
        self,
        state: str,
        start_s: np.ndarray,
        distance_m: np.ndarray,
        duration_s: np.ndarray,
    ) -> None:
        """Add the intervals that moved (mean speed >= :data:`MOVING_MPS`) to their start's
        local hour (``start_s`` in seconds since local midnight)."""
        start_s, distance_m, duration_s = (
            np.asarray(a, float) for a in (start_s, distance_m, duration_s)
        )
        moving = (duration_s > 0) & (distance_m >= MOVING_MPS * duration_s)
        if not moving.any():
            return
        hours = (start_s[moving] // 3600).astype(np.int64)
        metres = np.bincount(hours - hours.min(), distance_m[moving])
        seconds = np.bincount(hours - hours.min(), duration_s[moving])
        for offset in np.flatnonzero(seconds):
            key = (state, int(hours.min() + offset))
            self.metres[key] = self.metres.get(key, 0.0) + float(metres[offset])
            self.seconds[key] = self.seconds.get(key, 0.0) + float(seconds[offset])

    def kmh(self, state: str, hour: int | None = None) -> float:
        """The moving speed of ``state`` in km/h, over all hours or in one; NaN without data."""
        keys = [k for k in self.seconds if k[0] == state and (hour is None or k[1] == hour)]
        seconds = sum(self.seconds[k] for k in keys)
        return sum(self.metres[k] for k in keys) / seconds * 3.6 if seconds > 0 else float("nan")

    def hours(self) -> list[int]:
        return sorted({hour for _, hour in self.seconds})


def traced_moving_speed(
    records: pd.DataFrame,
    midnight_unix_s: int,
    begin_s: float,
    end_s: float,
    inside: np.ndarray,
    gap_s: float,
) -> MovingSpeed:
    """The traced cabs' moving speeds in a window: every pair of consecutive records of one cab
    in the same state, both in the window and inside the network's area (``inside``, one flag
    per record), at most ``gap_s`` apart, measured along the straight line between them.
    ``records`` is sorted by taxi then time, as :mod:`rhcsumo.demand.traces` gives it."""
    out = MovingSpeed()
    if len(records) < 2:
        return out
    # per pair: 0 across two cabs and over gaps (history.pair_values_per_record)
    km, dt = (v[:-1] for v in history.pair_values_per_record(records, gap_s, ("straight_km", "dt")))
    t = records["time"].to_numpy().astype(float) - midnight_unix_s
    occupied = records["occupied"].to_numpy()
    inside = np.asarray(inside, bool)
    pair = (
        (dt > 0)
        & (occupied[1:] == occupied[:-1])
        & inside[1:]
        & inside[:-1]
        & (t[:-1] >= begin_s)
        & (t[1:] <= end_s)
    )
    metres = 1000 * km
    for code, state in enumerate(STATES):
        mine = pair & (occupied[:-1] == code)
        out.add(state, t[:-1][mine], metres[mine], dt[mine])
    return out


def quartiles(values: np.ndarray) -> dict[str, float]:
    """p25, p50 and p75 of the finite values (NaN for none)."""
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"p25": float("nan"), "p50": float("nan"), "p75": float("nan")}
    p25, p50, p75 = np.percentile(values, [25, 50, 75])
    return {"p25": float(p25), "p50": float(p50), "p75": float(p75)}


def ride_figures(rides: pd.DataFrame) -> dict[str, Any]:
    """Of rides (:data:`RIDE_COLUMNS`): their number, the quartiles of the ride-time and
    ride-distance ratios, and the median ride speed in SUMO and in the traces."""
    return {
        "rides": len(rides),
        "time_ratio": quartiles(rides["time_ratio"].to_numpy(float)),
        "distance_ratio": quartiles(rides["distance_ratio"].to_numpy(float)),
        "ride_speed_kmh": quartiles(rides["sumo_speed_kmh"].to_numpy(float))["p50"],
        "trace_ride_speed_kmh": quartiles(rides["trace_speed_kmh"].to_numpy(float))["p50"],
    }


def _ride_figures(rides: pd.DataFrame) -> dict[str, float]:
    """:func:`ride_figures` as the flat keys of the summary."""
    fig = ride_figures(rides)
    out: dict[str, float] = {"rides": fig["rides"]}
    for name, key in (("ride_time_ratio", "time_ratio"), ("ride_distance_ratio", "distance_ratio")):
        out.update({f"{name}_{k}": v for k, v in fig[key].items()})
    out["ride_speed_kmh_p50"] = fig["ride_speed_kmh"]
    out["trace_ride_speed_kmh_p50"] = fig["trace_ride_speed_kmh"]
    return out


def _moving_figures(
    sumo: MovingSpeed | None, traced: MovingSpeed | None, hour: int | None = None
) -> dict[str, float]:
    """``{side}_{state}_moving_kmh`` of both sides, over all hours or in one (NaN without)."""
    return {
        f"{side}_{state}_moving_kmh": moving.kmh(state, hour) if moving is not None else math.nan
        for side, moving in (("sumo", sumo), ("trace", traced))
        for state in STATES
    }


def plant_summary(
    rides: pd.DataFrame,
    sumo_moving: MovingSpeed | None,
    traced_moving: MovingSpeed | None,
) -> dict[str, Any]:
    """The plant check of a run: flat ``plant_*`` keys over the whole run, and ``plant_by_hour``
    (local hour -> the same figures, for hours with at least :data:`MIN_RIDES_PER_HOUR` rides
    or with moving speeds). Empty when the run has no traced twin (no trace demand)."""
    if rides.empty and traced_moving is None:
        return {}
    out: dict[str, Any] = {f"plant_{k}": v for k, v in _ride_figures(rides).items()}
    out.update({f"plant_{k}": v for k, v in _moving_figures(sumo_moving, traced_moving).items()})
    hours = set(rides["hour"].astype(int)) if not rides.empty else set()
    for moving in (sumo_moving, traced_moving):
        if moving is not None:
            hours |= set(moving.hours())
    by_hour: dict[str, dict[str, float]] = {}
    for hour in sorted(hours):
        mine = rides[rides["hour"] == hour] if not rides.empty else rides
        figures: dict[str, float] = {}
        if len(mine) >= MIN_RIDES_PER_HOUR:
            figures.update(_ride_figures(mine))
        else:
            figures["rides"] = len(mine)
        figures.update(_moving_figures(sumo_moving, traced_moving, hour))
        by_hour[f"{hour:02d}"] = figures
    out["plant_by_hour"] = by_hour
    return out


class TickMoving:
    """SUMO's side of the moving speeds, from the fleet at consecutive matching ticks: a taxi
    vacant (or occupied) at both ticks moved the odometer's increase in the tick's time."""

    def __init__(self) -> None:
        self.speed = MovingSpeed()
        self._prev: tuple[float, np.ndarray, np.ndarray] | None = None

    def tick(
        self, now_s: float, state: np.ndarray, odometer_m: np.ndarray, vacant: int, occupied: int
    ) -> None:
        """Record the interval since the previous tick. ``vacant`` and ``occupied`` are the
        state codes (an occupied taxi's code is ``occupied`` or larger)."""
        state = np.asarray(state)
        odometer_m = np.asarray(odometer_m, float)
        if self._prev is not None:
            start, prev_state, prev_odometer = self._prev
            dt = now_s - start
            if dt > 0:
                delta = odometer_m - prev_odometer
                for name, same in (
                    ("vacant", (prev_state == vacant) & (state == vacant)),
                    ("occupied", (prev_state >= occupied) & (state >= occupied)),
                ):
                    if same.any():
                        n = int(same.sum())
                        self.speed.add(name, np.full(n, start), delta[same], np.full(n, dt))
        self._prev = (float(now_s), state.copy(), odometer_m.copy())
