"""One replayed day of one method, and the traces' own record of it (pure given the inputs).

The loop runs every ``replay.step_s`` from the window's start: shifts start and end as the
traces say, the plant advances (legs end, trips end), and on every t2 tick the controller
plans: the RHC kinds through :class:`~rhcsumo.control.rhc.planner.RhcPlanner`, the same step as
in the SUMO loop, on the real positions of the vacant taxis inside the regions (GPS), the busy
taxis' count and the forecast; ``nearest`` sends nobody. Then the requests that appeared are
opened, those older than ``max_wait_s`` that no taxi has taken are unserved, and the free
vacant taxis are matched (:func:`~rhcsumo.replay.plant.match_in_regions`).

Each t2 tick records the supply per region of the plan (the RHC's rounded X^1; else the vacant
taxis as they are) and of the realised vacant taxis (as they are at the tick, before its
orders: what the previous orders produced), and the forecast r^1 they are both held to.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.dispatchers import RHC_KINDS, RhcDispatcherConfig, dispatcher_label
from rhcsumo.control.rhc.bookkeeping import ForecastDemand
from rhcsumo.control.rhc.planner import RhcPlanner
from rhcsumo.output.metrics import supply_demand_mismatch
from rhcsumo.replay.day import ReplayDay, trace_states
from rhcsumo.replay.plant import (
    LEG_KINDS,
    OCCUPIED,
    TO_PICKUP,
    VACANT,
    ReplayPlant,
    match_in_regions,
)

_EPS = 1e-6


@dataclass(frozen=True)
class DayResult:
    """A method's tables and summary for one day."""

    label: str
    date: str
    tables: dict[str, pd.DataFrame]
    summary: dict[str, Any]


def draw_station_points(
    rng: np.random.Generator, partition: Any, box, taxis: int, tries: int = 200
) -> np.ndarray:
    """(taxis, n, 2) lon/lat of each taxi's station in every region, uniform in the region
    (the paper: "we randomly pick up a station position ... from the uniform distribution"):
    points uniform in the box, kept in the region they fall in. A region no draw reaches gets
    its centre."""
    n = partition.n
    out = np.full((taxis, n, 2), np.nan)
    lon_min, lat_min, lon_max, lat_max = box
    need = np.ones((taxis, n), dtype=bool)
    for _ in range(tries):
        if not need.any():
            break
        m = max(4 * n * taxis, 1024)
        pts = np.column_stack([rng.uniform(lon_min, lon_max, m), rng.uniform(lat_min, lat_max, m)])
        region = partition.region_of(pts, clip=False)
        for j in np.flatnonzero(need.any(axis=0)):
            cand = pts[region == j]
            rows = np.flatnonzero(need[:, j])[: len(cand)]
            out[rows, j] = cand[: rows.size]
            need[rows, j] = False
    if need.any():
        centres = partition.centres()
        for i, j in zip(*np.nonzero(need), strict=True):
            out[i, j] = centres[j]
    return out


def _mismatch(supply: np.ndarray, r1: np.ndarray | None) -> float:
    return float("nan") if r1 is None else supply_demand_mismatch(supply, r1)


