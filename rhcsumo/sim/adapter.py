"""The simulator adapter: the only module that talks to SUMO (libsumo, or traci for sumo-gui).

Nothing from libsumo crosses this module: callers get numpy arrays and dataclasses. The
taxis' fleet states come from ``getTaxiFleet`` every step; their odometer, position, edge and
speed are read only when the loop asks for all of them (a matching, slot or progress tick) and,
in the steps between, for the taxis whose state changed or that started a stop (a pickup, a
drop-off, the end of a reposition). A taxi not read keeps its last values, so the distance it
drove is charged at the next read, to the state it had throughout. Subscriptions would be
simpler but cost SUMO 34 ms a step with 3,000 taxis (0.6 ms without; see docs/scale.md).

libsumo allows one simulation per process, so a process holds at most one open adapter.
"""

from __future__ import annotations

import logging
from pathlib import Path
from types import ModuleType

import numpy as np

from rhcsumo.errors import SimulationError
from rhcsumo.sim.files import TAXI_TYPE
from rhcsumo.sim.states import ReservationState, TaxiState
from rhcsumo.sim.sumo_home import ensure_sumo_home
from rhcsumo.sim.types import FleetSnapshot, Reservation

log = logging.getLogger(__name__)
# A repositioned taxi parks at its target "for ever"; an order or a new target ends the stop.
_PARK_DURATION_S = 1e7
_STOP_PARKING = 1  # setStop flag: park off the lane so the idle taxi does not block traffic


