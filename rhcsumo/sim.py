"""The simulator adapter: the only module that talks to SUMO (libsumo, or traci for sumo-gui).

Nothing from libsumo crosses this module: callers get numpy arrays and dataclasses. Taxis are
subscribed once (odometer, position, edge, speed) and read from the subscription cache each
step; their fleet states come from four ``getTaxiFleet`` calls per step.

libsumo allows one simulation per process, so a process holds at most one open adapter.
"""

from __future__ import annotations

import logging
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from rhcsumo.errors import SimulationError
from rhcsumo.states import ReservationState, TaxiState
from rhcsumo.sumo_home import ensure_sumo_home, sumo_binary

log = logging.getLogger(__name__)

TAXI_TYPE = "rhcsumo_taxi"
# A repositioned taxi parks at its target "for ever"; an order or a new target ends the stop.
_PARK_DURATION_S = 1e7
_STOP_PARKING = 1  # setStop flag: park off the lane so the idle taxi does not block traffic


@dataclass(frozen=True)
class FleetSnapshot:
    """Every taxi at one instant, in the fixed order of ``ids``."""

    time_s: float
    ids: tuple[str, ...]
    state: np.ndarray  # (N,) int8 TaxiState values; -1 for a taxi not in the network
    edge: tuple[str, ...]  # current edge ('' if not inserted; may be an internal ':...' edge)
    xy: np.ndarray  # (N, 2) network coordinates in metres
    odometer_m: np.ndarray  # (N,) distance driven since insertion
    speed_mps: np.ndarray  # (N,)


@dataclass(frozen=True)
class Reservation:
    """A taxi reservation as SUMO reports it (one person per request in this harness)."""

    id: str
    person: str
    from_edge: str
    to_edge: str
    state: int  # ReservationState flags, kept a plain int: this is polled every step
    reservation_time_s: float


def write_fleet_routes(
    path: Path,
    taxi_ids: list[str],
    start_edges: list[str],
    depart_s: float | list[float],
    person_capacity: int,
    pickup_duration_s: float,
    dropoff_duration_s: float,
) -> None:
    """Write the taxi vType and one vehicle per taxi, departing at ``depart_s`` (one time for all,
    or one per taxi) on its start edge, in order of departure as SUMO requires.

    Each taxi's route is its start edge only; with idle algorithm ``stop`` it parks there until it
    gets an order.
    """
    departs = [depart_s] * len(taxi_ids) if isinstance(depart_s, float | int) else list(depart_s)
    lines = [
        "<routes>",
        f'  <vType id="{TAXI_TYPE}" vClass="taxi" personCapacity="{person_capacity}">',
        '    <param key="has.taxi.device" value="true"/>',
        '    <param key="device.taxi.idle-algorithm" value="stop"/>',
        f'    <param key="device.taxi.pickUpDuration" value="{pickup_duration_s:g}"/>',
        f'    <param key="device.taxi.dropOffDuration" value="{dropoff_duration_s:g}"/>',
        "  </vType>",
    ]
    order = sorted(range(len(taxi_ids)), key=lambda i: departs[i])
    for i in order:
        taxi, edge, depart = taxi_ids[i], start_edges[i], departs[i]
        lines.append(
            f'  <vehicle id={quoteattr(taxi)} type="{TAXI_TYPE}" depart="{depart:.2f}" '
            f'departPos="base" departSpeed="0"><route edges={quoteattr(edge)}/></vehicle>'
        )
    lines.append("</routes>")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# SUMO's warning when it teleports a stuck vehicle, e.g. "Teleporting vehicle 'taxi0011';
# waited too long (jam), lane='A1A2_0', time=44.00." (or "(yield)", "(wrong lane)", "collision")
_TELEPORT = re.compile(r"Teleporting vehicle '[^']*'; ([^,]*?)(?:, lane=|, time=|\.?$)")
TELEPORT_REASONS = {"jam": "jam", "yield": "yield", "wrong lane": "wrong_lane"}


def teleport_counts(log_file: Path) -> dict[str, int]:
    """Teleports by SUMO's reason, from a run's ``sumo.log``: ``teleports_jam`` (a vehicle stuck
    in a jam for ``--time-to-teleport``: gridlock), ``teleports_yield`` (could not enter a
    junction), ``teleports_wrong_lane`` (could not change to the lane of its route) and
    ``teleports_other`` (collisions and the rest). All 0 when there is no log."""
    counts = {f"teleports_{v}": 0 for v in (*TELEPORT_REASONS.values(), "other")}
    try:
        text = log_file.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return counts
    for match in _TELEPORT.finditer(text):
        reason = match.group(1)
        key = next((v for k, v in TELEPORT_REASONS.items() if f"({k})" in reason), "other")
        counts[f"teleports_{key}"] += 1
    return counts


def sumo_command(
    network: Path,
    route_files: list[Path],
    seed: int,
    begin_s: float,
    end_s: float,
    step_length_s: float,
    run_dir: Path,
    extra_options: list[str],
    gui: bool = False,
) -> list[str]:
    """The SUMO command line of a run (pure apart from locating the binary).

    Taxis are dispatched through the API (``traci`` dispatch algorithm) unless ``extra_options``
    name another ``--device.taxi.dispatch-algorithm``.
    """
    dispatch = ["--device.taxi.dispatch-algorithm", "traci"]
    if "--device.taxi.dispatch-algorithm" in extra_options:
        dispatch = []
    return [
        sumo_binary("sumo-gui" if gui else "sumo"),
        "--net-file",
        str(network),
        "--route-files",
        ",".join(str(p) for p in route_files),
        "--seed",
        str(seed),
        "--begin",
        f"{begin_s:g}",
        "--end",
        f"{end_s:g}",
        "--step-length",
        f"{step_length_s:g}",
        *dispatch,
        "--tripinfo-output",
        str(run_dir / "tripinfo.xml"),
        "--tripinfo-output.write-unfinished",
        "true",
        "--log",
        str(run_dir / "sumo.log"),
        "--no-step-log",
        "true",
        "--no-warnings",
        "false",
        "--duration-log.disable",
        "true",
        *extra_options,
    ]


