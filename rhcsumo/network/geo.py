"""Geography of a geo-referenced SUMO network: longitude/latitude <-> x-y, nearest edges, regions.

Everything goes through sumolib's own projection of the network (``convertLonLat2XY``, the
network's ``<location>``) and its spatial edge lookup (``getNeighboringEdges``, over an rtree
index), restricted to the taxi-usable edges of :class:`rhcsumo.network.road.RoadNetwork`. A point
is *in the network's area* when it lies in the lon/lat box around the network's roads and a
taxi-usable edge is within ``max_snap_m`` of it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from rhcsumo.errors import NetworkError
from rhcsumo.network.osm import lonlat_bbox
from rhcsumo.network.regions import Partition
from rhcsumo.network.road import RoadNetwork, read_sumolib_net

# Radii tried in turn by the neighbouring-edges lookup: most points find a road within 50 m.
_SEARCH_RADII_M = (50.0, 200.0, 800.0)
# Spacing of the points along edge shapes that the fast nearness test uses.
_NEAR_STEP_M = 20.0


@dataclass(frozen=True)
class Snapped:
    """Nearest taxi-usable edge of each point: index into ``network.edge_ids`` (-1 if none within
    reach), distance from the point in metres and the position along the edge."""

    edge: np.ndarray
    distance_m: np.ndarray
    pos_m: np.ndarray


def has_projection(network: RoadNetwork) -> bool:
    """Whether the network has a geo-projection (lon/lat can be placed on it)."""
    return bool(read_sumolib_net(network.path).hasGeoProj())


@dataclass(frozen=True)
class PlainNetwork:
    """A network without a geo-projection, where requests come on its own edges only."""

    network: RoadNetwork
    projected = False


class GeoNetwork:
    """A geo-referenced network: projection, lon/lat boundary and snapping of points to edges."""

    projected = True

    def __init__(self, network: RoadNetwork) -> None:
        self.network = network
        self._net = read_sumolib_net(network.path)
        if not self._net.hasGeoProj():
            raise NetworkError(
                f"{network.path}: the network has no geo-projection (a <location> with "
                "projParameter); build it from OpenStreetMap with build-network"
            )
        self._index = {edge: i for i, edge in enumerate(network.edge_ids)}
        # the lon/lat box around the network's junctions and edge shapes (as build-network reports)
        self.lonlat_bbox = lonlat_bbox(self._net)
        self._midpoint_tree: Any = None  # KD-trees, built on first use
        self._shape_tree: Any = None

    # ------------------------------------------------------------------ projection
    def to_xy(self, lonlat: np.ndarray) -> np.ndarray:
        """(m, 2) lon/lat degrees -> (m, 2) network x-y metres (sumolib's projection)."""
        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        out = np.array([self._net.convertLonLat2XY(lon, lat) for lon, lat in pts], dtype=float)
        return out.reshape(-1, 2)

    def to_lonlat(self, xy: np.ndarray) -> np.ndarray:
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.array([self._net.convertXY2LonLat(x, y) for x, y in pts], dtype=float)
        return out.reshape(-1, 2)

    def in_boundary(self, lonlat: np.ndarray) -> np.ndarray:
        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        lon_min, lat_min, lon_max, lat_max = self.lonlat_bbox
        return (
            (pts[:, 0] >= lon_min)
            & (pts[:, 0] <= lon_max)
            & (pts[:, 1] >= lat_min)
            & (pts[:, 1] <= lat_max)
        )

    def near_network(self, lonlat: np.ndarray, max_snap_m: float) -> np.ndarray:
        """Whether each lon/lat point is in the network's area: in its box and within about
        ``max_snap_m`` of a taxi-usable edge (edge shapes sampled every 20 m, so the distance
        is exact to 10 m). A fast test for many points, e.g. every record of a window; a
        request's point is placed by :meth:`snap`."""
        from scipy.spatial import cKDTree

        pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        inside = self.in_boundary(pts)
        if not inside.any():
            return inside
        if self._shape_tree is None:
            samples = []
            for edge_id in self.network.edge_ids:
                shape = np.asarray(self._net.getEdge(edge_id).getShape(), dtype=float)
                for a, b in itertools.pairwise(shape):
                    k = max(int(np.ceil(np.hypot(*(b - a)) / _NEAR_STEP_M)), 1)
                    samples.append(a + np.outer(np.arange(k) / k, b - a))
                samples.append(shape[-1:])
            self._shape_tree = cKDTree(np.concatenate(samples))
        distance, _ = self._shape_tree.query(self.to_xy(pts[inside]))
        out = np.zeros(len(pts), dtype=bool)
        out[np.flatnonzero(inside)] = distance <= max_snap_m + _NEAR_STEP_M / 2
        return out

    # ------------------------------------------------------------------ snapping
    def snap(self, xy: np.ndarray, max_snap_m: float) -> Snapped:
        """Nearest taxi-usable edge within ``max_snap_m`` of each x-y point (sumolib lookup)."""
        from sumolib.geomhelper import polygonOffsetWithMinimumDistanceToPoint

        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        edge = np.full(len(pts), -1, dtype=np.int64)
        dist = np.full(len(pts), np.inf)
        pos = np.zeros(len(pts))
        radii = [r for r in _SEARCH_RADII_M if r < max_snap_m] + [max_snap_m]
        for i, (x, y) in enumerate(pts):
            for radius in radii:
                found = [
                    (d, e.getID(), e)
                    for e, d in self._net.getNeighboringEdges(x, y, radius)
                    if e.getID() in self._index
                ]
                if found:
                    d, edge_id, e = min(found, key=lambda item: (item[0], item[1]))
                    edge[i], dist[i] = self._index[edge_id], d
                    offset = polygonOffsetWithMinimumDistanceToPoint((x, y), e.getShape())
                    pos[i] = offset
                    break
        length = self.network.edge_length_m
        has = edge >= 0
        # a stop needs room on its edge: keep positions 1 m inside both ends
        pos[has] = np.clip(pos[has], 1.0, np.maximum(length[edge[has]] - 1.0, 1.0))
        return Snapped(edge, dist, pos)

    def nearest_midpoint_edge(self, xy: np.ndarray) -> np.ndarray:
        """Index of the taxi-usable edge whose midpoint is nearest (any distance): where a point
        outside the network goes, which is an edge at the network's boundary."""
        from scipy.spatial import cKDTree

        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self._midpoint_tree is None:
            self._midpoint_tree = cKDTree(self.network.edge_mid_xy)
        if not len(pts):
            return np.zeros(0, dtype=np.int64)
        return self._midpoint_tree.query(pts)[1].astype(np.int64)

    # ------------------------------------------------------------------ regions
    def edge_lonlat(self) -> np.ndarray:
        """(E, 2) lon/lat of each taxi-usable edge's midpoint."""
        return self.to_lonlat(self.network.edge_mid_xy)

    def edge_regions(self, partition: Partition) -> np.ndarray:
        """Region of each taxi-usable edge (by its midpoint, in lon/lat); -1 outside all."""
        return partition.region_of(self.edge_lonlat(), clip=False)


class XYRegions:
    """A lon/lat partition seen from network x-y: what the controller needs for taxi positions.

    A grid clips points just outside its box inwards (a taxi on an edge at the rim still counts);
    other partitions give -1 there.
    """

    def __init__(self, geo: GeoNetwork, partition: Partition) -> None:
        self.geo = geo
        self.lonlat = partition
        self._clip = partition.to_dict().get("kind") == "grid"

    @property
    def n(self) -> int:
        return self.lonlat.n

    def region_of(self, xy: np.ndarray, *, clip: bool = False) -> np.ndarray:
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        if pts.size == 0:
            return np.zeros(0, dtype=np.int64)
        return self.lonlat.region_of(self.geo.to_lonlat(pts), clip=self._clip)

    def centres(self) -> np.ndarray:
        return self.geo.to_xy(self.lonlat.centres())

    def to_dict(self) -> dict:
        return self.lonlat.to_dict()
