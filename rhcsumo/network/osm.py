"""Build a SUMO network from an OpenStreetMap extract that taxis can use everywhere.

Pass 1 runs netconvert on the OSM file. The edges a taxi may drive (non-internal, allowing vClass
taxi) and the connections between them that a taxi may take form a directed graph; only its
largest strongly connected component is kept, so that every kept edge can be reached from every
other one. Pass 2 runs netconvert on the pass-1 network with that edge list. Removing edges can
leave new dead ends, so the check and pass 2 repeat until the network is strongly connected.

The output is ``<out_dir>/<name>.net.xml.gz`` and ``<out_dir>/build-report.json``, each written
under a temporary name first and then renamed, so a failed build never leaves half a file.
"""

from __future__ import annotations

import math
import os
import shlex
import subprocess
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rhcsumo.errors import NetworkError, clip
from rhcsumo.files import write_json
from rhcsumo.network.graph import largest_strongly_connected
from rhcsumo.network.patched import apply_corrections
from rhcsumo.network.road import MIN_EDGE_LENGTH_M
from rhcsumo.network.speeds import SpeedPatch
from rhcsumo.sim.sumo_home import ensure_sumo_home, sumo_binary

# Checked with SUMO 1.28 on ../shared/data/osm/sf-north.osm (see ../shared/data/README.md).
# Not used, on purpose: --osm.all-attributes (every OSM tag as an edge parameter: a bigger file
# that nothing reads), --keep-edges.components (weakly connected only; strong connectivity is
# done here), --proj.utm (already netconvert's default for OSM input, which keeps the geo
# reference that sumolib's convertLonLat2XY needs), --output.street-names (handy, but it also
# stops --geometry.remove from joining edges across a change of name: 5,247 instead of 5,172
# edges on sf-north).
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--geometry.remove",  # join edges split only by shape nodes: fewer, longer edges
    "--roundabouts.guess",  # right of way inside roundabouts
    "--ramps.guess",  # motorway on- and off-ramps
    "--junctions.join",  # one junction for the clusters of nodes OSM draws at big crossings
    "--tls.guess-signals",  # signals tagged on the approach nodes control the junction
    "--tls.discard-simple",  # no traffic light at a plain junction of two roads
    "--tls.join",  # one traffic light for a cluster of signalled nodes
    # Keep the edges a taxi may use (the README's list says 'passenger'; on sf-north both keep
    # the same 5,172 edges, but 'taxi' is what the component check below asks for).
    "--keep-edges.by-vclass",
    "taxi",
)

# Pass 2 reads the pass-1 network back with --sumo-net-file (which keeps its connections, turns
# and offset) and --keep-edges.input-file. Its traffic-light programs would keep the signal
# states of links that were removed, so a light whose approach was dropped would still spend a
# phase on it (20 lights on sf-north; SUMO warns "Unused states in tlLogic"). Rebuilding the
# programs changes exactly those and leaves the others as they were.
PASS2_OPTIONS: tuple[str, ...] = ("--tls.rebuild",)

VCLASS = "taxi"
REPORT_FILE = "build-report.json"
# Pass 2 removes edges, which could leave new dead ends; then it runs again, at most this often.
# (netconvert keeps the loaded connections, so one round has been enough so far.)
MAX_ROUNDS = 5
# netconvert's own messages for an input without any road it could import.
_NO_ROADS = ("No nodes loaded", "No edges loaded")


@dataclass(frozen=True)
class BuildReport:
    """What a network build did and what it produced (lengths in km, lon/lat in degrees)."""

    osm_path: str
    network_path: str
    sumo_version: str
    commands: tuple[str, ...]  # netconvert calls, in order, each run in the build's temp folder
    rounds: int  # pass-2 runs until the taxi edges were strongly connected (0: none needed)
    junctions: int
    edges: int  # non-internal edges
    taxi_edges: int  # ... of them allowing vClass taxi
    taxi_stop_edges: int  # ... and long enough for a stop: what load_network keeps
    road_km: float  # sum of the lengths of non-internal edges
    taxi_road_km: float
    traffic_lights: int
    imported_edges: int  # non-internal edges after pass 1
    imported_km: float
    dropped_edges: int  # pass-1 edges not in the result (outside the largest component)
    dropped_km: float
    lonlat_bbox: tuple[float, float, float, float]  # lon_min, lat_min, lon_max, lat_max
    osm_bounds: tuple[float, float, float, float] | None  # the extract's <bounds>, same order
    projection: str  # proj.4 string of the network's location element
    elapsed_s: float
    speed_limits: str = "none"  # the table of rhcsumo.network.speeds applied in the last pass
    speed_limited_edges: int = 0  # edges without an OSM maxspeed that got the table's speed
    speed_limited_km: dict[str, float] = field(default_factory=dict)  # their km per type

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lines(self) -> list[str]:
        lon0, lat0, lon1, lat1 = self.lonlat_bbox
        dropped_pct = 100.0 * self.dropped_edges / max(self.imported_edges, 1)
        return [
            f"{self.osm_path} -> {self.network_path} ({self.sumo_version})",
            f"junctions: {self.junctions:,}, traffic lights: {self.traffic_lights:,}",
            f"edges: {self.edges:,} ({self.road_km:.1f} km); usable by taxis: "
            f"{self.taxi_edges:,} ({self.taxi_road_km:.1f} km), "
            f"{self.taxi_stop_edges:,} of them at least {MIN_EDGE_LENGTH_M:g} m long",
            f"dropped outside the largest strongly connected component: "
            f"{self.dropped_edges:,} of {self.imported_edges:,} edges ({dropped_pct:.1f}%, "
            f"{self.dropped_km:.1f} of {self.imported_km:.1f} km) in {self.rounds} round(s)",
            f"lon/lat box: lon {lon0:.4f} to {lon1:.4f}, lat {lat0:.4f} to {lat1:.4f}",
            f"speed limits where OSM has none: {self.speed_limits} "
            f"({self.speed_limited_edges:,} edges, {sum(self.speed_limited_km.values()):.1f} km)",
            f"built in {self.elapsed_s:.1f} s",
        ]


