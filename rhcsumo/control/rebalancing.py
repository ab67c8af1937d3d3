"""``mcf``: min-cost-flow rebalancing toward the forecast demand, the AMoD literature's baseline.

Pavone et al. (2012, "Robotic load balancing for mobility-on-demand systems") rebalance vacant
vehicles by a min-cost flow between regions; MATSim DRT's ``MinCostFlowRebalancing`` and AMoDeus'
feedforward LP do the same toward a demand-based target. Here, every ``dispatch.period_s``:

1. the vacant taxis are counted per region, v_j;
2. the target is the vacant fleet split by the forecast requests of the coming period (the
   RHC's r^1): v*_j = V r^1_j / R^1, made integral by largest remainders
   (:func:`desired_counts`);
3. an integral min-cost flow moves the surplus max(v - v*, 0) to the deficits at the least
   total distance between the regions' mean stations, on pairs at most ``max_move_m`` apart;
   what cannot move within that stays (:func:`rebalancing_flows`);
4. in each region the taxis that leave, and where each goes, are the assignment of least total
   distance from the taxis to their stations in the target regions (:func:`choose_taxis`).

The functions are pure over arrays; :class:`McfDispatcher` turns them into orders. Matching is
the RHC's (in-region nearest first), so the two differ only in how they rebalance.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from ortools.graph.python import min_cost_flow

from rhcsumo.control.dispatcher import (
    Assignment,
    BaseDispatcher,
    DispatchContext,
    OpenRequest,
    Reposition,
    match_in_region_first,
)
from rhcsumo.control.rhc.bookkeeping import ForecastDemand, draw_stations
from rhcsumo.control.rhc.scalable import region_distances
from rhcsumo.errors import SolveError
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot

# Distances are integers in the flow: millimetres.
_PER_M = 1000


def desired_counts(total: int, weights: np.ndarray) -> np.ndarray:
    """``total`` split in proportion to ``weights`` (>= 0, not all 0) by largest remainders: the
    integers closest to total w_j / sum(w) that add up to ``total`` (ties: lower index)."""
    weights = np.asarray(weights, dtype=float)
    exact = total * weights / weights.sum()
    out = np.floor(exact).astype(np.int64)
    short = total - int(out.sum())
    if short > 0:
        order = np.argsort(-(exact - out), kind="stable")
        out[order[:short]] += 1
    return out


def rebalancing_flows(
    counts: np.ndarray, desired: np.ndarray, D: np.ndarray, max_move_m: float | None = None
) -> np.ndarray:
    """(n, n) integer flows F (F_lm taxis from l to m) moving each region's surplus
    ``counts - desired`` to the deficits at the least total distance ``sum D_lm F_lm``, on pairs
    with D_lm <= ``max_move_m``; a surplus that no allowed deficit can take stays."""
    counts, desired = np.asarray(counts, np.int64), np.asarray(desired, np.int64)
    n = counts.size
    surplus, deficit = np.maximum(counts - desired, 0), np.maximum(desired - counts, 0)
    F = np.zeros((n, n), np.int64)
    senders, takers = np.flatnonzero(surplus), np.flatnonzero(deficit)
    if senders.size == 0 or takers.size == 0:
        return F
    tail, head = np.meshgrid(senders, takers, indexing="ij")
    tail, head = tail.ravel(), head.ravel()
    if max_move_m is not None:
        keep = D[tail, head] <= max_move_m
        tail, head = tail[keep], head[keep]
    # nodes: regions 0..n-1 and a sink n; staying costs more than any move
    stay_cost = int(np.ceil(D.max() * _PER_M)) + 1 if tail.size else 1
    total = int(surplus.sum())
    tails = np.concatenate([tail, takers, senders])
    heads = np.concatenate([head, np.full(takers.size + senders.size, n)])
    caps = np.concatenate([np.full(tail.size, total), deficit[takers], surplus[senders]])
    costs = np.concatenate(
        [
            np.rint(D[tail, head] * _PER_M).astype(np.int64),
            np.zeros(takers.size, np.int64),
            np.full(senders.size, stay_cost, np.int64),
        ]
    )
    flow = min_cost_flow.SimpleMinCostFlow()
    arcs = flow.add_arcs_with_capacity_and_unit_cost(
        tails.astype(np.int64), heads.astype(np.int64), caps.astype(np.int64), costs
    )
    supplies = np.zeros(n + 1, np.int64)
    supplies[senders] = surplus[senders]
    supplies[n] = -total
    flow.set_nodes_supplies(np.arange(n + 1, dtype=np.int64), supplies)
    status = flow.solve()
    if status != flow.OPTIMAL:
        raise SolveError(f"the rebalancing flow ended with status {status!r}")
    moved = flow.flows(arcs[: tail.size])
    np.add.at(F, (tail, head), moved)
    return F


def choose_taxis(F: np.ndarray, region: np.ndarray, cost: np.ndarray) -> list[tuple[int, int]]:
    """Which taxis make the flows ``F``: ``(taxi index, target region)`` pairs. ``region`` (N,)
    is each taxi's region (-1: outside, never moved) and ``cost`` (N, n) the distance of each
    taxi to its station in each region; per source region the taxis and their targets are the
    assignment of least total distance (a min-cost flow; the others stay)."""
    n = cost.shape[1]
    leaving = F.sum(axis=1)
    taxis = np.flatnonzero((region >= 0) & (leaving[np.maximum(region, 0)] > 0))
    if taxis.size == 0:
        return []
    # nodes: taxis 0..k-1, then (source region, target) slots, then the sink
    k = taxis.size
    pairs = np.argwhere(F > 0)  # (slots, 2): source, target
    slot_of = {(int(src), int(m)): s for s, (src, m) in enumerate(pairs)}
    stay_slot = {int(src): len(pairs) + i for i, src in enumerate(np.unique(region[taxis]))}
    slots = len(pairs) + len(stay_slot)
    sink = k + slots
    tails, heads, costs = [], [], []
    for a, i in enumerate(taxis):
        src = int(region[i])
        for m in np.flatnonzero(F[src]):
            tails.append(a)
            heads.append(k + slot_of[(src, int(m))])
            costs.append(int(np.rint(cost[i, m] * _PER_M)))
        tails.append(a)
        heads.append(k + stay_slot[src])
        costs.append(0)
    taxi_arcs = len(tails)
    caps = [1] * taxi_arcs
    for (src, m), s in slot_of.items():
        tails.append(k + s)
        heads.append(sink)
        caps.append(int(F[src, m]))
        costs.append(0)
    here = np.bincount(region[taxis], minlength=n)
    for src, s in stay_slot.items():
        tails.append(k + s)
        heads.append(sink)
        caps.append(int(here[src] - leaving[src]))
        costs.append(0)
    flow = min_cost_flow.SimpleMinCostFlow()
    flow.add_arcs_with_capacity_and_unit_cost(
        np.array(tails, np.int64),
        np.array(heads, np.int64),
        np.array(caps, np.int64),
        np.array(costs, np.int64),
    )
    supplies = np.zeros(sink + 1, np.int64)
    supplies[:k] = 1
    supplies[sink] = -k
    flow.set_nodes_supplies(np.arange(sink + 1, dtype=np.int64), supplies)
    status = flow.solve()
    if status != flow.OPTIMAL:
        raise SolveError(f"the taxi choice ended with status {status!r}")
    used = flow.flows(np.arange(taxi_arcs, dtype=np.int64))
    target_of_slot = {s: int(m) for (src, m), s in slot_of.items()}
    out = []
    for arc in np.flatnonzero(used > 0):
        slot = heads[arc] - k
        if slot in target_of_slot:
            out.append((int(taxis[tails[arc]]), target_of_slot[slot]))
    return sorted(out)


class McfDispatcher(BaseDispatcher):
    """``mcf`` (module docstring). Each dispatch step is a row of ``mcf_steps``: the vacant
    taxis per region, the target, the forecast r^1 and what was moved."""

    def __init__(
        self, context: DispatchContext, max_move_m: float | None, across: bool = True
    ) -> None:
        super().__init__(context)
        if context.forecast is None:
            raise ValueError("mcf needs a demand forecast (the learned model or Poisson rates)")
        self.max_move_m = max_move_m
        self.across = across
        self.period_s = float(context.dispatch_period_s)
        self.demand = ForecastDemand(context.forecast, self.period_s)
        taxis = len(context.taxi_ids)
        self.stations = draw_stations(context.rng(3), context.region_edges, context.edge_xy, taxis)
        self.station_xy = context.edge_xy[self.stations]  # (taxis, n, 2)
        self.D = region_distances(self.station_xy)
        self.rows: list[dict[str, Any]] = []

    @classmethod
    def from_config(cls, cfg: Any, context: DispatchContext) -> McfDispatcher:
        return cls(context, cfg.max_move_m, cfg.match_across_regions)

    def plan(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest] | None = None
    ) -> list[Reposition]:
        g = self.context
        vacant = np.flatnonzero(fleet.state == TaxiState.VACANT)
        xy = fleet.xy[vacant]
        region = g.partition.region_of(xy) if vacant.size else np.zeros(0, np.int64)
        n = g.n_regions
        counts = np.bincount(region[region >= 0], minlength=n)
        r1 = self.demand.steps(now_s, fleet.busy(), 1)[0]
        row: dict[str, Any] = {
            "time_s": now_s,
            "vacant": int(vacant.size),
            "vacant_by_region": counts.tolist(),
            "predicted_requests": np.round(r1, 3).tolist(),
        }
        if counts.sum() == 0 or r1.sum() <= 0:
            self.rows.append({**row, "status": "skipped: no vacant taxi or no predicted demand"})
            return []
        desired = desired_counts(int(counts.sum()), r1)
        F = rebalancing_flows(counts, desired, self.D, self.max_move_m)
        cost = np.abs(self.station_xy[vacant] - xy[:, None, :]).sum(axis=2)
        moves = choose_taxis(F, region, cost)
        orders = []
        sent_m = 0.0
        for i, m in moves:
            edge = self.stations[vacant[i], m]
            orders.append(
                Reposition(fleet.ids[vacant[i]], g.edge_ids[edge], float(g.edge_length_m[edge] / 2))
            )
            sent_m += float(cost[i, m])
        self.rows.append(
            {
                **row,
                "status": "solved",
                "desired_by_region": desired.tolist(),
                "moved": len(orders),
                "sent_km": sent_m / 1000.0,
            }
        )
        return orders

    def match(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        open_requests: list[OpenRequest],
        repositioned: set[str],
    ) -> list[Assignment]:
        return match_in_region_first(self.context, fleet, open_requests, repositioned, self.across)

    def tables(self) -> dict[str, pd.DataFrame]:
        return {"mcf_steps": pd.DataFrame(self.rows)}

    def summary(self) -> dict[str, Any]:
        solved = [r for r in self.rows if r.get("status") == "solved"]
        return {
            "mcf_steps": len(self.rows),
            "mcf_moved_total": int(sum(r["moved"] for r in solved)),
            "mcf_sent_km": float(sum(r["sent_km"] for r in solved)),
        }