class _Ticks:
    """The t2 ticks' records: a row per tick and a row per tick and region."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[dict[str, Any]] = []
        self.regions: list[tuple] = []

    def add(self, t, n_vacant, n_o, planned, realised, r1) -> None:
        self.rows.append(
            {
                "time_s": float(t),
                "N": int(n_vacant),
                "n_occupied": int(n_o),
                "mismatch_plan": _mismatch(planned, r1),
                "mismatch_realised": _mismatch(realised, r1),
            }
        )
        r = np.full(self.n, np.nan) if r1 is None else r1
        for j in range(self.n):
            self.regions.append((float(t), j, float(planned[j]), float(realised[j]), float(r[j])))

    def tables(self) -> dict[str, pd.DataFrame]:
        regions = pd.DataFrame(
            self.regions,
            columns=["time_s", "region", "plan_supply", "realised_supply", "predicted"],
        )
        return {"ticks": pd.DataFrame(self.rows), "regions": regions}


def idle_by_hour(legs: pd.DataFrame, begin_s: float, end_s: float) -> pd.DataFrame:
    """Idle degrees and km per hour of the day and leg kind, each leg spread over the hours it
    overlaps in proportion to its time (a leg of no duration counts at its start)."""
    hours = np.arange(int(begin_s // 3600), int(np.ceil(end_s / 3600)))
    out = {"hour": hours}
    for unit in ("deg", "km"):
        for kind in LEG_KINDS:
            out[f"{kind}_{unit}"] = np.zeros(hours.size)
    for leg in legs.itertuples(index=False):
        span = leg.end_s - leg.start_s
        lo, hi = hours * 3600.0, hours * 3600.0 + 3600
        if span <= 0:
            share = ((leg.start_s >= lo) & (leg.start_s < hi)).astype(float)
        else:
            share = np.clip(np.minimum(hi, leg.end_s) - np.maximum(lo, leg.start_s), 0, None) / span
        for unit in ("deg", "km"):
            out[f"{leg.kind}_{unit}"] += share * getattr(leg, unit)
    frame = pd.DataFrame(out)
    for unit in ("deg", "km"):
        frame[f"idle_{unit}"] = frame[[f"{k}_{unit}" for k in LEG_KINDS]].sum(axis=1)
    return frame


def _plan_ticks(day: ReplayDay, period_s: float) -> np.ndarray:
    first = np.ceil(day.begin_s / period_s - _EPS) * period_s
    return np.arange(first, day.end_s - _EPS, period_s)


def replay_method(
    scenario: Any,
    cfg: Any,
    day: ReplayDay,
    partition: Any,
    forecast: Any,
    true_C: np.ndarray | None = None,
) -> DayResult:
    """Replay one day with the method ``cfg`` (not ``historical``)."""
    started = time.perf_counter()
    label = dispatcher_label(cfg)
    rep, t2 = scenario.replay, float(scenario.dispatch.period_s)
    box = tuple(partition_box(partition))
    n, K = partition.n, len(day.cabs)

    def region_of(p: np.ndarray) -> np.ndarray:
        return partition.region_of(p, clip=False)

    plant = ReplayPlant(K, region_of, box, rep.speed_kmh, rep.return_home_beyond_km)
    rng = np.random.default_rng([rep.seed, 3])
    planner = None
    if cfg.kind in RHC_KINDS:
        assert isinstance(cfg, RhcDispatcherConfig)
        if forecast is None:
            raise ValueError(f"{label} needs a demand forecast")
        alpha, beta = scenario.rhc_units(cfg)
        shifts0 = day.shifts.drop_duplicates("taxi").set_index("taxi").reindex(range(K))
        start_xy = shifts0[["lon", "lat"]].to_numpy(dtype=float)
        planner = RhcPlanner(
            cfg.kind,
            forecast,
            true_C if cfg.kind == "rhc-oracle" else forecast.C,
            t2,
            draw_station_points(rng, partition, box, K),
            np.nan_to_num(start_xy, nan=np.nanmean(start_xy, axis=0)),
            region_of,
            alpha,
            beta,
            cfg.horizon_steps,
            solver=cfg.solver,
            method=cfg.method,
            time_budget_s=cfg.time_budget_s,
            label=label,
            unit="deg",
            unit_scale=1.0,
            raw_unit="deg",
        )
    across = getattr(cfg, "match_across_regions", True)
    demand = ForecastDemand(forecast, t2) if forecast is not None else None
    ticks = _Ticks(n)
    numbered = day.shifts.assign(shift=np.arange(len(day.shifts)))
    shifts = numbered.sort_values("from_s", kind="stable").reset_index(drop=True)
    ends = numbered.sort_values("to_s", kind="stable").reset_index(drop=True)
    req = day.requests
    r_time = req["time_s"].to_numpy()
    r_xy = req[["lon", "lat"]].to_numpy()
    r_region = req["region"].to_numpy()
    r_dest = req[["dest_lon", "dest_lat"]].to_numpy()
    r_trip = req["duration_s"].to_numpy()
    unserved_at = np.full(len(req), np.nan)
    assigned_at = np.full(len(req), np.nan)
    crossed = np.zeros(len(req), dtype=bool)
    open_ids: list[int] = []
    plan_at = set(np.round(_plan_ticks(day, t2), 6))
    si = ei = nxt = 0
    current = np.full(K, -1)  # the shift each taxi is on
    steps = np.arange(day.begin_s, day.end_s + _EPS, rep.step_s)
    for t in steps:
        plant.advance(t)  # what happened up to now first: a trip may end as a shift starts
        while si < len(shifts) and shifts.at[si, "from_s"] <= t + _EPS:
            s = shifts.iloc[si]
            taxi = int(s.taxi)
            plant.enter(
                taxi,
                float(s.from_s),
                (s.lon, s.lat),
                bool(s.occupied),
                float(s.busy_until_s),
                (s.busy_lon, s.busy_lat),
            )
            current[taxi] = int(s["shift"])
            if planner is not None and not planner.realtime:  # a taxi signing on is located
                planner.believed_xy[taxi] = (s.lon, s.lat)
            si += 1
        while ei < len(ends) and ends.at[ei, "to_s"] < t - _EPS:
            taxi = int(ends.at[ei, "taxi"])
            if current[taxi] == int(ends.at[ei, "shift"]):  # not a shift already followed
                plant.end_shift(taxi)
            ei += 1
        plant.leave(t)
        if t >= day.end_s - _EPS:
            break
        pos = plant.positions(t)
        if round(t, 6) in plan_at:
            in_region = region_of(pos)
            vacant = np.flatnonzero((plant.state == VACANT) & plant.in_service & (in_region >= 0))
            n_o = int(np.sum(np.isin(plant.state, (TO_PICKUP, OCCUPIED))))
            realised = np.bincount(in_region[vacant], minlength=n).astype(float)
            r1 = demand.steps(t, n_o, 1)[0] if demand is not None else None
            planned = realised
            if planner is not None:
                if not planner.realtime:  # believed outside every region: located again
                    lost = vacant[region_of(planner.believed_xy[vacant]) < 0]
                    planner.believed_xy[lost] = pos[lost]
                step = planner.step(t, vacant, pos[vacant], n_o)
                planned = planner.planned_supply
                if step.target is not None:
                    _follow(plant, t, vacant, step, region_of)
            ticks.add(t, vacant.size, n_o, planned, realised, r1)
        while nxt < len(req) and r_time[nxt] <= t + _EPS:
            open_ids.append(nxt)
            nxt += 1
        still = []
        for j in open_ids:
            if t - r_time[j] > rep.max_wait_s:
                unserved_at[j] = t
            else:
                still.append(j)
        open_ids = still
        free = plant.free()
        if open_ids and free.size:
            ids = np.asarray(open_ids)
            free_region = region_of(plant.pos[free])
            pairs = match_in_regions(plant.pos[free], free_region, r_xy[ids], r_region[ids], across)
            taken = set()
            for ti, rj, cross in pairs:
                j = int(ids[rj])
                plant.assign(int(free[ti]), float(t), j, r_xy[j], r_trip[j], r_dest[j], cross)
                assigned_at[j], crossed[j] = t, cross
                taken.add(j)
            open_ids = [j for j in open_ids if j not in taken]
    plant.finish(day.end_s)
    legs = plant.legs_table()
    pickup_s = np.full(len(req), np.nan)
    taxi_of = np.full(len(req), -1)
    for j, taxi, when in plant.pickups:
        pickup_s[j], taxi_of[j] = when, taxi
    requests = req[["request_id", "time_s", "region"]].copy()
    requests["assigned_s"] = assigned_at
    requests["pickup_s"] = pickup_s
    requests["wait_s"] = pickup_s - requests["time_s"].to_numpy()
    requests["unserved_s"] = unserved_at
    requests["across"] = crossed
    requests["taxi"] = taxi_of
    tables = {
        **ticks.tables(),
        "legs": legs,
        "requests": requests,
        "idle_by_hour": idle_by_hour(legs, day.begin_s, day.end_s),
    }
    both = (legs["from_region"] >= 0) & (legs["to_region"] >= 0)
    summary = _summary(tables, day, float(legs.loc[both, "deg"].sum()))
    summary["wall_time_s"] = time.perf_counter() - started
    if planner is not None:
        summary.update(planner.summary())
        tables["rhc_steps"] = pd.DataFrame(planner.rows)
    return DayResult(label, day.date, tables, summary)


def _follow(plant: ReplayPlant, t: float, vacant: np.ndarray, step: Any, region_of) -> None:
    """The plan's orders: a taxi whose region changes is sent to its station there; a taxi the
    plan keeps in its region that is still driving to another (an earlier order, a return) stops
    where it is, so that the plan's supply is where the taxis go."""
    moving = set(step.move.tolist())
    for i, taxi in enumerate(vacant):
        if i in moving:
            plant.send(int(taxi), float(t), step.W[i, step.target[i]])
        elif plant.under_way(int(taxi)) and (
            region_of(plant.leg_to[taxi][None, :])[0] != step.target[i]
        ):
            plant.stop(int(taxi), float(t))


