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
import subprocess
import tempfile
from pathlib import Path

from rhcsumo.errors import NetworkError
from rhcsumo.files import sha256_of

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
    from rhcsumo.network.junctions import all_way_stop_nodes, net_nodes, nodes_xml
    from rhcsumo.network.osm import _netconvert_env, _read_net, netconvert_error
    from rhcsumo.network.speeds import net_edges, speed_patch, sumo_typemap, type_speeds
    from rhcsumo.sim.sumo_home import sumo_binary

    net = _read_net(network_file, network_file)
    edges = speed_patch(net_edges(net), type_speeds(sumo_typemap()), speed_limits)
    stops = all_way_stop_nodes(net_nodes(net)) if all_way_stops == "minor" else []
    with tempfile.TemporaryDirectory(prefix=".patch-", dir=target.parent) as tmp:
        work = Path(tmp)
        argv = [sumo_binary("netconvert"), "--sumo-net-file", str(network_file.resolve())]
        if edges.edges:
            (work / "speeds.edg.xml").write_text(edges.patch_xml(), encoding="utf-8")
            argv += ["--edge-files", "speeds.edg.xml"]
        if stops:
            (work / "stops.nod.xml").write_text(nodes_xml(stops), encoding="utf-8")
            argv += ["--node-files", "stops.nod.xml"]
        if tls_cycle_s is not None:
            argv += ["--tls.rebuild", "--tls.cycle.time", f"{tls_cycle_s:g}"]
        argv += ["--output-file", "patched.net.xml.gz"]
        done = subprocess.run(
            argv, cwd=work, env=_netconvert_env(), capture_output=True, text=True, check=False
        )
        if done.returncode != 0 or not (work / "patched.net.xml.gz").is_file():
            message = netconvert_error(done.stderr, done.stdout) or f"exit {done.returncode}"
            raise NetworkError(
                f"{network_file}: applying the plant's corrections failed: {message}"
            )
        os.replace(work / "patched.net.xml.gz", target)
    log.info(
        "network %s: speed limits %s on %d edges, %d all-way stops, light cycles %s -> %s",
        network_file.name,
        speed_limits,
        len(edges.edges),
        len(stops),
        "as built" if tls_cycle_s is None else f"{tls_cycle_s:g} s",
        target,
    )