class SumoAdapter:
    """One running SUMO simulation with a fleet of taxis.

    Use as a context manager: the simulation is closed on every exit path.
    """

    def __init__(self, command: list[str], taxi_ids: list[str]) -> None:
        self._command = command
        self.taxi_ids = tuple(taxi_ids)
        self._index = {taxi: i for i, taxi in enumerate(self.taxi_ids)}
        self._api: ModuleType | None = None
        self._teleports = 0
        self._last_edge = [""] * len(taxi_ids)
        self._last_xy = np.full((len(taxi_ids), 2), np.nan)
        self._last_odometer = np.zeros(len(taxi_ids))
        self._last_speed = np.zeros(len(taxi_ids))
        self._last_state = np.full(len(taxi_ids), TaxiState.NOT_INSERTED, dtype=np.int8)
        self._stopping: list[str] = []  # the taxis that started a stop in the last step
        self._meso = "--mesosim" in command and command[command.index("--mesosim") + 1] == "true"
        self._meso_warned = False
        # SUMO's odometer starts again at 0 when a removed taxi is inserted again
        self._odometer_offset = np.zeros(len(taxi_ids))
        self._insertions = 0

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> SumoAdapter:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        ensure_sumo_home()
        gui = Path(self._command[0]).name.startswith("sumo-gui")
        if gui:
            import traci as api  # sumo-gui needs the socket client; same API as libsumo
        else:
            import libsumo as api
        try:
            api.start(self._command)
        except Exception as exc:
            raise SimulationError(f"SUMO did not start: {exc}") from None
        self._api = api

    def close(self) -> None:
        if self._api is not None:
            api, self._api = self._api, None
            try:
                api.close()
            except Exception as exc:  # closing must never mask the original error
                log.warning("closing SUMO raised %s", exc)

    @property
    def api(self) -> ModuleType:
        if self._api is None:
            raise SimulationError("the simulation is not running")
        return self._api

    @staticmethod
    def version() -> str:
        ensure_sumo_home()
        import libsumo

        return str(libsumo.getVersion()[1])

    # ------------------------------------------------------------------ clock
    @property
    def time_s(self) -> float:
        return float(self.api.simulation.getTime())

    def step(self) -> None:
        """Advance one SUMO step; note the taxis that started a stop; count teleports."""
        api = self.api
        try:
            api.simulationStep()
        except Exception as exc:
            raise SimulationError(f"SUMO failed at t={self._safe_time()}: {exc}") from None
        self._stopping = list(api.simulation.getStopStartingVehiclesIDList())
        self._teleports += api.simulation.getStartingTeleportNumber()

    def _safe_time(self) -> str:
        try:
            return f"{self.api.simulation.getTime():g}"
        except Exception:
            return "?"

    @property
    def teleports(self) -> int:
        """Teleports started since the beginning (SUMO's jam / collision resolution)."""
        return self._teleports

    def running_vehicles(self) -> int:
        return int(self.api.vehicle.getIDCount())

    # ------------------------------------------------------------------ observation
    def snapshot(self, full: bool = True) -> FleetSnapshot:
        """The fleet now: every taxi's state; the odometer, position, edge and speed of every
        taxi if ``full``, else of the taxis whose state changed or that started a stop since the
        last snapshot (the others keep their last values)."""
        api = self.api
        index = self._index
        state = np.full(len(self.taxi_ids), TaxiState.NOT_INSERTED, dtype=np.int8)
        for code in (
            TaxiState.VACANT,
            TaxiState.TO_PICKUP,
            TaxiState.OCCUPIED,
            TaxiState.OCCUPIED_AND_PICKUP,
        ):
            members = [index[v] for v in api.vehicle.getTaxiFleet(int(code)) if v in index]
            state[members] = code
        if full:
            read = np.flatnonzero(state != TaxiState.NOT_INSERTED)
        else:
            changed = state != self._last_state
            for vid in self._stopping:
                i = index.get(vid)
                if i is not None:
                    changed[i] = True
            read = np.flatnonzero(changed & (state != TaxiState.NOT_INSERTED))
        self._read(read)
        self._last_state = state
        xy = self._last_xy.copy()
        xy[state == TaxiState.NOT_INSERTED] = np.nan
        speed = self._last_speed.copy()
        speed[state == TaxiState.NOT_INSERTED] = 0.0
        return FleetSnapshot(
            time_s=self.time_s,
            ids=self.taxi_ids,
            state=state,
            edge=tuple(self._last_edge),
            xy=xy,
            odometer_m=self._last_odometer.copy(),
            speed_mps=speed,
        )

    def _read(self, taxis: np.ndarray) -> None:
        """Read the odometer, position, edge and speed of ``taxis`` (indices) into the caches.
        A taxi that SUMO is teleporting is on no edge: it keeps its last values (it drives no
        metre meanwhile)."""
        vehicle = self.api.vehicle
        ids = self.taxi_ids
        for i in taxis:
            vid = ids[i]
            road = vehicle.getRoadID(vid)
            if not road:
                continue
            self._last_edge[i] = road
            self._last_xy[i] = vehicle.getPosition(vid)
            self._last_odometer[i] = self._odometer_offset[i] + vehicle.getDistance(vid)
            self._last_speed[i] = vehicle.getSpeed(vid)

    def reservations(self, states: ReservationState | int = 0) -> list[Reservation]:
        """Open reservations; ``states`` filters by ReservationState flags (0 = all)."""
        out = []
        for res in self.api.person.getTaxiReservations(int(states)):
            out.append(
                Reservation(
                    id=str(res.id),
                    person=str(res.persons[0]),
                    from_edge=str(res.fromEdge),
                    to_edge=str(res.toEdge),
                    state=int(res.state),
                    reservation_time_s=float(res.reservationTime),
                )
            )
        return out

    # ------------------------------------------------------------------ actions
    def add_request(
        self, person: str, from_edge: str, from_pos_m: float, to_edge: str, depart_s: float
    ) -> None:
        """A person who appears at ``depart_s`` and asks for a taxi to ``to_edge``."""
        api = self.api
        try:
            api.person.add(person, from_edge, from_pos_m, depart=depart_s)
            api.person.appendDrivingStage(person, to_edge, lines="taxi")
        except Exception as exc:
            raise SimulationError(
                f"cannot add request {person} ({from_edge} -> {to_edge}): {exc}"
            ) from None

    def remove_person(self, person: str) -> bool:
        try:
            self.api.person.remove(person)
        except Exception as exc:
            log.warning("could not remove person %s: %s", person, exc)
            return False
        return True

    def dispatch(self, taxi: str, reservation_id: str) -> bool:
        """Hand a reservation to a taxi; False (and a log line) if SUMO refuses."""
        try:
            self.api.vehicle.dispatchTaxi(taxi, [reservation_id])
        except Exception as exc:
            log.warning("dispatch of reservation %s to %s refused: %s", reservation_id, taxi, exc)
            return False
        return True

    def reposition(self, taxi: str, edge: str, pos_m: float) -> bool:
        """Send an idle taxi to park at ``pos_m`` on ``edge``; it stays in the idle fleet.

        SUMO 1.28 recipe: resume the idle stop, drop any pending stop of an earlier reposition,
        change the target, and set a parking stop at the target.
        """
        if self._meso:
            # SUMO 1.28's meso has no vehicle.resume and reports no stop state, and replacing
            # an idle taxi's stop crashes it: an idle taxi cannot be sent anywhere
            if not self._meso_warned:
                log.warning("the mesoscopic model cannot reposition idle taxis: orders refused")
                self._meso_warned = True
            return False
        vehicle = self.api.vehicle
        try:
            if vehicle.isStopped(taxi):
                vehicle.resume(taxi)  # leaves the idle (or an earlier reposition) stop
            else:
                for _ in range(len(vehicle.getStops(taxi, 1))):
                    vehicle.replaceStop(taxi, 0, "")  # an earlier target not reached yet
            vehicle.changeTarget(taxi, edge)
            vehicle.setStop(
                taxi, edge, pos=pos_m, laneIndex=0, duration=_PARK_DURATION_S, flags=_STOP_PARKING
            )
        except Exception as exc:
            log.warning("reposition of %s to %s refused: %s", taxi, edge, exc)
            return False
        return True

    def remove_taxi(self, taxi: str) -> bool:
        """Take a taxi out of the simulation (it leaves service); False if SUMO refuses."""
        i = self._index[taxi]
        try:
            self._read(np.array([i]))  # its last metres, before SUMO forgets its odometer
            self.api.vehicle.remove(taxi)
        except Exception as exc:
            log.warning("removing %s refused: %s", taxi, exc)
            return False
        self._odometer_offset[i] = self._last_odometer[i]
        return True

    def insert_taxi(self, taxi: str, edge: str, pos_m: float) -> bool:
        """Put a taxi that left back into the simulation, vacant, on ``edge`` now."""
        api = self.api
        self._insertions += 1
        route = f"rhcsumo_entry_{self._insertions}"
        try:
            api.route.add(route, [edge])
            api.vehicle.add(
                taxi, route, typeID=TAXI_TYPE, depart="now", departPos="base", departSpeed="0"
            )
        except Exception as exc:
            log.warning("inserting %s on %s refused: %s", taxi, edge, exc)
            return False
        return True

    def customers(self, taxi: str) -> list[str]:
        """The persons a taxi carries or is about to pick up."""
        try:
            return self.api.vehicle.getParameter(taxi, "device.taxi.currentCustomers").split()
        except Exception:
            return []

    def route_length_m(self, from_edge: str, to_edge: str) -> float:
        """Length of the fastest route between two edges for a taxi (for tests and checks)."""
        route = self.api.simulation.findRoute(from_edge, to_edge, vType=TAXI_TYPE)
        return float(route.length)
