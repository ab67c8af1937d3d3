"""The recorder of one run: what the loop saw, as rows that become the run's tables.

- distances: every step, each taxi's odometer increase is charged to the state it was in
  (vacant, to pickup, occupied), so that idle and occupied kilometres add up per taxi;
- ``steps``: a row per matching tick (fleet states, open and assigned requests, totals);
- ``slots``: per dispatch slot and region the supply in each of its forms (at the slot's first
  step, the plan's, right after the orders, the time average over the matching ticks), the
  forecast r^1 and the realised requests, and the slot's mismatch in each form
  (:func:`~rhcsumo.output.metrics.slot_table`);
- ``repositions``: each repositioning order and what became of it
  (:mod:`~rhcsumo.output.repositions`, filled in by the loop);
- ``requests``: each request's life cycle (:class:`~rhcsumo.output.tracking.RequestTracker`);
- ``taxis``: each taxi's kilometres by state;
- ``resources``: memory and wall time against simulated time (not deterministic).
"""

from __future__ import annotations

import os
import resource
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.output.metrics import (
    N_TAXI_STATES,
    accumulate_state_distance,
    slot_table,
    state_distance_km,
    tick_mismatch,
)
from rhcsumo.output.plant import TickMoving
from rhcsumo.output.repositions import ORDER_COLUMNS
from rhcsumo.output.tracking import RequestTracker
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot, Reservation

RESOURCE_COLUMNS = ["time_s", "wall_s", "rss_mb", "vehicles_running"]