def build_network(
    osm_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    name: str | None = None,
    speed_limits: str = "none",
) -> BuildReport:
    """Build ``<out_dir>/<name>.net.xml.gz`` from an OSM extract and write the build report.

    ``speed_limits`` names a table of :mod:`rhcsumo.network.speeds` (``us-ca``): a last pass
    gives the edges whose OSM way has no ``maxspeed`` the jurisdiction's legal default instead
    of SUMO's type map speed; ``none`` (the default) keeps SUMO's. ``name`` defaults to the OSM
    file's name without ``.osm`` (and ``.gz``/``.bz2``/``.xml``).
    Raises NetworkError for a missing or unreadable OSM file, a netconvert failure, an extract
    without a road a taxi can use, or a result that lost its geo reference.
    """
    start = time.perf_counter()
    osm_path = Path(osm_path)
    out_dir = Path(out_dir)
    _check_readable(osm_path)
    name = name if name is not None else _stem(osm_path)
    if not name or name in (".", "..") or "/" in name or os.sep in name or "\0" in name:
        raise NetworkError(f"network name must be a plain file name (got {clip(name)})")
    if len(os.fsencode(name)) > 100:
        raise NetworkError(f"network name must be at most 100 bytes (got {len(name)} characters)")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NetworkError(f"cannot create the output folder {out_dir}: {exc.strerror}") from None
    target = out_dir / f"{name}.net.xml.gz"
    netconvert = sumo_binary("netconvert")
    version = _sumo_version(netconvert)
    commands: list[str] = []

    with tempfile.TemporaryDirectory(prefix=f".{name}-build-", dir=out_dir) as tmp:
        work = Path(tmp)
        current = work / "pass1.net.xml.gz"
        argv = [netconvert, "--osm-files", str(osm_path.resolve()), *NETCONVERT_OPTIONS]
        argv += ["--output-file", current.name]
        _run_netconvert(argv, work, osm_path)
        commands.append(_display(argv, osm_path))
        imported = _read_net(current, osm_path)
        if not any(_taxi_usable(e) for e in imported.getEdges(withInternal=False)):
            raise NetworkError(f"{osm_path}: netconvert built no edge that allows vClass taxi")

        net = imported
        rounds = 0
        while True:
            ids, successors = taxi_graph(net)
            if not ids:
                raise NetworkError(
                    f"{osm_path}: no edge usable by taxis is left after round {rounds}"
                )
            keep = largest_strongly_connected(successors)
            if len(keep) == len(ids) == len(net.getEdges(withInternal=False)):
                break
            if rounds == MAX_ROUNDS:
                raise NetworkError(
                    f"{osm_path}: taxi edges still not strongly connected after {rounds} rounds "
                    f"of netconvert ({len(keep)} of {len(ids)} in the largest component)"
                )
            rounds += 1
            keep_file = work / f"keep-{rounds}.txt"
            keep_file.write_text("".join(f"{ids[i]}\n" for i in keep), encoding="utf-8")
            result = work / f"pass2-{rounds}.net.xml.gz"
            argv = [netconvert, "--sumo-net-file", current.name, *PASS2_OPTIONS]
            argv += ["--keep-edges.input-file", keep_file.name, "--output-file", result.name]
            _run_netconvert(argv, work, osm_path)
            commands.append(_display(argv, osm_path))
            current = result
            net = _read_net(current, osm_path)

        _check_geo_reference(imported, net, osm_path)
        result = work / "speeds.net.xml.gz"
        corrections = apply_corrections(net, current, result, speed_limits)
        if corrections.command:  # the last pass: legal speed limits where OSM has none
            commands.append(shlex.join(corrections.command))
            current = result
            net = _read_net(current, osm_path)
            _check_geo_reference(imported, net, osm_path)
        report = _report(
            osm_path=osm_path,
            target=target,
            version=version,
            commands=commands,
            rounds=rounds,
            imported=imported,
            net=net,
            elapsed_s=time.perf_counter() - start,
            speed_limits=corrections.speeds,
        )
        os.replace(current, target)
    write_json(out_dir / REPORT_FILE, report.to_dict())
    return report


