"""A network with the plant's corrections applied (``network.speed_limits``,
``network.all_way_stops``, ``network.tls_cycle_s``): the same edges, junctions and traffic
lights as the file, with legal speed limits where OSM has none (:mod:`rhcsumo.network.speeds`),
all-way stops at minor crossings (:mod:`rhcsumo.network.junctions`) and the lights' programs
rebuilt with another cycle.

netconvert applies them (``--sumo-net-file`` with ``--edge-files`` and ``--node-files``, about
2 s on sf-north) into ``<cache>/networks/``, keyed on the file's SHA-256 and the corrections,
so every run after the first reads the cached file. Two runs that make it at once each write a
temporary file and rename it: both get a complete file.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rhcsumo.files import sha256_of
from rhcsumo.network.speeds import SpeedPatch

log = logging.getLogger(__name__)

PATCH_VERSION = 1  # bump when what a correction changes changes


def patched_network(
    network_file: Path,
    speed_limits: str,
    all_way_stops: str,
    cache_dir: Path,
    tls_cycle_s: float | None = None,
) -> Path:
    """The network file with the corrections (the file itself when there is none):
    ``tls_cycle_s`` rebuilds every traffic light's program with that cycle."""
    if speed_limits == "none" and all_way_stops == "none" and tls_cycle_s is None:
        return Path(network_file)
    what = f"{speed_limits}|{all_way_stops}|{tls_cycle_s}|{PATCH_VERSION}"
    key = hashlib.sha256(f"{sha256_of(network_file)}|{what}".encode()).hexdigest()[:16]
    stem = Path(network_file).name.removesuffix(".gz").removesuffix(".net.xml")
    target = Path(cache_dir) / "networks" / f"{stem}-{key}.net.xml.gz"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    _build(Path(network_file), speed_limits, all_way_stops, tls_cycle_s, target)
    return target


def _build(
    network_file: Path,
    speed_limits: str,
    all_way_stops: str,
    tls_cycle_s: float | None,
    target: Path,
) -> None:
    from rhcsumo.network.road import read_sumolib_net

    net = read_sumolib_net(network_file)
    done = apply_corrections(net, network_file, target, speed_limits, all_way_stops, tls_cycle_s)
    log.info(
        "network %s: speed limits %s on %d edges, %d all-way stops, light cycles %s -> %s",
        network_file.name,
        speed_limits,
        len(done.speeds.edges),
        len(done.stops),
        "as built" if tls_cycle_s is None else f"{tls_cycle_s:g} s",
        target,
    )


@dataclass(frozen=True)
class Corrections:
    """What :func:`apply_corrections` changed, and the netconvert call (empty: none)."""

    speeds: SpeedPatch
    stops: tuple[str, ...]
    command: tuple[str, ...]


def apply_corrections(
    net: Any,
    network_file: Path,
    target: Path,
    speed_limits: str,
    all_way_stops: str = "none",
    tls_cycle_s: float | None = None,
) -> Corrections:
    """Write ``target``: ``network_file`` (read as ``net``, sumolib) with the corrections, by
    one netconvert call; nothing is written when no correction changes anything. Used here and
    by the last pass of :func:`rhcsumo.network.osm.build_network`."""
    from rhcsumo.network.junctions import all_way_stop_nodes, net_nodes, nodes_xml
    from rhcsumo.network.osm import _run_netconvert
    from rhcsumo.network.speeds import net_edges, speed_patch, sumo_typemap, type_speeds

    if speed_limits == "none":  # nothing to compare with SUMO's type map
        edges = SpeedPatch("none", (), {})
    else:
        edges = speed_patch(net_edges(net), type_speeds(sumo_typemap()), speed_limits)
    from rhcsumo.sim.sumo_home import sumo_binary

    stops = tuple(all_way_stop_nodes(net_nodes(net))) if all_way_stops == "minor" else ()
    options: list[str] = []
    files: dict[str, str] = {}
    if edges.edges:
        files["speeds.edg.xml"] = edges.patch_xml()
        options += ["--edge-files", "speeds.edg.xml"]
    if stops:
        files["stops.nod.xml"] = nodes_xml(list(stops))
        options += ["--node-files", "stops.nod.xml"]
    if tls_cycle_s is not None:
        options += ["--tls.rebuild", "--tls.cycle.time", f"{tls_cycle_s:g}"]
    if not options:
        return Corrections(edges, stops, ())
    with tempfile.TemporaryDirectory(prefix=".patch-", dir=Path(target).parent) as tmp:
        work = Path(tmp)
        for name, text in files.items():
            (work / name).write_text(text, encoding="utf-8")
        argv = [sumo_binary("netconvert"), "--sumo-net-file", str(Path(network_file).resolve())]
        argv += [*options, "--output-file", "patched.net.xml.gz"]
        _run_netconvert(argv, work, network_file, "applying the plant's corrections failed")
        os.replace(work / "patched.net.xml.gz", target)
    shown = ("netconvert", "--sumo-net-file", Path(network_file).name, *options)
    return Corrections(edges, stops, (*shown, "--output-file", Path(target).name))
