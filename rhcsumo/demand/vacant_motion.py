"""How the traced cabs moved while vacant, learned from the traces (pure), for ``trace-cruise``.

A **transition** starts at a vacant record i of a cab (time t_i, position p_i) and lasts the
``horizon_s`` (T) that follow, or less if the cab picks up a passenger sooner:

- **to the horizon**: it ends at the cab's position at t_i + T, interpolated linearly between its
  two records around that time (k, k + 1 with t_k <= t_i + T < t_{k+1}); records i .. k vacant;
- **to a pickup** (``until_pickup``, the default): if the cab's first occupied record j after i
  comes at or before t_i + T, it ends there, at p_j, after t_j - t_i. Learned only from cabs
  that stayed vacant for all of T, the motion would leave out every move that ended in a hail,
  and with them the moves towards where passengers are (a survivor bias);
- without ``until_pickup`` a transition needs the cab vacant through k + 1, as before.

Either way the cab must stay on duty: the records from i to the end are of the same cab, no
two consecutive ones more than ``gap_s`` apart. Its ``path_km`` is the distance along the GPS
samples (straight lines between consecutive records,
:func:`rhcsumo.demand.history.pair_values_per_record`) from p_i to the end, its displacement
the straight line from p_i to the end, its ``duration_s`` T or the time to the pickup.

The **model** (:class:`VacantMotion`) keeps every transition's displacement (network metres)
and duration with its origin's local hour, cell (a square grid of ``cell_m`` over the origins,
in network x-y) and region. A draw for a taxi at x-y in local hour h picks one transition
uniformly from the first pool that has at least ``min_samples`` of them: (h, the taxi's cell),
then (h, its region), then (h), then every transition. A drawn displacement shorter than
``dwell_m`` means the taxi stays where it is for the transition's duration.

Distances along the GPS samples are straight lines in a local plane: x = lon * km per degree of
longitude, y = lat * km per degree of latitude at San Francisco's latitude
(:func:`rhcsumo.demand.history.km_per_degree`), unlike the Manhattan km of
:mod:`rhcsumo.demand.history`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.demand import history
from rhcsumo.errors import TraceError

_EPS = 1e-9


def _same_taxi(records: pd.DataFrame) -> np.ndarray:
    codes = records["taxi"].cat.codes.to_numpy()
    return codes[1:] == codes[:-1]


@dataclass(frozen=True)
class Transitions:
    """One row per transition (module doc): ``origin`` (record index), ``time`` (Unix s of the
    origin), ``lonlat0`` and ``lonlat1`` ((m, 2), start and end), ``path_km`` and
    ``duration_s``."""

    origin: np.ndarray
    time: np.ndarray
    lonlat0: np.ndarray
    lonlat1: np.ndarray
    path_km: np.ndarray
    duration_s: np.ndarray

    def __len__(self) -> int:
        return int(self.origin.size)

    def subset(self, mask: np.ndarray) -> Transitions:
        """The transitions where ``mask`` is true."""
        return Transitions(
            self.origin[mask],
            self.time[mask],
            self.lonlat0[mask],
            self.lonlat1[mask],
            self.path_km[mask],
            self.duration_s[mask],
        )


def _empty_transitions() -> Transitions:
    empty = np.zeros((0, 2))
    ints = np.zeros(0, np.int64)
    return Transitions(ints, ints.copy(), empty, empty.copy(), np.zeros(0), np.zeros(0))


def vacant_transitions(
    records: pd.DataFrame,
    horizon_s: float,
    gap_s: float = history.DEFAULT_GAP_S,
    origins: np.ndarray | None = None,
    until_pickup: bool = True,
) -> Transitions:
    """Every transition of ``records`` (sorted by taxi, then time) over ``horizon_s`` (module
    doc), from the vacant records where ``origins`` (a boolean mask, default all) is true."""
    if not horizon_s > 0:
        raise ValueError(f"horizon_s must be > 0 (got {horizon_s})")
    m = len(records)
    if m < 2:
        return _empty_transitions()
    time = records["time"].to_numpy().astype(np.int64)
    occupied = records["occupied"].to_numpy() != 0
    lonlat = np.column_stack([records["lon"].to_numpy(), records["lat"].to_numpy()])
    codes = records["taxi"].cat.codes.to_numpy().astype(np.int64)
    on_duty = _same_taxi(records) & (np.diff(time) <= gap_s)  # pair (j, j + 1): same cab, no gap
    good = on_duty & ~occupied[:-1] & ~occupied[1:]  # ... and vacant at both ends
    bad_before = np.concatenate([[0], np.cumsum(~good)])  # bad pairs among 0 .. j - 1
    (km,) = history.pair_values_per_record(records, gap_s, ("straight_km",))
    km_before = np.concatenate([[0.0], np.cumsum(km)])
    wanted = np.ones(m, dtype=bool) if origins is None else np.asarray(origins, dtype=bool)
    candidates = np.flatnonzero(~occupied & wanted)
    span = int(time.max() - time.min()) + int(np.ceil(horizon_s)) + 2
    key = codes * span + (time - time.min())  # sorted: by taxi, then time
    end_s = time[candidates] + float(horizon_s)
    k = np.searchsorted(key, codes[candidates] * span + (np.floor(end_s) - time.min()), "right") - 1
    # k: the last record at or before the end time (same cab, as key is sorted and k >= i)
    k1 = np.minimum(k + 1, m - 1)
    # the first occupied record after each candidate (m where none)
    first_occupied = np.minimum.accumulate(np.where(occupied, np.arange(m), m)[::-1])[::-1]
    j = first_occupied[np.minimum(candidates + 1, m - 1)]
    # to the horizon: records i .. k vacant (no pickup by then), pairs i .. k - 1 vacant and on
    # duty, k to k + 1 on duty (without until_pickup, record k + 1 vacant too)
    ok = (k + 1 < m) & (codes[k1] == codes[candidates]) & (j > k)
    ok &= (bad_before[k] - bad_before[candidates] == 0) & on_duty[np.minimum(k, m - 2)]
    if not until_pickup:
        ok &= ~occupied[k1]
    # to a pickup (j at or before the horizon, so of the same cab): pairs i .. j - 2 vacant and
    # on duty, j - 1 to j on duty
    before = np.maximum(np.minimum(j, m - 1) - 1, 0)
    picked = (j <= k) & (bad_before[before] - bad_before[candidates] == 0) & on_duty[before]
    picked &= until_pickup
    i, kk, kk1, end = candidates[ok], k[ok], k1[ok], end_s[ok]
    frac = (end - time[kk]) / (time[kk1] - time[kk])
    horizon_end = lonlat[kk] + frac[:, None] * (lonlat[kk1] - lonlat[kk])
    horizon_path = km_before[kk] - km_before[i] + frac * km[kk]
    ip, jp = candidates[picked], j[picked]
    origin = np.concatenate([i, ip])
    order = np.argsort(origin, kind="stable")
    return Transitions(
        origin[order],
        time[origin][order],
        lonlat[origin][order],
        np.concatenate([horizon_end, lonlat[jp]])[order],
        np.concatenate([horizon_path, km_before[jp] - km_before[ip]])[order],
        np.concatenate([np.full(i.size, float(horizon_s)), (time[jp] - time[ip]).astype(float)])[
            order
        ],
    )


def affine_lonlat_to_xy(lonlat: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The least-squares affine map (3, 2) with ``[lon, lat, 1] @ A ~ xy`` from matching points
    (a network's projection is affine to well under a metre over a city district)."""
    lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    if len(lonlat) < 3:
        raise ValueError(f"an affine map needs at least 3 points (got {len(lonlat)})")
    design = np.column_stack([lonlat, np.ones(len(lonlat))])
    solution, *_ = np.linalg.lstsq(design, np.asarray(xy, dtype=float).reshape(-1, 2), rcond=None)
    return solution


