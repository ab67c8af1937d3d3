"""A fake plant for tests: taxis on a plane, with the adapter's protocol and no SUMO.

Taxis drive at a constant speed along an L1 path (first along x, then along y) between edge
midpoints, one straight segment per step, so every distance is known by hand. The life cycle is
SUMO's: a request's reservation appears at its departure time (``NEW``, then ``RETRIEVED`` once
polled); a dispatched taxi drives empty to the pickup (``TO_PICKUP``), waits
``pickup_duration_s``, drives the passenger (``OCCUPIED``), waits ``dropoff_duration_s`` and is
vacant at the drop-off, where the reservation disappears. A repositioned taxi stays vacant while
it drives and parks at its target. Orders SUMO would refuse are refused here too: an assignment
to a taxi that is not vacant or of a reservation already taken, a reposition of a taxi that is
not vacant. Every arrival at a reposition target is logged in :attr:`FakeSimulator.arrivals`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rhcsumo.sim.states import ReservationState, TaxiState
from rhcsumo.sim.types import FleetSnapshot, Reservation

_EPS = 1e-9


@dataclass
class _Request:
    person: str
    reservation_id: str
    from_edge: str
    to_edge: str
    depart_s: float
    state: int = 0  # 0 until it appears
    taxi: int = -1


@dataclass(frozen=True)
class Arrival:
    """A repositioned taxi reached its target."""

    time_s: float
    taxi: str
    edge: str


class FakeSimulator:
    """Taxis ``taxi_ids`` that enter at ``depart_s`` on ``start_edges`` of a network given by
    its edges' midpoints (``edge_ids`` -> ``edge_xy``)."""

    def __init__(
        self,
        edge_ids: tuple[str, ...] | list[str],
        edge_xy: np.ndarray,
        taxi_ids: list[str],
        start_edges: list[str],
        depart_s: list[float] | float = 0.0,
        begin_s: float = 0.0,
        step_length_s: float = 1.0,
        speed_mps: float = 10.0,
        pickup_duration_s: float = 0.0,
        dropoff_duration_s: float = 0.0,
    ) -> None:
        self.edge_xy = {e: np.asarray(edge_xy[i], dtype=float) for i, e in enumerate(edge_ids)}
        self.ids = tuple(taxi_ids)
        self._index = {t: i for i, t in enumerate(self.ids)}
        n = len(self.ids)
        departs = [float(depart_s)] * n if np.isscalar(depart_s) else list(depart_s)
        self._depart = np.asarray(departs, dtype=float)
        self._edge = list(start_edges)
        self._xy = np.array([self.edge_xy[e] for e in start_edges], dtype=float).reshape(n, 2)
        self._state = np.full(n, TaxiState.NOT_INSERTED, dtype=np.int8)
        self._odometer = np.zeros(n)
        self._speed = np.zeros(n)
        self._target: list[str | None] = [None] * n
        self._wait_until = np.full(n, -np.inf)
        self._job: list[_Request | None] = [None] * n
        self._time = float(begin_s)
        self.step_length_s = step_length_s
        self.speed_mps = speed_mps
        self.pickup_duration_s = pickup_duration_s
        self.dropoff_duration_s = dropoff_duration_s
        self._requests: dict[str, _Request] = {}
        self._by_reservation: dict[str, _Request] = {}
        self.arrivals: list[Arrival] = []

    def __enter__(self) -> FakeSimulator:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    # ------------------------------------------------------------------ clock
    @property
    def time_s(self) -> float:
        return self._time

    @property
    def teleports(self) -> int:
        return 0

    def running_vehicles(self) -> int:
        return int(np.sum(self._state != TaxiState.NOT_INSERTED))

    def step(self) -> None:
        self._time += self.step_length_s
        now = self._time
        entering = (self._state == TaxiState.NOT_INSERTED) & (self._depart <= now + _EPS)
        self._state[entering] = TaxiState.VACANT
        for req in self._requests.values():
            if req.state == 0 and req.depart_s <= now + _EPS:
                req.state = int(ReservationState.NEW)
        self._speed[:] = 0.0
        for i in np.flatnonzero(self._state != TaxiState.NOT_INSERTED):
            self._move(int(i), now)

    def _move(self, i: int, now: float) -> None:
        if now < self._wait_until[i] - _EPS:
            return
        target = self._target[i]
        if target is None:
            return
        goal = self.edge_xy[target]
        budget = self.speed_mps * self.step_length_s
        moved = 0.0
        for axis in (0, 1):  # along x first, then along y
            gap = goal[axis] - self._xy[i, axis]
            d = min(abs(gap), budget - moved)
            self._xy[i, axis] += np.sign(gap) * d
            moved += d
        self._odometer[i] += moved
        self._speed[i] = moved / self.step_length_s
        if np.abs(goal - self._xy[i]).sum() > _EPS:
            return
        self._edge[i] = target
        self._target[i] = None
        self._arrive(i, now)

    def _arrive(self, i: int, now: float) -> None:
        job = self._job[i]
        state = self._state[i]
        if job is None:  # a reposition target
            self.arrivals.append(Arrival(now, self.ids[i], self._edge[i]))
        elif state == TaxiState.TO_PICKUP:
            job.state = int(ReservationState.PICKED_UP)
            self._state[i] = TaxiState.OCCUPIED
            self._wait_until[i] = now + self.pickup_duration_s
            self._target[i] = job.to_edge
        elif state == TaxiState.OCCUPIED:
            del self._requests[job.person]
            del self._by_reservation[job.reservation_id]
            self._job[i] = None
            self._state[i] = TaxiState.VACANT
            self._wait_until[i] = now + self.dropoff_duration_s

    # ------------------------------------------------------------------ observation
    def snapshot(self, full: bool = True) -> FleetSnapshot:
        xy = self._xy.copy()
        xy[self._state == TaxiState.NOT_INSERTED] = np.nan
        return FleetSnapshot(
            time_s=self._time,
            ids=self.ids,
            state=self._state.copy(),
            edge=tuple(e if s >= 0 else "" for e, s in zip(self._edge, self._state, strict=True)),
            xy=xy,
            odometer_m=self._odometer.copy(),
            speed_mps=self._speed.copy(),
        )

    def reservations(self, states: int = 0) -> list[Reservation]:
        out = []
        for req in self._requests.values():
            if req.state == 0 or (states and not req.state & int(states)):
                continue
            out.append(
                Reservation(
                    req.reservation_id,
                    req.person,
                    req.from_edge,
                    req.to_edge,
                    req.state,
                    req.depart_s,
                )
            )
            if req.state == ReservationState.NEW:
                req.state = int(ReservationState.RETRIEVED)
        return out

    # ------------------------------------------------------------------ actions
    def add_request(
        self, person: str, from_edge: str, from_pos_m: float, to_edge: str, depart_s: float
    ) -> None:
        res = _Request(
            person, f"res{len(self._by_reservation)}_{person}", from_edge, to_edge, depart_s
        )
        self._requests[person] = res
        self._by_reservation[res.reservation_id] = res

    def remove_person(self, person: str) -> bool:
        req = self._requests.get(person)
        if req is None or req.state & ReservationState.PICKED_UP:
            return False
        if req.taxi >= 0:  # assigned: the taxi is released where it is
            self._job[req.taxi] = None
            self._target[req.taxi] = None
            self._state[req.taxi] = TaxiState.VACANT
        del self._requests[person]
        del self._by_reservation[req.reservation_id]
        return True

    def dispatch(self, taxi: str, reservation_id: str) -> bool:
        i = self._index.get(taxi)
        req = self._by_reservation.get(reservation_id)
        if i is None or req is None or self._state[i] != TaxiState.VACANT:
            return False
        if not req.state & int(ReservationState.NEW | ReservationState.RETRIEVED):
            return False
        req.state = int(ReservationState.ASSIGNED)
        req.taxi = i
        self._job[i] = req
        self._state[i] = TaxiState.TO_PICKUP
        self._target[i] = req.from_edge
        return True

    def remove_taxi(self, taxi: str) -> bool:
        i = self._index.get(taxi)
        if i is None or self._state[i] == TaxiState.NOT_INSERTED:
            return False
        job = self._job[i]
        if job is not None:  # SUMO drops a removed taxi's customers' rides; so do we
            self._requests.pop(job.person, None)
            self._by_reservation.pop(job.reservation_id, None)
            self._job[i] = None
        self._state[i] = TaxiState.NOT_INSERTED
        self._target[i] = None
        self._depart[i] = np.inf
        return True

    def insert_taxi(self, taxi: str, edge: str, pos_m: float) -> bool:
        i = self._index.get(taxi)
        if i is None or edge not in self.edge_xy or self._state[i] != TaxiState.NOT_INSERTED:
            return False
        self._xy[i] = self.edge_xy[edge]
        self._edge[i] = edge
        self._depart[i] = self._time  # enters with the next step
        return True

    def customers(self, taxi: str) -> list[str]:
        job = self._job[self._index[taxi]]
        return [job.person] if job is not None else []

    def reposition(self, taxi: str, edge: str, pos_m: float) -> bool:
        i = self._index.get(taxi)
        if i is None or edge not in self.edge_xy or self._state[i] != TaxiState.VACANT:
            return False
        self._target[i] = edge
        return True