class SumoAdapter:
    """One running SUMO simulation with a fleet of taxis.

    Use as a context manager: the simulation is closed on every exit path.
    """

    def __init__(self, command: list[str], taxi_ids: list[str]) -> None:
        self._command = command
        self.taxi_ids = tuple(taxi_ids)
        self._index = {taxi: i for i, taxi in enumerate(self.taxi_ids)}
        self._api: ModuleType | None = None
        self._subscribed: set[str] = set()
        self._teleports = 0
        self._last_edge = [""] * len(taxi_ids)
        self._last_xy = np.full((len(taxi_ids), 2), np.nan)
        self._last_odometer = np.zeros(len(taxi_ids))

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
        from libsumo import constants as tc

        self._vars = (tc.VAR_DISTANCE, tc.VAR_POSITION, tc.VAR_ROAD_ID, tc.VAR_SPEED)
        self._tc = tc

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
        """Advance one SUMO step; subscribe newly inserted taxis; count teleports."""
        api = self.api
        try:
            api.simulationStep()
        except Exception as exc:
            raise SimulationError(f"SUMO failed at t={self._safe_time()}: {exc}") from None
        for vid in api.simulation.getDepartedIDList():
            if vid in self._index and vid not in self._subscribed:
                api.vehicle.subscribe(vid, self._vars)
                self._subscribed.add(vid)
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
    def snapshot(self) -> FleetSnapshot:
        api, tc = self.api, self._tc
        n = len(self.taxi_ids)
        state = np.full(n, TaxiState.NOT_INSERTED, dtype=np.int8)
        for code in (
            TaxiState.VACANT,
            TaxiState.TO_PICKUP,
            TaxiState.OCCUPIED,
            TaxiState.OCCUPIED_AND_PICKUP,
        ):
            for vid in api.vehicle.getTaxiFleet(int(code)):
                i = self._index.get(vid)
                if i is not None:
                    state[i] = code
        # A taxi that SUMO is teleporting is off the network and has no subscription results
        # this step: it keeps its last position and odometer (it drives no metre meanwhile).
        xy = self._last_xy.copy()
        odometer = self._last_odometer.copy()
        speed = np.zeros(n)
        results = api.vehicle.getAllSubscriptionResults()
        for vid, values in results.items():
            i = self._index.get(vid)
            if i is None:
                continue
            xy[i] = values[tc.VAR_POSITION]
            odometer[i] = values[tc.VAR_DISTANCE]
            speed[i] = values[tc.VAR_SPEED]
            road = values[tc.VAR_ROAD_ID]
            if road:
                self._last_edge[i] = road
        xy[state == TaxiState.NOT_INSERTED] = np.nan
        self._last_xy, self._last_odometer = xy, odometer
        return FleetSnapshot(
            time_s=self.time_s,
            ids=self.taxi_ids,
            state=state,
            edge=tuple(self._last_edge),
            xy=xy,
            odometer_m=odometer,
            speed_mps=speed,
        )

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

    def route_length_m(self, from_edge: str, to_edge: str) -> float:
        """Length of the fastest route between two edges for a taxi (for tests and checks)."""
        route = self.api.simulation.findRoute(from_edge, to_edge, vType=TAXI_TYPE)
        return float(route.length)


# ---------------------------------------------------------------------- tripinfo


def _float(attrib: dict[str, str], key: str) -> float:
    try:
        return float(attrib.get(key, "nan"))
    except ValueError:
        return float("nan")


def parse_tripinfo(path: Path) -> dict[str, Any]:
    """Vehicles and persons from SUMO's tripinfo output (with write-unfinished).

    Returns ``vehicles``: id -> {route_length_m, duration_s, stop_time_s, time_loss_s, vtype,
    occupied_distance_m}; ``rides``: person id -> {vehicle, waiting_time_s}.
    """
    vehicles: dict[str, dict[str, Any]] = {}
    rides: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return {"vehicles": vehicles, "rides": rides}
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise SimulationError(f"{path}: unreadable tripinfo output ({exc})") from None
    root = tree.getroot()
    for trip in root.iter("tripinfo"):
        a = trip.attrib
        taxi = trip.find("taxi")
        vehicles[a["id"]] = {
            "route_length_m": _float(a, "routeLength"),
            "duration_s": _float(a, "duration"),
            "stop_time_s": _float(a, "stopTime"),
            "time_loss_s": _float(a, "timeLoss"),
            "vtype": a.get("vType", ""),
            "occupied_distance_m": _float(taxi.attrib, "occupiedDistance")
            if taxi is not None
            else 0.0,
        }
    for person in root.iter("personinfo"):
        for ride in person.iter("ride"):
            rides[person.attrib["id"]] = {
                "vehicle": ride.attrib.get("vehicle", ""),
                "waiting_time_s": _float(ride.attrib, "waitingTime"),
            }
    return {"vehicles": vehicles, "rides": rides}
