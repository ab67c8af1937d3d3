"""The loop of one run: the clock ticks, the dispatcher decides, the simulator acts, the
recorder writes it down. It talks to any simulator with the adapter's methods
(:class:`rhcsumo.sim.types.Simulator`: SUMO, or the fake plant of the tests).

What the loop promises every dispatcher:

- **Orders are checked.** Every assignment and reposition passes the order gate
  (:mod:`rhcsumo.control.gate`) before the simulator sees it; a bad order is refused, never
  sent, and counted by reason.
- **Orders are followed.** A taxi sent to a station is not offered to ``match`` until it gets
  there (the paper's assumption that vacant taxis follow the dispatch solution), unless
  ``intercept_repositioning`` (the run's, or the dispatcher's own attribute); either way
  every order's outcome is recorded (:mod:`rhcsumo.output.repositions`).
- **Nobody waits longer than ``max_wait_s`` for a pickup.** A request still not picked up
  after that is abandoned, assigned or not; an assigned taxi is released (SUMO puts it back in
  the idle fleet where it is), and the two cases are counted apart.
- **The plan is measured.** On every plan tick the recorder gets the plan's supply per region
  (an RHC dispatcher's rounded X^1, ``planned_supply``; else the vacant taxis it saw), the
  forecast r^1 the RHC plans on (:class:`~rhcsumo.control.rhc.bookkeeping.ForecastDemand`,
  computed alike for every dispatcher), and the supply right after the orders with the taxis
  under way counted at their targets; on every matching tick the vacant taxis per region.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.control.clock import Clock
from rhcsumo.control.dispatcher import Dispatcher, OpenRequest
from rhcsumo.control.fleet import FleetSchedule
from rhcsumo.control.gate import OrderGate
from rhcsumo.control.guarded import dispatcher_name, guarded_call
from rhcsumo.control.rhc.bookkeeping import ForecastDemand
from rhcsumo.output.recorder import Recorder
from rhcsumo.output.repositions import RepositionTracker
from rhcsumo.sim.states import ReservationState, TaxiState
from rhcsumo.sim.types import FleetSnapshot, Simulator

_NOT_PICKED_UP = ReservationState.NEW | ReservationState.RETRIEVED | ReservationState.ASSIGNED

_EPS = 1e-6
REQUEST_COLUMNS = [
    "request_id",
    "time_s",
    "origin_edge",
    "origin_pos_m",
    "destination_edge",
    "origin_x",
    "origin_y",
    "origin_region",
]


class Controller:
    """Runs one dispatcher against one simulator over the clock's window.

    ``forecast`` (a :class:`rhcsumo.demand.forecast.Forecast`, optional) gives every plan tick
    its predicted r^1; ``edge_xy`` (edge id -> network x-y, optional) places a reposition's
    target in its region (without it, taxis under way count where they are);
    ``edge_length_m`` (edge id -> metres) are the taxi-usable edges the order gate lets taxis
    be sent to."""

    def __init__(
        self,
        clock: Clock,
        requests: pd.DataFrame,
        partition: Any,
        max_wait_s: float,
        dispatcher: Dispatcher,
        sim: Simulator,
        recorder: Recorder,
        schedule: FleetSchedule | None = None,
        *,
        edge_length_m: Mapping[str, float],
        forecast: Any = None,
        intercept_repositioning: bool = False,
        edge_xy: Mapping[str, Any] | None = None,
    ) -> None:
        self.clock = clock
        self.partition = partition
        self.max_wait_s = max_wait_s
        self.dispatcher = dispatcher
        self.sim = sim
        self.recorder = recorder
        self.schedule = schedule
        # a dispatcher may let its own taxis under way be matched (trace-cruise's hails)
        self.intercept_repositioning = intercept_repositioning or bool(
            getattr(dispatcher, "intercept_repositioning", False)
        )
        self.plan_every_match = bool(getattr(dispatcher, "plan_every_match", False))
        self.edge_xy = edge_xy or {}
        self.demand = (
            ForecastDemand(forecast, clock.dispatch_period_s) if forecast is not None else None
        )
        self.repositions = RepositionTracker(recorder.taxi_ids)
        self.times = requests["time_s"].to_numpy()
        # plain tuples: the loop reads requests thousands of times, pandas rows are slow
        self.request_rows = list(requests[REQUEST_COLUMNS].itertuples(index=False, name=None))
        self.request_by_id = {row[0]: row for row in self.request_rows}
        self.gate = OrderGate(
            dispatcher_name(dispatcher), recorder.taxi_ids, edge_length_m, recorder.refusals
        )
        self._slot = -1  # the current dispatch slot
        self._plan_s = float("nan")  # the time of its plan tick

    def run(self, progress: Callable[[float], None] | None = None) -> None:
        clock, sim, rec = self.clock, self.sim, self.recorder
        pending = 0
        now = sim.time_s
        fleet = None
        try:
            while clock.running(now):
                pending = self._add_due_requests(pending, now)
                sim.step()
                now = sim.time_s
                ticks = clock.ticks(now)
                # every taxi is read at a tick; between ticks only those with news (the
                # adapter's docstring): the cost of a step follows the events, not the fleet
                fleet = sim.snapshot(full=ticks.any)
                rec.observe(fleet)
                # Pickups and drop-offs change a taxi's state in the same step, so polling the
                # reservations only then (and before matching) loses no event time.
                if ticks.match or rec.state_changed(fleet):
                    rec.track(now, sim.reservations(0))
                rec.advance(fleet)
                if self.schedule is not None:  # taxis enter and leave as the traces say
                    fleet = self.schedule.apply(now, fleet, sim)
                self.repositions.update(now, fleet)
                if ticks.slot is not None:
                    self._slot = ticks.slot
                    rec.slot(clock.slot_start_s(ticks.slot), fleet, self.partition)
                if ticks.match:
                    self._dispatch(now, fleet, ticks.plan)
                if ticks.progress:
                    rec.resources(now, sim.running_vehicles())
                    if progress is not None:
                        progress(now - clock.begin_s)
        finally:  # also when interrupted: the orders' table is complete up to here
            if fleet is not None:
                self.repositions.finish(now, fleet)
            rec.reposition_orders = self.repositions.table()
        rec.resources(now, sim.running_vehicles())
        if progress is not None:
            progress(now - clock.begin_s)

    def _add_due_requests(self, pending: int, now: float) -> int:
        """Hand SUMO the requests that appear before the end of the coming step."""
        horizon = now + self.clock.step_length_s
        times = self.times
        while pending < len(times) and times[pending] < horizon - _EPS:
            request_id, _, origin_edge, origin_pos_m, destination_edge, *_ = self.request_rows[
                pending
            ]
            depart_s = max(float(times[pending]), now)
            self.sim.add_request(
                request_id, origin_edge, float(origin_pos_m), destination_edge, depart_s
            )
            pending += 1
        return pending

    def _open_requests(self, now: float) -> list[OpenRequest]:
        """Unassigned requests, oldest first; a request not picked up ``max_wait_s`` after it
        appeared is abandoned, whether assigned (its taxi is released) or not."""
        open_requests: list[OpenRequest] = []
        for res in self.sim.reservations(_NOT_PICKED_UP):
            if res.state & ReservationState.PICKED_UP:
                continue
            _, time_s, _, _, _, x, y, region = self.request_by_id[res.person]
            assigned = bool(res.state & ReservationState.ASSIGNED)
            if now - time_s > self.max_wait_s:
                if self.sim.remove_person(res.person):
                    self.recorder.abandon(res.person, now, assigned=assigned)
                continue
            if not assigned:
                open_requests.append(
                    OpenRequest(
                        res.id, res.person, float(time_s), (float(x), float(y)), int(region)
                    )
                )
        open_requests.sort(key=lambda r: (r.time_s, r.request_id))
        return open_requests

    def _dispatch(self, now: float, fleet: FleetSnapshot, plan: bool) -> None:
        """A matching tick: plan first if it is also a dispatch tick (or the dispatcher plans on
        every matching tick), then match, then act; the plan is measured on dispatch ticks."""
        open_requests = self._open_requests(now)
        if plan:
            self._plan_s = now
        planning = plan or self.plan_every_match
        repositions = (
            self._call("plan", now, self.dispatcher.plan, now, fleet, open_requests)
            if planning
            else []
        )
        repositions = self.gate.check_repositions(now, fleet, repositions)
        moved = {order.taxi for order in repositions}
        under_way = self.repositions.under_way()  # of earlier orders
        # taxis under way to a station are not offered, unless interception is allowed
        excluded = moved if self.intercept_repositioning else moved | under_way
        assignments = self._call(
            "match", now, self.dispatcher.match, now, fleet, open_requests, excluded
        )
        assignments = self.gate.check_assignments(
            now,
            fleet,
            assignments,
            (r.reservation_id for r in open_requests),
            under_way,
            self.intercept_repositioning,
        )
        index = self.recorder.taxi_index
        assigned: set[str] = set()
        for taxi, reservation in assignments:
            if self.sim.dispatch(taxi, reservation):
                self.recorder.dispatched(taxi)
                assigned.add(taxi)
                self.repositions.intercepted(now, taxi, float(fleet.odometer_m[index[taxi]]))
            else:
                self.gate.refuse(now, (taxi, reservation), "refused_by_simulator")
        for taxi, edge, pos in repositions:
            if self.sim.reposition(taxi, edge, pos):
                i = index[taxi]
                self.repositions.ordered(
                    now,
                    taxi,
                    edge,
                    self._region_of_edge(edge),
                    int(self.partition.region_of(fleet.xy[[i]])[0]),
                    float(fleet.odometer_m[i]),
                )
            else:
                self.gate.refuse(now, (taxi, edge, pos), "refused_by_simulator")
        vacant_now = self._vacant_counts(fleet, assigned, at_targets=False)
        if plan:
            self.recorder.plan(
                self._slot,
                self._plan_supply(fleet),
                self._predicted(now, fleet),
                int(np.sum(fleet.state == TaxiState.VACANT)),
                self._vacant_counts(fleet, assigned, at_targets=True),
            )
        self.recorder.step(
            now,
            fleet,
            len(open_requests),
            len(assignments),
            len(repositions),
            self.sim.running_vehicles(),
            self.sim.teleports,
            self.schedule.in_service_traces(now) if self.schedule is not None else None,
            # the tick at the window's end lies after its last slot
            slot=self._slot if now < self.clock.slot_start_s(self._slot + 1) - _EPS else -1,
            since_plan_s=now - self._plan_s,
            vacant_by_region=vacant_now,
            under_way=int(self.repositions.active.sum()),
        )

    def _call(self, name: str, now: float, fn: Callable[..., Any], *args: Any) -> Any:
        """A call of the dispatcher's, guarded (:mod:`rhcsumo.control.guarded`)."""
        return guarded_call(self.dispatcher, f"{name} at {now:.0f} s", fn, *args)

    def _region_of_edge(self, edge: str) -> int:
        xy = self.edge_xy.get(edge)
        if xy is None:
            return -1
        return int(self.partition.region_of(np.asarray(xy, dtype=float).reshape(1, 2))[0])

    def _vacant_counts(self, fleet: FleetSnapshot, assigned: set[str], at_targets: bool):
        """Vacant taxis per region after this tick's orders (less those just assigned); with
        ``at_targets`` a taxi under way counts in its target's region."""
        vacant = fleet.state == TaxiState.VACANT
        for taxi in assigned:
            vacant[self.recorder.taxi_index[taxi]] = False
        idx = np.flatnonzero(vacant)
        region = self.partition.region_of(fleet.xy[idx]) if idx.size else np.zeros(0, np.int64)
        if at_targets:
            target = self.repositions.target_region[idx]
            going = self.repositions.active[idx] & (target >= 0)
            region = np.where(going, target, region)
        return np.bincount(region[region >= 0], minlength=self.partition.n)

    def _plan_supply(self, fleet: FleetSnapshot) -> np.ndarray:
        """The plan's supply per region: the RHC's rounded X^1 where the dispatcher has one,
        else the vacant taxis at the plan tick (before its orders)."""
        planned = getattr(self.dispatcher, "planned_supply", None)
        if planned is not None:
            return np.asarray(planned, dtype=float)
        return self._vacant_counts(fleet, set(), at_targets=False).astype(float)

    def _predicted(self, now: float, fleet: FleetSnapshot) -> np.ndarray | None:
        if self.demand is None:
            return None
        return self.demand.steps(now, fleet.busy(), 1)[0]