def apply_affine(matrix: np.ndarray, lonlat: np.ndarray) -> np.ndarray:
    lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    return np.column_stack([lonlat, np.ones(len(lonlat))]) @ matrix


def grid_cell(
    xy: np.ndarray, origin: tuple[float, float], shape: tuple[int, int], cell_m: float
) -> np.ndarray:
    """The cell of each x-y point in a grid of ``shape`` (columns, rows) squares of ``cell_m``
    from ``origin`` (row-major; -1 outside)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    col = np.floor((xy[:, 0] - origin[0]) / cell_m).astype(np.int64)
    row = np.floor((xy[:, 1] - origin[1]) / cell_m).astype(np.int64)
    cols, rows = shape
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    return np.where(inside, row * cols + col, -1)


class _Pools:
    """Transitions grouped by a key in 0 .. size - 1: ``order`` lists the transitions by key,
    key k holding ``order[start[k] : start[k] + count[k]]``."""

    def __init__(self, key: np.ndarray, size: int) -> None:
        self.order = np.argsort(key, kind="stable")
        self.count = np.bincount(key, minlength=size)
        self.start = np.concatenate([[0], np.cumsum(self.count)[:-1]])


@dataclass
class VacantMotion:
    """The learned vacant movement (module doc). ``dxy`` (m, 2) are the transitions'
    displacements in network metres, ``hour``, ``cell`` and ``region`` their origins' local hour,
    cell (``-1`` outside the grid) and region (``-1`` outside), ``path_km`` their km along the
    GPS samples and ``duration_s`` how long each lasted; the grid starts at ``grid_origin``
    with ``grid_shape`` (columns, rows)."""

    horizon_s: float
    cell_m: float
    min_samples: int
    dwell_m: float
    dxy: np.ndarray
    hour: np.ndarray
    cell: np.ndarray
    region: np.ndarray
    path_km: np.ndarray
    duration_s: np.ndarray
    grid_origin: tuple[float, float]
    grid_shape: tuple[int, int]
    n_regions: int
    counts: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.dxy) == 0:
            raise ValueError("no vacant transition to learn from")
        n_cells = self.grid_shape[0] * self.grid_shape[1]
        hour, n = self.hour.astype(np.int64), len(self.dxy)
        cell = np.where(self.cell >= 0, self.cell, n_cells)  # one pool for outside the grid
        region = np.where(self.region >= 0, self.region, self.n_regions)
        self._n_cells = n_cells
        self._levels = [
            (_Pools(hour * (n_cells + 1) + cell, 24 * (n_cells + 1)), n_cells + 1),
            (_Pools(hour * (self.n_regions + 1) + region, 24 * (self.n_regions + 1)), None),
            (_Pools(hour, 24), 1),
            (_Pools(np.zeros(n, np.int64), 1), 0),
        ]

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """The grid cell of each network x-y point (row-major; -1 outside the grid)."""
        return grid_cell(xy, self.grid_origin, self.grid_shape, self.cell_m)

    def pool_keys(self, xy: np.ndarray, hour: int, region: np.ndarray) -> list[np.ndarray]:
        """Each level's pool key for taxis at ``xy`` in ``region`` at local ``hour``."""
        cell = self.cell_of(xy)
        cell = np.where(cell >= 0, cell, self._n_cells)
        region = np.where(np.asarray(region) >= 0, region, self.n_regions)
        zeros = np.zeros(len(cell), np.int64)
        return [
            hour * (self._n_cells + 1) + cell,
            hour * (self.n_regions + 1) + region,
            zeros + hour,
            zeros,
        ]

    def draw(
        self, rng: np.random.Generator, xy: np.ndarray, hour: int, region: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For taxis at network ``xy`` (k, 2) in ``region`` (k,) at local ``hour``: a drawn
        displacement each (k, 2), whether it is a stay (shorter than ``dwell_m``), the level
        of the pool it came from (0 cell, 1 region, 2 hour, 3 all) and its duration (s). One
        uniform number per taxi from ``rng``, in the given order."""
        k = len(np.asarray(xy).reshape(-1, 2))
        u = rng.random(k)
        level = np.full(k, len(self._levels) - 1, dtype=np.int64)
        pick = np.zeros(k, dtype=np.int64)
        chosen = np.zeros(k, dtype=bool)
        for lvl, ((pools, _), key) in enumerate(
            zip(self._levels, self.pool_keys(xy, int(hour) % 24, region), strict=True)
        ):
            count = pools.count[key]
            use = ~chosen & (count >= min(self.min_samples, len(self.dxy)))
            offset = np.minimum((u[use] * count[use]).astype(np.int64), count[use] - 1)
            pick[use] = pools.order[pools.start[key[use]] + offset]
            level[use] = lvl
            chosen |= use
        dxy = self.dxy[pick]
        stay = np.hypot(dxy[:, 0], dxy[:, 1]) < self.dwell_m
        return dxy, stay, level, self.duration_s[pick]


def learn_vacant_motion(
    transitions: Transitions,
    to_xy: Any,
    region_of_xy: Any,
    n_regions: int,
    horizon_s: float,
    cell_m: float,
    min_samples: int,
    dwell_m: float,
    counts: dict[str, Any] | None = None,
) -> VacantMotion:
    """The model of ``transitions``: ``to_xy`` maps (m, 2) lon/lat to network x-y and
    ``region_of_xy`` network x-y to regions (-1 outside); the grid covers the origins."""
    if not cell_m > 0:
        raise ValueError(f"cell_m must be > 0 (got {cell_m})")
    if len(transitions) == 0:
        raise ValueError("no vacant transition to learn from")
    xy0, xy1 = to_xy(transitions.lonlat0), to_xy(transitions.lonlat1)
    lo = xy0.min(axis=0)
    origin = (float(lo[0]), float(lo[1]))
    cols, rows = (np.floor((xy0.max(axis=0) - lo) / cell_m).astype(np.int64) + 1).tolist()
    local = history.local_seconds(transitions.time) % history.SECONDS_PER_DAY
    return VacantMotion(
        horizon_s=float(horizon_s),
        cell_m=float(cell_m),
        min_samples=int(min_samples),
        dwell_m=float(dwell_m),
        dxy=xy1 - xy0,
        hour=(local // 3600).astype(np.int64),
        cell=grid_cell(xy0, origin, (cols, rows), cell_m),
        region=np.asarray(region_of_xy(xy0), dtype=np.int64),
        path_km=np.asarray(transitions.path_km, dtype=float),
        duration_s=np.asarray(transitions.duration_s, dtype=float),
        grid_origin=origin,
        grid_shape=(cols, rows),
        n_regions=int(n_regions),
        counts=dict(counts or {}),
    )


def learn_for_window(
    records: pd.DataFrame,
    geo: Any,
    region_of_xy: Any,
    n_regions: int,
    date: str,
    begin_s: float,
    end_s: float,
    *,
    horizon_s: float,
    cell_m: float,
    min_samples: int,
    dwell_m: float,
    gap_s: float = history.DEFAULT_GAP_S,
    held_out: bool = False,
    exclude_dates: list[str] | None = None,
    until_pickup: bool = True,
) -> VacantMotion:
    """The vacant movement a run of ``date``'s window [begin_s, end_s] (seconds since local
    midnight) draws from: transitions whose origin is in the network's lon/lat box
    (``geo.in_boundary``), on a day of the same type as ``date`` (weekday or weekend) other than
    ``exclude_dates`` (and ``date`` itself when ``held_out``), in a local hour the window touches,
    and whose end is in the box too (a simulated taxi cannot leave the network). Lon/lat go to
    network x-y by the affine map of ``geo``'s edge midpoints (:func:`affine_lonlat_to_xy`)."""
    time = records["time"].to_numpy()
    local = history.local_seconds(time)
    day = local // history.SECONDS_PER_DAY
    weekend = bool(history.is_weekend_day(np.array([history.day_number(date)]))[0])
    left_out = {history.day_number(d) for d in exclude_dates or []}
    if held_out:
        left_out.add(history.day_number(date))
    days = np.unique(day)
    used = days[(history.is_weekend_day(days) == weekend) & ~np.isin(days, list(left_out))]
    hours = np.arange(int(begin_s) // 3600, int(end_s) // 3600 + 1) % 24
    lonlat = np.column_stack([records["lon"].to_numpy(), records["lat"].to_numpy()])
    origins = np.isin(day, used) & np.isin((local % history.SECONDS_PER_DAY) // 3600, hours)
    origins[origins] = geo.in_boundary(lonlat[origins])
    found = vacant_transitions(records, horizon_s, gap_s, origins, until_pickup)
    inside = geo.in_boundary(found.lonlat1) if len(found) else np.zeros(0, dtype=bool)
    kept = found.subset(inside)
    if len(kept) == 0:
        raise ValueError(
            f"no vacant transition of the traces in the network's area on the "
            f"{'weekend' if weekend else 'week'} days used ({len(used)}) in hours "
            f"{', '.join(map(str, hours))}"
        )
    matrix = affine_lonlat_to_xy(geo.edge_lonlat(), geo.network.edge_mid_xy)
    counts = {
        "days": int(used.size),
        "transitions": len(kept),
        "transitions_leaving_area": int((~inside).sum()),
        "transitions_to_pickup": int(np.sum(kept.duration_s < horizon_s)),
    }
    return learn_vacant_motion(
        kept,
        lambda points: apply_affine(matrix, points),
        region_of_xy,
        n_regions,
        horizon_s,
        cell_m,
        min_samples,
        dwell_m,
        counts,
    )


def motions_for_run(
    scenario: Any, records: pd.DataFrame, geo: Any, partition: Any
) -> dict[str, VacantMotion]:
    """The vacant movement of each ``trace-cruise`` dispatcher of a trace scenario, by name
    (:func:`learn_for_window` with its keys; the run's date held out under ``history.model:
    leave-day-out``); empty when it has none."""
    from rhcsumo.config.dispatchers import dispatcher_label

    sim, cfg = scenario.simulation, scenario.history
    out: dict[str, VacantMotion] = {}
    for d in scenario.dispatchers:
        if d.kind != "trace-cruise":
            continue
        try:
            out[dispatcher_label(d)] = learn_for_window(
                records,
                geo,
                partition.region_of,
                partition.n,
                scenario.demand.date,
                sim.begin_s,
                sim.end_s,
                horizon_s=d.move_horizon_s,
                cell_m=d.cell_m,
                min_samples=d.min_samples,
                dwell_m=d.dwell_m,
                gap_s=cfg.gap_s,
                held_out=cfg.model == "leave-day-out",
                exclude_dates=cfg.exclude_dates,
                until_pickup=d.until_pickup,
            )
        except ValueError as exc:
            raise TraceError(f"dispatcher {dispatcher_label(d)}: {exc}") from None
    return out
