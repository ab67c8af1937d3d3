"""SUMO's files: the fleet's route file, the command line, and what SUMO writes back (tripinfo,
teleports in the log).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from rhcsumo.errors import SimulationError
from rhcsumo.sim.sumo_home import sumo_binary

TAXI_TYPE = "rhcsumo_taxi"
# SUMO's idle algorithms (device.taxi.idle-algorithm) that need nothing else in the network:
# park where the taxi is, or keep driving at random (``taxistand`` would need a rerouter).
IDLE_ALGORITHMS = ("stop", "randomCircling")


def write_fleet_routes(
    path: Path,
    taxi_ids: list[str],
    start_edges: list[str],
    depart_s: float | list[float],
    person_capacity: int,
    pickup_duration_s: float,
    dropoff_duration_s: float,
    idle_algorithm: str = "stop",
    vtype_attributes: dict[str, str] | None = None,
) -> None:
    """Write the taxi vType and one vehicle per taxi, departing at ``depart_s`` (one time for all,
    or one per taxi) on its start edge, in order of departure as SUMO requires.

    Each taxi's route is its start edge only; with idle algorithm ``stop`` it parks there until it
    gets an order, with ``randomCircling`` it drives on at random while vacant (one of
    ``IDLE_ALGORITHMS``; ValueError otherwise). ``vtype_attributes`` are more attributes of
    the taxis' vType, as SUMO spells them (``vehicle_types.taxi``).
    """
    if idle_algorithm not in IDLE_ALGORITHMS:
        raise ValueError(
            f"idle algorithm must be one of {', '.join(IDLE_ALGORITHMS)} (got {idle_algorithm!r})"
        )
    departs = [depart_s] * len(taxi_ids) if isinstance(depart_s, float | int) else list(depart_s)
    lines = [
        "<routes>",
        f'  <vType id="{TAXI_TYPE}" vClass="taxi" personCapacity="{person_capacity}"'
        f"{vtype_xml(vtype_attributes)}>",
        '    <param key="has.taxi.device" value="true"/>',
        f'    <param key="device.taxi.idle-algorithm" value="{idle_algorithm}"/>',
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


def vtype_xml(attributes: dict[str, str] | None) -> str:
    """More attributes of a vType element, each with a leading space ('' for none)."""
    return "".join(f" {key}={quoteattr(value)}" for key, value in (attributes or {}).items())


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
    model: str = "micro",
) -> list[str]:
    """The SUMO command line of a run (pure apart from locating the binary).

    Taxis are dispatched through the API (``traci`` dispatch algorithm) unless ``extra_options``
    name another ``--device.taxi.dispatch-algorithm``. ``model: meso`` runs SUMO's mesoscopic
    model (``--mesosim``).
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
        *(["--mesosim", "true"] if model == "meso" else []),
        *extra_options,
    ]


# ---------------------------------------------------------------------- tripinfo


def _float(attrib: dict[str, str], key: str) -> float:
    try:
        return float(attrib.get(key, "nan"))
    except ValueError:
        return float("nan")


def parse_tripinfo(path: Path) -> dict[str, Any]:
    """Vehicles and persons from SUMO's tripinfo output (with write-unfinished).

    Returns ``vehicles``: id -> {route_length_m, duration_s, stop_time_s, time_loss_s, vtype,
    occupied_distance_m}; ``rides``: person id -> {vehicle, waiting_time_s, and for a ride
    that arrived: duration_s (boarding, after the pickup stop, to arrival, before the drop-off
    stop) and route_length_m}.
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
            # an unfinished ride (write-unfinished) has arrival -1 and no length that counts
            if _float(ride.attrib, "arrival") >= 0:
                rides[person.attrib["id"]].update(
                    duration_s=_float(ride.attrib, "duration"),
                    route_length_m=_float(ride.attrib, "routeLength"),
                )
    return {"vehicles": vehicles, "rides": rides}
