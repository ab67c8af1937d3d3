"""Background traffic: ordinary cars that congest the streets the taxis drive on.

The cars come from SUMO's own ``randomTrips.py`` (run as a subprocess; routed by duarouter),
at an hourly rate ``vehicles_per_hour * profile[hour] * scale``. The result is one more route
file for the run (``--route-files fleet.rou.xml,background.rou.xml``), with its own vType
``background`` and vehicle ids ``bg0001, bg0002, ...`` that never clash with the taxis'.

Simulation time is seconds since local midnight; the hour of a time ``t`` is
``floor(t / 3600) % 24``, so a run may cross midnight.
"""

from __future__ import annotations

import logging
import math
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from rhcsumo.demand.background_weights import write_weight_files
from rhcsumo.errors import ConfigError, NetworkError, SimulationError
from rhcsumo.files import atomic_write_bytes
from rhcsumo.sim.files import vtype_xml
from rhcsumo.sim.sumo_home import ensure_sumo_home

log = logging.getLogger(__name__)

BACKGROUND_TYPE = "background"
ID_PREFIX = "bg"
ROUTE_FILE = "background.rou.xml"
HOUR_S = 3600.0

# Relative traffic volume per hour of a weekday (index 0 = 00:00-01:00), peak 1.0, with an AM
# peak at 08:00 and a PM peak at 17:00. A generic urban shape, NOT measured for San Francisco
# or anywhere else; a scenario that has counts should pass its own profile.
WEEKDAY_PROFILE: tuple[float, ...] = (
    0.20, 0.12, 0.08, 0.07, 0.10, 0.25,  # 00-06: night, minimum around 03:00
    0.55, 0.90, 1.00, 0.80, 0.65, 0.65,  # 06-12: AM peak at 08:00
    0.70, 0.70, 0.72, 0.80, 0.92, 1.00,  # 12-18: midday plateau, PM peak at 17:00
    0.85, 0.62, 0.48, 0.40, 0.33, 0.26,  # 18-24: evening decline
)  # fmt: skip

# randomTrips weighs "fringe" edges (where the network is cut off: edges coming in from, or
# leaving to, outside it) five times an inner edge as a trip's start or end. In a city cut-out
# part of the traffic only passes through; with the default 1 few trips would (the fringe is
# 234 of 7696 edges of the San Francisco cut-out, 3 %), with 5 about 15 % of the cars enter or
# leave there. Modest on purpose: SUMO's own A10KW game uses 1000 for a motorway scenario.
FRINGE_FACTOR = 5.0

# duarouter's routing threads. The routes do not depend on the number (static free-flow
# weights; vehicles are written in departure order; checked identical for 1 and 2), so this
# only changes the speed: on the San Francisco network 2 threads route in about half the time
# when two cores are free.
_MAX_THREADS = 4


@dataclass(frozen=True)
class BackgroundRoutes:
    """What ``write_background_routes`` wrote, and how."""

    path: Path
    vehicles: int  # vehicles written (each with a valid route)
    dropped: int  # trips inside the window that duarouter could not route (and left out)
    pieces: tuple[tuple[float, float, float], ...]  # (start_s, end_s, rate_veh_per_h)
    per_hour: tuple[int, ...]  # vehicles written in each piece, in the order of ``pieces``
    expected_vehicles: float  # sum over pieces of rate * duration
    commands: tuple[tuple[str, ...], ...]
    elapsed_s: float


def _check_profile(profile: Sequence[float]) -> None:
    if len(profile) != 24:
        raise ConfigError(f"background profile must have 24 hourly weights (got {len(profile)})")
    bad = [w for w in profile if not (math.isfinite(w) and w >= 0)]
    if bad:
        raise ConfigError(f"background profile weights must be finite and >= 0 (got {bad[0]})")


def departures_per_hour(
    begin_s: float,
    end_s: float,
    vehicles_per_hour: float,
    profile: Sequence[float],
    scale: float,
) -> list[tuple[float, float, float]]:
    """Cut ``[begin_s, end_s)`` at every full hour; give each piece its departure rate.

    Returns ``(start_s, end_s, rate_veh_per_h)`` per piece, in time order, where
    ``rate = vehicles_per_hour * profile[floor(start_s / 3600) % 24] * scale``. An empty window
    gives no pieces.
    """
    _check_profile(profile)
    if not (math.isfinite(begin_s) and math.isfinite(end_s)) or end_s < begin_s:
        raise ConfigError(f"background window must have begin <= end (got {begin_s}, {end_s})")
    if not (math.isfinite(vehicles_per_hour) and vehicles_per_hour >= 0) or not (
        math.isfinite(scale) and scale >= 0
    ):
        raise ConfigError(
            f"background vehicles_per_hour and scale must be >= 0 "
            f"(got {vehicles_per_hour}, {scale})"
        )
    pieces = []
    start = float(begin_s)
    while start < end_s:
        hour = math.floor(start / HOUR_S)
        stop = min(float(end_s), (hour + 1) * HOUR_S)
        pieces.append((start, stop, vehicles_per_hour * profile[hour % 24] * scale))
        start = stop
    return pieces


