"""What the simulator adapter hands back: plain dataclasses of numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class FleetSnapshot:
    """Every taxi at one instant, in the fixed order of ``ids``."""

    time_s: float
    ids: tuple[str, ...]
    state: np.ndarray  # (N,) int8 TaxiState values; -1 for a taxi not in the network
    edge: tuple[str, ...]  # current edge ('' if not inserted; may be an internal ':...' edge)
    xy: np.ndarray  # (N, 2) network coordinates in metres
    odometer_m: np.ndarray  # (N,) distance driven in the simulation, over all its entries
    speed_mps: np.ndarray  # (N,)
    # a trace-following fleet's taxis that are in service in the traces but not in the network
    # (they enter it later, e.g. at the drop-off of the trip they are on), and of them occupied
    waiting: int = 0
    waiting_occupied: int = 0

    def busy(self) -> int:
        """Taxis in service that are not vacant (the paper's occupied taxis n_o)."""
        return int(np.sum(self.state >= 1)) + self.waiting_occupied  # to pickup or occupied

    def in_service(self) -> int:
        """Taxis in service: in the network, or in the traces and about to enter."""
        return int(np.sum(self.state >= 0)) + self.waiting


@dataclass(frozen=True)
class Reservation:
    """A taxi reservation as SUMO reports it (one person per request in this harness)."""

    id: str
    person: str
    from_edge: str
    to_edge: str
    state: int  # ReservationState flags, kept a plain int: this is polled every step
    reservation_time_s: float


class Simulator(Protocol):
    """What the loop needs of a simulator: the SUMO adapter
    (:class:`rhcsumo.sim.adapter.SumoAdapter`) and the fake plant of the tests
    (:class:`rhcsumo.sim.fake.FakeSimulator`) both provide it. Orders return False when the
    simulator refuses them."""

    @property
    def time_s(self) -> float: ...

    @property
    def teleports(self) -> int: ...

    def step(self) -> None: ...

    def snapshot(self, full: bool = True) -> FleetSnapshot: ...  # full: read every taxi

    def reservations(self, states: int = 0) -> list[Reservation]: ...

    def running_vehicles(self) -> int: ...

    def add_request(
        self, person: str, from_edge: str, from_pos_m: float, to_edge: str, depart_s: float
    ) -> None: ...

    def remove_person(self, person: str) -> bool: ...

    def dispatch(self, taxi: str, reservation_id: str) -> bool: ...

    def reposition(self, taxi: str, edge: str, pos_m: float) -> bool: ...

    def remove_taxi(self, taxi: str) -> bool: ...

    def insert_taxi(self, taxi: str, edge: str, pos_m: float) -> bool: ...

    def customers(self, taxi: str) -> list[str]: ...
