"""Where background cars start and end when they drive where the traced cabs drove.

``background.routes: traced`` gives SUMO's ``randomTrips.py`` a weight per edge for being a
trip's source and its destination (its ``--weights-prefix`` files) instead of its uniform draw:
the cars then load the streets the cabs use, not the quiet residential grid that makes up most
of the network's length. The weights come from the cabs' GPS records (pure functions):

- the records of the window's hours of day on the other weekdays of the traces (the run's own
  date is left out, as a held-out demand model leaves it out), in the network's box, any state;
- counted in square cells of :data:`CELL_M` metres, and each cell's count shared among the
  edges whose midpoint lies in it in proportion to their length;
- mixed with a uniform share by length (:data:`UNIFORM_SHARE`), so that streets without a cab
  record still see a little traffic.

A GPS record is a sample in time, so a cell's count grows with the cab-time spent in it: slow,
busy streets weigh more than the through-streets of the same volume. That is the intent here
(the cars are to meet the cabs where the cabs lose time), and is said in docs/calibration.md.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd

CELL_M = 100.0
UNIFORM_SHARE = 0.1
SOURCE_SUFFIX, DEST_SUFFIX = ".src.xml", ".dst.xml"  # randomTrips' --weights-prefix files


def edge_weights(
    edge_mid_xy: np.ndarray,
    edge_length_m: np.ndarray,
    points_xy: np.ndarray,
    cell_m: float = CELL_M,
    uniform_share: float = UNIFORM_SHARE,
) -> np.ndarray:
    """A weight per edge, summing to 1: ``(1 - uniform_share)`` shared by the points' cells
    (each cell's share split among the edges whose midpoint is in it, by length) plus
    ``uniform_share`` by length. Points in cells without an edge are not counted; without any
    counted point the weights are uniform by length."""
    mid = np.asarray(edge_mid_xy, float).reshape(-1, 2)
    length = np.asarray(edge_length_m, float)
    uniform = length / length.sum()
    points = np.asarray(points_xy, float).reshape(-1, 2)
    if points.size == 0:
        return uniform
    origin = np.minimum(mid.min(axis=0), points.min(axis=0))
    edge_cell = np.floor((mid - origin) / cell_m).astype(np.int64)
    point_cell = np.floor((points - origin) / cell_m).astype(np.int64)
    width = int(max(edge_cell[:, 0].max(), point_cell[:, 0].max())) + 1
    edge_key = edge_cell[:, 1] * width + edge_cell[:, 0]
    point_key = point_cell[:, 1] * width + point_cell[:, 0]
    cells, edge_index = np.unique(edge_key, return_inverse=True)
    slot = np.searchsorted(cells, point_key)
    found = (slot < cells.size) & (cells[np.minimum(slot, cells.size - 1)] == point_key)
    counts = np.bincount(slot[found], minlength=cells.size).astype(float)
    if counts.sum() == 0:
        return uniform
    cell_length = np.bincount(edge_index, length, minlength=cells.size)
    traced = counts[edge_index] * length / cell_length[edge_index]
    traced /= traced.sum()
    return (1 - uniform_share) * traced + uniform_share * uniform


def traced_points(
    records: pd.DataFrame,
    to_xy,
    lonlat_bbox: tuple[float, float, float, float],
    date: str,
    begin_s: float,
    end_s: float,
) -> np.ndarray:
    """Network x-y of the cabs' records in the window's hours of day (``floor(begin_s / 3600)``
    to ``ceil(end_s / 3600)``, local) on weekdays other than ``date``, inside the box."""
    from rhcsumo.demand import history

    lon0, lat0, lon1, lat1 = lonlat_bbox
    lon, lat = records["lon"].to_numpy(), records["lat"].to_numpy()
    inside = (lon >= lon0) & (lon <= lon1) & (lat >= lat0) & (lat <= lat1)
    local = history.local_seconds(records["time"].to_numpy()[inside])
    day = local // history.SECONDS_PER_DAY
    hour = (local % history.SECONDS_PER_DAY) // 3600
    first, last = int(begin_s // 3600), int(np.ceil(end_s / 3600))
    hours = np.array([h % 24 for h in range(first, max(last, first + 1))])
    keep = np.isin(hour, hours) & ~history.is_weekend_day(day) & (day != history.day_number(date))
    lonlat = np.column_stack([lon[inside][keep], lat[inside][keep]])
    return to_xy(lonlat) if len(lonlat) else np.zeros((0, 2))


def write_weight_files(prefix: Path, edge_ids: list[str], weights: np.ndarray) -> None:
    """randomTrips' source and destination weight files ``<prefix>.src.xml`` and
    ``<prefix>.dst.xml`` (the same weights), edges of weight 0 left out."""
    lines = ["<edgedata>", '    <interval begin="0" end="1e9">']
    lines += [
        f'        <edge id={quoteattr(edge)} value="{w:.9g}"/>'
        for edge, w in zip(edge_ids, weights, strict=True)
        if w > 0
    ]
    lines += ["    </interval>", "</edgedata>"]
    text = "\n".join(lines) + "\n"
    for suffix in (SOURCE_SUFFIX, DEST_SUFFIX):
        Path(f"{prefix}{suffix}").write_text(text, encoding="utf-8")