def _number(value: float) -> str:
    """A number for a command line: '3600' for integral values, the shortest exact repr else."""
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def background_command(
    net_file: Path,
    out_file: Path,
    begin_s: float,
    end_s: float,
    rate_veh_per_h: float | Sequence[float],
    seed: int,
    *,
    trips_file: Path,
    min_distance_m: float = 300.0,
    fringe_factor: float = FRINGE_FACTOR,
    threads: int = 1,
    random_trips: Path | None = None,
    python: str = sys.executable,
    weights_prefix: Path | None = None,
) -> list[str]:
    """One randomTrips call: trips into ``trips_file``, duarouter's routes into ``out_file``.

    ``rate_veh_per_h`` is one rate for the whole of ``[begin_s, end_s)`` or several, which
    randomTrips applies to equal consecutive intervals of it. Departures are equidistant in each
    interval (period 3600 / rate, the first at the interval's start). With ``weights_prefix``
    the sources and destinations are drawn by the weights of its ``.src.xml`` and ``.dst.xml``
    files (randomTrips' ``--weights-prefix``) instead of uniformly with the fringe factor. Pure
    apart from locating SUMO's tools folder when ``random_trips`` is not given.
    """
    rates = [rate_veh_per_h] if isinstance(rate_veh_per_h, int | float) else rate_veh_per_h
    if random_trips is None:
        random_trips = ensure_sumo_home() / "tools" / "randomTrips.py"
    command = [
        python,
        str(random_trips),
        "--net-file",
        str(net_file),
        "--output-trip-file",
        str(trips_file),
        "--route-file",
        str(out_file),
        # randomTrips 1.28 validates by default: it routes every trip once more and resamples
        # until the count is met, doubling the routing time. One duarouter pass with
        # --ignore-errors (which randomTrips always sets) already drops unroutable trips; we
        # count them from the two files.
        "--no-validate",
        "--vehicle-class",
        "passenger",
        "--fringe-factor",
        _number(fringe_factor),
        # Trips shorter than a few blocks add insertions and removals but little congestion,
        # and would be a large share of uniformly drawn pairs on a big network.
        "--min-distance",
        _number(min_distance_m),
        "--seed",
        str(int(seed)),
        "--begin",
        _number(begin_s),
        "--end",
        _number(end_s),
        "--insertion-rate",
        *(_number(r) for r in rates),
    ]
    if threads > 1:
        command += ["--threads", str(threads)]  # duarouter's --routing-threads
    if weights_prefix is not None:
        command += ["--weights-prefix", str(weights_prefix)]
    return command


def _last_error_line(stderr: str) -> str:
    """The line of a tool's stderr that says what went wrong (SUMO prints noise after it)."""
    noise = ("pj_obj_create", "Quitting")  # PROJ without its proj.db; duarouter's last words
    lines = [s.strip() for s in stderr.splitlines()]
    lines = [s for s in lines if s and not s.startswith(noise)]
    errors = [s for s in lines if "error" in s.lower()]
    if errors:
        return errors[-1]
    return lines[-1] if lines else "no message on stderr"


def _read_trip_departures(path: Path) -> dict[str, float]:
    try:
        return {
            el.attrib["id"]: float(el.attrib["depart"])
            for _, el in ET.iterparse(path)
            if el.tag == "trip"
        }
    except (ET.ParseError, KeyError, ValueError, OSError) as exc:
        raise SimulationError(f"{path}: unreadable randomTrips trip file ({exc})") from None


def _read_routes(path: Path) -> list[tuple[str, float, str]]:
    """(id, depart, edges) of each vehicle in a duarouter route file, in file order."""
    out = []
    try:
        for _, el in ET.iterparse(path):
            if el.tag != "vehicle":
                continue
            route = el.find("route")
            if route is None or not route.get("edges"):
                raise SimulationError(f"{path}: vehicle {el.get('id')} has no route edges")
            out.append((el.attrib["id"], float(el.attrib["depart"]), route.attrib["edges"]))
            el.clear()
    except (ET.ParseError, KeyError, ValueError, OSError) as exc:
        raise SimulationError(f"{path}: unreadable duarouter route file ({exc})") from None
    return out


def _routes_xml(
    vehicles: list[tuple[float, str]], vtype_attributes: dict[str, str] | None = None
) -> bytes:
    width = max(4, len(str(len(vehicles))))
    lines = [
        "<routes>",
        f'    <vType id="{BACKGROUND_TYPE}" vClass="passenger" color="0.6,0.6,0.6"'
        f"{vtype_xml(vtype_attributes)}/>",
    ]
    for i, (depart, edges) in enumerate(vehicles, start=1):
        # Insert on the lane that suits the route, at the highest safe speed, so insertion
        # keeps up at peak rates (as SUMO's own background traffic in tools/game/A10KW does).
        lines.append(
            f'    <vehicle id="{ID_PREFIX}{i:0{width}d}" type="{BACKGROUND_TYPE}" '
            f'depart="{depart:.2f}" departLane="best" departSpeed="max">'
            f"<route edges={quoteattr(edges)}/></vehicle>"
        )
    lines.append("</routes>")
    return ("\n".join(lines) + "\n").encode("utf-8")