def taxi_graph(net: Any) -> tuple[list[str], list[list[int]]]:
    """Edge ids (sorted) and, per edge, the indices of the edges a taxi can turn into.

    An arc a -> b exists when some connection from a to b goes from a lane that allows taxis to
    a lane that allows taxis and the connection itself allows taxis (sumolib's
    ``getAllowedOutgoing``). U-turn connections count: they keep two-way dead ends usable.
    """
    edges = sorted(
        (e for e in net.getEdges(withInternal=False) if _taxi_usable(e)), key=lambda e: e.getID()
    )
    position = {e.getID(): i for i, e in enumerate(edges)}
    successors = [
        sorted(
            {
                position[to.getID()]
                for to in edge.getAllowedOutgoing(VCLASS)
                if to.getID() in position
            }
        )
        for edge in edges
    ]
    return [e.getID() for e in edges], successors


def _taxi_usable(edge: Any) -> bool:
    return edge.getFunction() != "internal" and edge.allows(VCLASS)


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".gz", ".bz2"):
        name = name.removesuffix(suffix)
    for suffix in (".xml", ".osm"):
        name = name.removesuffix(suffix)
    return name


def _check_readable(osm_path: Path) -> None:
    if not osm_path.is_file():
        raise NetworkError(f"OSM file not found: {osm_path}")
    try:
        with osm_path.open("rb") as handle:
            handle.read(1)
    except OSError as exc:
        raise NetworkError(f"cannot read the OSM file {osm_path}: {exc.strerror}") from None


def _sumo_version(netconvert: str) -> str:
    done = subprocess.run([netconvert, "--version"], capture_output=True, text=True, check=False)
    first = done.stdout.strip().splitlines()[:1]
    return first[0].removeprefix("Eclipse ") if first else "netconvert (unknown version)"


def _netconvert_env() -> dict[str, str]:
    """The environment for netconvert: SUMO_HOME, and PROJ's data folder of the SUMO build.

    The wheel's netconvert links PROJ 6, which reads PROJ_LIB; PROJ_DATA is the newer name
    (PROJ 9.1+). Both point at the proj.db that ships with SUMO, whatever the user's shell says,
    so that netconvert never warns "Cannot find proj.db".
    """
    home = ensure_sumo_home()
    proj = str(home / "data" / "proj")
    return {**os.environ, "SUMO_HOME": str(home), "PROJ_DATA": proj, "PROJ_LIB": proj}


def _run_netconvert(
    argv: list[str], cwd: Path, osm_path: Path, failed: str = "netconvert failed"
) -> None:
    """Run netconvert in ``cwd``; a NetworkError naming ``osm_path`` (the input) and what
    ``failed`` if it fails or writes no ``--output-file``."""
    out = Path(cwd) / argv[argv.index("--output-file") + 1]
    done = subprocess.run(
        argv, cwd=cwd, env=_netconvert_env(), capture_output=True, text=True, check=False
    )
    if done.returncode == 0 and out.is_file():
        return
    message = netconvert_error(done.stderr, done.stdout) or f"exit status {done.returncode}"
    if message.startswith(_NO_ROADS):
        raise NetworkError(
            f"{osm_path}: no road that a taxi can use in this extract (netconvert: {message})"
        )
    raise NetworkError(f"{osm_path}: {failed}: {message}")


def netconvert_error(stderr: str, stdout: str = "") -> str:
    """The last error netconvert reported, on one line, with its file and line details.

    netconvert writes ``Error: what`` and then indented details (``In file ...``, ``At
    line/column ...``), and finishes with ``Quitting (on error).``. Without an ``Error:`` line
    the last line that is neither a warning nor that ending is returned.
    """
    lines = [line.rstrip() for line in (stderr + "\n" + stdout).splitlines()]
    errors: list[list[str]] = []
    for line in lines:
        if line.startswith("Error:"):
            errors.append([line.removeprefix("Error:").strip()])
        elif errors and line.startswith((" ", "\t")) and line.strip():
            errors[-1].append(line.strip())
    if errors:
        what, *details = errors[-1]
        return f"{what} ({', '.join(details)})" if details else what
    rest = [
        line.strip()
        for line in lines
        if line.strip() and not line.startswith("Warning:") and "Quitting" not in line
    ]
    return rest[-1] if rest else ""