def historical_method(
    scenario: Any, records: pd.DataFrame, day: ReplayDay, partition: Any, forecast: Any
) -> DayResult:
    """The traces' own record of the day (the paper's "no dispatch"): their vacant taxis per
    region at every t2 tick, their busy taxis, and their vacant driving."""
    started = time.perf_counter()
    t2 = float(scenario.dispatch.period_s)
    n = partition.n
    plan_ticks = _plan_ticks(day, t2)
    vacant_xy, busy = trace_states(records, day.date, plan_ticks, scenario.history.gap_s)
    demand = ForecastDemand(forecast, t2) if forecast is not None else None
    ticks = _Ticks(n)
    for t, xy, n_o in zip(plan_ticks, vacant_xy, busy, strict=True):
        region = partition.region_of(xy, clip=False) if len(xy) else np.zeros(0, np.int64)
        supply = np.bincount(region[region >= 0], minlength=n).astype(float)
        r1 = demand.steps(t, int(n_o), 1)[0] if demand is not None else None
        ticks.add(t, int((region >= 0).sum()), int(n_o), supply, supply, r1)
    pairs = day.vacant_pairs
    hours = np.arange(int(day.begin_s // 3600), int(np.ceil(day.end_s / 3600)))
    hour = (pairs["time_s"].to_numpy() // 3600).astype(int)
    by_hour = pd.DataFrame({"hour": hours})
    for unit in ("deg", "km"):
        sums = np.bincount(hour - hours[0], weights=pairs[unit].to_numpy(), minlength=hours.size)
        by_hour[f"idle_{unit}"] = sums[: hours.size]
    tables = {**ticks.tables(), "idle_by_hour": by_hour}
    inside = pairs.loc[pairs["inside"].to_numpy(bool), "deg"].sum()  # both records in regions
    summary = _summary(tables, day, float(inside))
    summary["wall_time_s"] = time.perf_counter() - started
    return DayResult("historical", day.date, tables, summary)


def _summary(tables: dict[str, pd.DataFrame], day: ReplayDay, inside: float) -> dict[str, Any]:
    """``inside``: the idle degrees driven with both ends inside the regions."""
    ticks, by_hour = tables["ticks"], tables["idle_by_hour"]
    slots = max(len(ticks), 1)
    out: dict[str, Any] = {
        "date": day.date,
        "ticks": len(ticks),
        "idle_deg": float(by_hour["idle_deg"].sum()),
        "idle_km": float(by_hour["idle_km"].sum()),
        "idle_deg_per_slot": float(by_hour["idle_deg"].sum() / slots),
        "idle_deg_per_hour": float(by_hour["idle_deg"].sum() / max(len(by_hour), 1)),
        # driving inside the regions only (the traces' cabs also drive around the airport)
        "idle_deg_inside": inside,
        "idle_deg_inside_per_slot": inside / slots,
        "mismatch_plan_mean": float(ticks["mismatch_plan"].mean()) if len(ticks) else np.nan,
        "mismatch_realised_mean": float(ticks["mismatch_realised"].mean())
        if len(ticks)
        else np.nan,
        "vacant_mean": float(ticks["N"].mean()) if len(ticks) else np.nan,
        "taxis": len(day.cabs),
        **{f"inputs_{k}": v for k, v in day.counts.items()},
    }
    for kind in LEG_KINDS:
        for unit in ("deg", "km"):
            col = f"{kind}_{unit}"
            if col in by_hour:
                out[col] = float(by_hour[col].sum())
    requests = tables.get("requests")
    if requests is not None:
        served = requests["pickup_s"].notna()
        out.update(
            {
                "requests": len(requests),
                "served": int(served.sum()),
                "unserved": int(requests["unserved_s"].notna().sum()),
                "service_rate": float(served.mean()) if len(requests) else np.nan,
                "wait_mean_s": float(requests.loc[served, "wait_s"].mean()),
                "pickups_across_regions": int((requests["across"] & served).sum()),
            }
        )
    return out


def partition_box(partition: Any) -> tuple[float, float, float, float]:
    """The lon/lat box of a partition: a grid's own, else the box around its centres' regions
    as ``to_dict`` gives it (``bbox``)."""
    d = partition.to_dict()
    if d.get("kind") == "grid":
        return (d["xmin"], d["ymin"], d["xmax"], d["ymax"])
    if "bbox" in d:
        return tuple(d["bbox"])
    c = np.asarray(partition.centres())
    return (c[:, 0].min(), c[:, 1].min(), c[:, 0].max(), c[:, 1].max())