def current_rss_mb() -> float:
    """This process's resident memory now (Linux ``/proc``; elsewhere its peak so far), in MB;
    libsumo runs in the process, so SUMO's memory is included."""
    try:
        resident_pages = int(Path("/proc/self/statm").read_text().split()[1])
        return resident_pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class Recorder:
    """Rows of one run, kept until :meth:`tables` turns them into DataFrames."""

    def __init__(self, requests: pd.DataFrame, taxi_ids: list[str], start_edges: list[str]) -> None:
        self.requests = requests
        self.taxi_ids = taxi_ids
        self.start_edges = start_edges
        n_taxis = len(taxi_ids)
        self.distance_m = np.zeros((n_taxis, N_TAXI_STATES))
        self.prev_state = np.full(n_taxis, TaxiState.NOT_INSERTED, dtype=np.int8)
        self.prev_odometer = np.zeros(n_taxis)
        self.seen_state = self.prev_state.copy()  # the last snapshot's states, as SUMO said
        self.taxi_index = {taxi: i for i, taxi in enumerate(taxi_ids)}
        self.tracker = RequestTracker(requests["request_id"])
        self.step_rows: list[dict[str, Any]] = []
        self.slot_starts: list[float] = []
        self.slot_vacant: list[np.ndarray] = []
        # per slot index: (plan supply, predicted r^1 or None, vacant N, supply after orders)
        self.plans: dict[int, tuple[np.ndarray, np.ndarray | None, int, np.ndarray]] = {}
        self.tick_slot: list[int] = []
        self.tick_vacant: list[np.ndarray] = []
        self.reposition_orders: pd.DataFrame | None = None  # set by the loop at the end
        self.abandoned_assigned = 0
        self.resource_rows: list[dict[str, float]] = []
        self.abandoned = 0
        # orders refused, by reason: the loop's order gate counts into it (control/gate.py)
        self.refusals: Counter[str] = Counter()
        self.moving = TickMoving()  # the taxis' moving speeds, for the plant check
        self.wall_start = time.perf_counter()

    @property
    def orders_refused(self) -> int:
        return int(sum(self.refusals.values()))

    def state_changed(self, fleet: FleetSnapshot) -> bool:
        """Whether any taxi's state differs from the previous snapshot's."""
        return not np.array_equal(fleet.state, self.seen_state)

    def observe(self, fleet: FleetSnapshot) -> None:
        """Charge each taxi's distance since the previous step to the state it was in."""
        accumulate_state_distance(
            self.distance_m, self.prev_state, self.prev_odometer, fleet.odometer_m
        )

    def advance(self, fleet: FleetSnapshot) -> None:
        """Make ``fleet`` the previous step for the next :meth:`observe`."""
        self.seen_state = fleet.state
        self.prev_state, self.prev_odometer = fleet.state.copy(), fleet.odometer_m

    def dispatched(self, taxi: str) -> None:
        """``taxi`` was just given a reservation: it drives to the pickup from now on. The
        snapshot was taken before the order, so the next step's distance is charged to the
        pickup leg here (else one step of it would count as vacant driving)."""
        self.prev_state[self.taxi_index[taxi]] = TaxiState.TO_PICKUP

    def track(self, now_s: float, reservations: list[Reservation]) -> None:
        self.tracker.update(now_s, reservations)

    def abandon(self, person: str, now_s: float, assigned: bool = False) -> None:
        self.tracker.abandon(person, now_s, assigned)
        self.abandoned += 1
        self.abandoned_assigned += assigned

    def plan(
        self,
        slot: int,
        supply: np.ndarray,
        predicted: np.ndarray | None,
        vacant: int,
        after: np.ndarray,
    ) -> None:
        """The plan tick of ``slot``: the plan's supply per region, the forecast r^1 it is held
        against, the vacant taxis N it had, and the supply right after its orders."""
        if slot >= 0:
            self.plans[slot] = (np.asarray(supply, float), predicted, vacant, np.asarray(after))

    def slot(self, start_s: float, fleet: FleetSnapshot, partition: Any) -> None:
        """The vacant taxis per region at the start of a dispatch slot."""
        vacant = fleet.state == TaxiState.VACANT
        region = partition.region_of(fleet.xy[vacant])
        self.slot_starts.append(start_s)
        self.slot_vacant.append(np.bincount(region[region >= 0], minlength=partition.n))

    def step(
        self,
        now: float,
        fleet: FleetSnapshot,
        n_open: int,
        n_assigned: int,
        n_repositioned: int,
        vehicles_running: int,
        teleports: int,
        in_service_traces: int | None = None,
        slot: int = -1,
        since_plan_s: float = float("nan"),
        vacant_by_region: np.ndarray | None = None,
        under_way: int = 0,
    ) -> None:
        """A matching tick, after its orders: ``vacant_by_region`` are the vacant taxis per
        region then (those just assigned not counted), ``since_plan_s`` the time since the
        slot's plan tick."""
        if vacant_by_region is not None:
            self.tick_slot.append(slot)
            self.tick_vacant.append(np.asarray(vacant_by_region))
        state = fleet.state
        self.moving.tick(now, state, fleet.odometer_m, TaxiState.VACANT, TaxiState.OCCUPIED)
        km = state_distance_km(self.distance_m)
        moving = state >= 0
        self.step_rows.append(
            {
                "time_s": now,
                "vacant": int(np.sum(state == TaxiState.VACANT)),
                "to_pickup": int(np.sum(state == TaxiState.TO_PICKUP)),
                "occupied": int(np.sum(state >= TaxiState.OCCUPIED)),
                "not_inserted": int(np.sum(state == TaxiState.NOT_INSERTED)),
                # in service: in the network, or in service in the traces and about to enter
                "in_service": fleet.in_service(),
                "in_service_traces": in_service_traces if in_service_traces is not None else np.nan,
                "open_requests": n_open,
                "assigned_now": n_assigned,
                "repositioned_now": n_repositioned,
                "served_total": self.tracker.picked_up,
                "delivered_total": self.tracker.delivered,
                "abandoned_total": self.abandoned,
                "slot": slot,
                "since_plan_s": since_plan_s,
                "under_way": under_way,
                "idle_km_total": km["idle_km"],
                "occupied_km_total": km["occupied_km"],
                "taxi_mean_speed_mps": float(fleet.speed_mps[moving].mean())
                if moving.any()
                else 0.0,
                "vehicles_running": vehicles_running,
                "teleports_total": teleports,
            }
        )

    def resources(self, now: float, vehicles_running: int) -> None:
        """Memory and wall time against simulated time (``resources.parquet``): a run whose
        memory grows without bound shows it here long before it fails."""
        self.resource_rows.append(
            {
                "time_s": now,
                "wall_s": time.perf_counter() - self.wall_start,
                "rss_mb": current_rss_mb(),
                "vehicles_running": vehicles_running,
            }
        )

    def tables(self, n_regions: int, dispatch_period_s: float) -> dict[str, pd.DataFrame]:
        vacant = np.array(self.slot_vacant).reshape(-1, n_regions)
        requests = self.requests
        starts = np.asarray(self.slot_starts, dtype=float)
        k = len(starts)
        plan, predicted, after, mean = (np.full((k, n_regions), np.nan) for _ in range(4))
        weight = vacant.sum(axis=1).astype(float)
        for slot, (supply, r1, n_vacant, after_orders) in self.plans.items():
            if slot < k:
                plan[slot], after[slot], weight[slot] = supply, after_orders, n_vacant
                if r1 is not None:
                    predicted[slot] = r1
        tick_slot = np.asarray(self.tick_slot, dtype=np.int64)
        tick_vacant = np.array(self.tick_vacant, dtype=float).reshape(-1, n_regions)
        for slot in range(k):
            mine = tick_slot == slot
            if mine.any():
                mean[slot] = tick_vacant[mine].mean(axis=0)
        slots = slot_table(
            starts,
            vacant,
            requests["time_s"].to_numpy(),
            requests["origin_region"].to_numpy(),
            dispatch_period_s,
            supply={"plan": plan, "after": after, "mean": mean},
            predicted=predicted,
            weight=weight,
        )
        steps = pd.DataFrame(self.step_rows)
        if len(tick_slot) == len(steps) and len(steps):
            # the slots' realised requests, as the slot table counted them
            realised = slots["requests"].to_numpy().reshape(k, n_regions)
            steps["mismatch_realised"] = tick_mismatch(tick_vacant, tick_slot, realised)
            steps["mismatch_predicted"] = tick_mismatch(tick_vacant, tick_slot, predicted)
        taxis = pd.DataFrame(
            {
                "taxi_id": self.taxi_ids,
                "start_edge": self.start_edges,
                "vacant_km": self.distance_m[:, TaxiState.VACANT] / 1000,
                "to_pickup_km": self.distance_m[:, TaxiState.TO_PICKUP] / 1000,
                "occupied_km": self.distance_m[:, TaxiState.OCCUPIED :].sum(axis=1) / 1000,
            }
        )
        taxis["idle_km"] = taxis["vacant_km"] + taxis["to_pickup_km"]
        orders = self.reposition_orders
        if orders is None:
            orders = pd.DataFrame(columns=ORDER_COLUMNS)
        return {
            "steps": steps,
            "slots": slots,
            "repositions": orders,
            "requests": self.tracker.table(requests),
            "taxis": taxis,
            "resources": pd.DataFrame(self.resource_rows, columns=RESOURCE_COLUMNS),
        }