def _display(argv: list[str], osm_path: Path) -> str:
    """A command as the report shows it: 'netconvert' and the OSM path as the user gave it."""
    shown = [
        "netconvert",
        *(str(osm_path) if a == str(osm_path.resolve()) else a for a in argv[1:]),
    ]
    return shlex.join(shown)


def _read_net(path: Path, osm_path: Path) -> Any:
    ensure_sumo_home()
    import sumolib

    try:
        return sumolib.net.readNet(str(path), withInternal=False)
    except Exception as exc:  # sumolib raises bare xml/SAX errors on malformed files
        raise NetworkError(
            f"{osm_path}: cannot read netconvert's output {path.name} ({exc})"
        ) from None


def _check_geo_reference(imported: Any, net: Any, osm_path: Path) -> None:
    """The result keeps pass 1's projection and offset, and the junctions stayed in place."""
    if not imported.hasGeoProj():
        raise NetworkError(f"{osm_path}: netconvert wrote no geo projection (location element)")
    before, after = imported._location, net._location  # sumolib has no public getter for all
    for key in ("projParameter", "netOffset"):
        if after.get(key) != before.get(key):
            raise NetworkError(
                f"{osm_path}: the geo reference changed in pass 2 ({key} {before.get(key)!r} -> "
                f"{after.get(key)!r})"
            )
    moved = [
        node.getID()
        for node in net.getNodes()
        if imported.hasNode(node.getID())
        and math.dist(node.getCoord()[:2], imported.getNode(node.getID()).getCoord()[:2]) > 0.01
    ]
    if moved:
        raise NetworkError(
            f"{osm_path}: {len(moved)} junctions moved in pass 2 (for example {moved[0]!r})"
        )


def lonlat_bbox(net: Any) -> tuple[float, float, float, float]:
    """lon_min, lat_min, lon_max, lat_max over the junctions and edge shapes of a network."""
    points = [node.getCoord()[:2] for node in net.getNodes()]
    for edge in net.getEdges(withInternal=False):
        points.extend(p[:2] for p in edge.getShape())
    xy = np.asarray(points, dtype=float) - np.asarray(net.getLocationOffset())
    lon, lat = net.getGeoProj()(xy[:, 0], xy[:, 1], inverse=True)
    return (float(np.min(lon)), float(np.min(lat)), float(np.max(lon)), float(np.max(lat)))


def osm_bounds(osm_path: Path) -> tuple[float, float, float, float] | None:
    """The ``<bounds>`` of an OSM file (lon_min, lat_min, lon_max, lat_max), if it comes first."""
    try:
        for _, element in ET.iterparse(osm_path, events=("start",)):
            if element.tag == "bounds":
                a = element.attrib
                return (
                    float(a["minlon"]),
                    float(a["minlat"]),
                    float(a["maxlon"]),
                    float(a["maxlat"]),
                )
            if element.tag in ("node", "way", "relation"):
                return None
    except (ET.ParseError, KeyError, ValueError, OSError):
        return None
    return None


def _km(edges: Sequence[Any]) -> float:
    return sum(e.getLength() for e in edges) / 1000.0


def _report(
    *,
    osm_path: Path,
    target: Path,
    version: str,
    commands: list[str],
    rounds: int,
    imported: Any,
    net: Any,
    elapsed_s: float,
    speed_limits: SpeedPatch,
) -> BuildReport:
    edges = net.getEdges(withInternal=False)
    taxi = [e for e in edges if _taxi_usable(e)]
    kept = {e.getID() for e in edges}
    before = imported.getEdges(withInternal=False)
    dropped = [e for e in before if e.getID() not in kept]
    return BuildReport(
        osm_path=str(osm_path),
        network_path=str(target),
        sumo_version=version,
        commands=tuple(commands),
        rounds=rounds,
        junctions=len(net.getNodes()),
        edges=len(edges),
        taxi_edges=len(taxi),
        taxi_stop_edges=sum(e.getLength() >= MIN_EDGE_LENGTH_M for e in taxi),
        road_km=round(_km(edges), 3),
        taxi_road_km=round(_km(taxi), 3),
        traffic_lights=len(net.getTrafficLights()),
        imported_edges=len(before),
        imported_km=round(_km(before), 3),
        dropped_edges=len(dropped),
        dropped_km=round(_km(dropped), 3),
        lonlat_bbox=tuple(round(v, 6) for v in lonlat_bbox(net)),
        osm_bounds=osm_bounds(osm_path),
        projection=net._location.get("projParameter", ""),
        elapsed_s=round(elapsed_s, 2),
        speed_limits=speed_limits.table,
        speed_limited_edges=len(speed_limits.edges),
        speed_limited_km=speed_limits.km_by_type,
    )
