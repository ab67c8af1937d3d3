"""Road networks: read a SUMO ``.net.xml[.gz]`` with sumolib, or generate a grid with netgenerate.

The result is plain arrays over the edges a taxi can use, so that regions, demand and fleet
placement are pure functions that never need a running SUMO.
"""

from __future__ import annotations

import functools
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rhcsumo.config.sections import GridGeneratorConfig
from rhcsumo.errors import NetworkError
from rhcsumo.network.regions import GridPartition
from rhcsumo.sim.sumo_home import ensure_sumo_home, sumo_binary

# An edge shorter than this cannot hold a pickup or drop-off stop comfortably.
MIN_EDGE_LENGTH_M = 20.0


@dataclass(frozen=True)
class RoadNetwork:
    """The taxi-usable edges of a network: ids, lengths and the x-y of each edge's midpoint."""

    path: Path
    edge_ids: tuple[str, ...]
    edge_length_m: np.ndarray  # (E,)
    edge_mid_xy: np.ndarray  # (E, 2), network coordinates in metres
    bbox: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the whole network

    @property
    def n_edges(self) -> int:
        return len(self.edge_ids)

    def partition(self, rows: int, cols: int) -> GridPartition:
        """The paper's equal-area rows x cols grid over the network's bounding box."""
        return GridPartition(*self.bbox, rows=rows, cols=cols)


@functools.lru_cache(maxsize=2)
def _read_net(path: str) -> Any:
    ensure_sumo_home()
    import sumolib

    try:
        return sumolib.net.readNet(path, withInternal=False)
    except Exception as exc:  # sumolib raises bare xml/SAX errors on malformed files
        raise NetworkError(f"{path}: cannot read the SUMO network ({exc})") from None


def read_sumolib_net(path: Path) -> Any:
    """The sumolib network of a file, read once per process (about 0.9 s for sf-north)."""
    path = Path(path)
    if path.is_dir():
        raise NetworkError(f"network file {path} is a folder; give a .net.xml[.gz] file")
    if not path.is_file():
        raise NetworkError(f"network file not found: {path}")
    return _read_net(str(path.resolve()))


def load_network(path: Path) -> RoadNetwork:
    """Read a SUMO network and keep the non-internal edges that allow vClass taxi."""
    from sumolib.geomhelper import positionAtShapeOffset

    path = Path(path)
    net = read_sumolib_net(path)
    ids: list[str] = []
    lengths: list[float] = []
    mids: list[tuple[float, float]] = []
    for edge in net.getEdges():
        if edge.getFunction() == "internal" or not edge.allows("taxi"):
            continue
        length = edge.getLength()
        if length < MIN_EDGE_LENGTH_M:
            continue
        ids.append(edge.getID())
        lengths.append(length)
        lane_shape = edge.getLane(0).getShape()
        mids.append(positionAtShapeOffset(lane_shape, edge.getLane(0).getLength() / 2))
    if not ids:
        raise NetworkError(
            f"{path}: no edge usable by taxis (non-internal, allows vClass 'taxi', at least "
            f"{MIN_EDGE_LENGTH_M:g} m long)"
        )
    (xmin, ymin), (xmax, ymax) = net.getBBoxXY()
    order = np.argsort(ids)  # a stable order independent of the XML
    return RoadNetwork(
        path=path,
        edge_ids=tuple(ids[i] for i in order),
        edge_length_m=np.asarray(lengths)[order],
        edge_mid_xy=np.asarray(mids, dtype=float)[order],
        bbox=(float(xmin), float(ymin), float(xmax), float(ymax)),
    )


def netgenerate_command(spec: GridGeneratorConfig, out_path: Path) -> list[str]:
    """The netgenerate call for a grid spec (pure; kept separate so it can be shown and tested)."""
    return [
        sumo_binary("netgenerate"),
        "--grid",
        "--grid.x-number",
        str(spec.junctions_x),
        "--grid.y-number",
        str(spec.junctions_y),
        "--grid.length",
        f"{spec.block_length_m:g}",
        "--default.lanenumber",
        str(spec.lanes),
        "--default.speed",
        f"{spec.speed_mps:g}",
        "--default-junction-type",
        "priority",
        "--seed",
        "1",
        "--output-file",
        str(out_path),
    ]


def generate_grid(spec: GridGeneratorConfig, out_path: Path) -> Path:
    """Run netgenerate for a grid spec; return the written network path."""
    out_path.parent.mkdir(parents=True, exist_ok=True)
    command = netgenerate_command(spec, out_path)
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0 or not out_path.is_file():
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        given = ", ".join(f"{k} {v}" for k, v in spec.model_dump().items())
        raise NetworkError(f"network.generator ({given}): netgenerate failed: {tail[0]}")
    return out_path


def edges_by_region(network: RoadNetwork, partition: GridPartition) -> list[np.ndarray]:
    """Per region, the indices into ``network.edge_ids`` of the edges whose midpoint lies in it."""
    region = partition.region_of(network.edge_mid_xy)
    return [np.flatnonzero(region == j) for j in range(partition.n)]