def write_background_routes(
    net_file: Path,
    out_dir: Path,
    begin_s: float,
    end_s: float,
    vehicles_per_hour: float,
    profile: Sequence[float],
    scale: float,
    seed: int,
    min_distance_m: float = 300.0,
    vtype_attributes: dict[str, str] | None = None,
    weights: tuple[list[str], Any] | None = None,
) -> BackgroundRoutes | None:
    """Write ``out_dir/background.rou.xml``: background cars departing in ``[begin_s, end_s)``.

    None (and no file) when ``scale`` is 0 or no vehicle is expected. The same inputs give the
    same file byte for byte. Trips duarouter cannot route (no path between their edges) are left
    out and counted in ``dropped``.

    The time-of-day profile is one randomTrips call with one ``--insertion-rate`` per hour: its
    own support for time-varying rates, over the whole hours that cover the window, then cut to
    the window. This is simpler and faster than one call per hour piece (each call reads the
    network twice, in randomTrips and in duarouter: about 2.5 s for San Francisco), and it keeps
    every hour's
    departures on the hour's own grid (first at the full hour, then every 3600 / rate s), so a
    piece of an hour gets its share of the hourly rate within one vehicle. Cutting an hour into
    shorter equal intervals instead would round up once per interval. The price is routing the
    trips of the partial first and last hours that fall outside the window.

    ``weights`` (edge ids and a weight each, :mod:`rhcsumo.demand.background_weights`) draws
    the trips' sources and destinations by weight instead of uniformly.
    """
    started = time.perf_counter()
    pieces = departures_per_hour(begin_s, end_s, vehicles_per_hour, profile, scale)
    expected = sum(rate * (stop - start) / HOUR_S for start, stop, rate in pieces)
    if scale == 0 or expected == 0:
        return None
    net_file = Path(net_file)
    if not net_file.is_file():
        raise NetworkError(f"background traffic: network file not found: {net_file}")
    net_file = net_file.resolve()  # randomTrips runs in a temporary folder
    # The pieces are exactly the hours from floor(begin) to ceil(end), in order.
    span_begin_s = math.floor(begin_s / HOUR_S) * HOUR_S
    span_end_s = span_begin_s + len(pieces) * HOUR_S
    rates = [rate for _, _, rate in pieces]

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / ROUTE_FILE
    home = ensure_sumo_home()
    random_trips = home / "tools" / "randomTrips.py"
    if not random_trips.is_file():
        raise SimulationError(f"SUMO's randomTrips.py not found at {random_trips}")

    with tempfile.TemporaryDirectory(prefix=".background-", dir=out_dir) as tmp:
        trips_file = Path(tmp) / "trips.xml"
        routed_file = Path(tmp) / "routes.rou.xml"
        prefix = None
        if weights is not None:
            prefix = Path(tmp) / "weights"
            write_weight_files(prefix, *weights)
        command = background_command(
            net_file,
            routed_file,
            span_begin_s,
            span_end_s,
            rates,
            seed,
            trips_file=trips_file,
            min_distance_m=min_distance_m,
            threads=min(_MAX_THREADS, os.cpu_count() or 1),
            random_trips=random_trips,
            weights_prefix=prefix,
        )
        result = subprocess.run(command, cwd=tmp, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise SimulationError(
                f"randomTrips failed on {net_file} (exit {result.returncode}): "
                f"{_last_error_line(result.stderr)}"
            )
        if not routed_file.is_file() or not trips_file.is_file():
            raise SimulationError(
                f"duarouter wrote no routes for {net_file}: {_last_error_line(result.stderr)}"
            )
        trips = _read_trip_departures(trips_file)
        routed = _read_routes(routed_file)

    def in_window(t: float) -> bool:
        return begin_s <= t < end_s

    kept = sorted(
        ((depart, edges) for _, depart, edges in routed if in_window(depart)),
        key=lambda v: v[0],  # stable: equal departures keep randomTrips' order
    )
    dropped = sum(1 for t in trips.values() if in_window(t)) - len(kept)
    per_hour = [0] * len(pieces)
    for depart, _ in kept:
        per_hour[min(len(pieces) - 1, int((depart - span_begin_s) // HOUR_S))] += 1
    atomic_write_bytes(path, _routes_xml(kept, vtype_attributes))
    elapsed = time.perf_counter() - started
    log.info(
        "background traffic: %d vehicles (%.0f expected, %d unroutable dropped) in %s, %.1f s",
        len(kept),
        expected,
        dropped,
        path,
        elapsed,
    )
    return BackgroundRoutes(
        path=path,
        vehicles=len(kept),
        dropped=dropped,
        pieces=tuple(pieces),
        per_hour=tuple(per_hour),
        expected_vehicles=expected,
        commands=(tuple(command),),
        elapsed_s=elapsed,
    )
