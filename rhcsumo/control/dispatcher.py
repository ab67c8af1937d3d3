"""The dispatcher interface: what a dispatcher is given, when it is called and what it returns.

The loop (:mod:`rhcsumo.control.loop`) owns the clock and calls a dispatcher at two kinds of
tick, always with a fresh :class:`~rhcsumo.sim.types.FleetSnapshot` (every taxi's state,
position, edge and odometer as numpy arrays in the fixed order of ``fleet.ids``):

- ``plan(now_s, fleet, open_requests)`` on every dispatch tick (the paper's t2,
  ``dispatch.period_s``: the first matching tick of each dispatch slot) returns
  :class:`Reposition` orders for vacant taxis: drive to an edge and park there, staying vacant;
- ``match(now_s, fleet, open_requests, repositioned)`` on every matching tick
  (``dispatch.matching_period_s``) returns :class:`Assignment` orders: which vacant taxi serves
  which open request. ``repositioned`` names the taxis that are not to be matched: those that
  ``plan`` sent in this same tick and, unless ``dispatch.intercept_repositioning``, those still
  driving to the station of an earlier order (the loop refuses an assignment of one of these).

``open_requests`` are the unassigned requests (:class:`OpenRequest`) that have not waited longer
than ``demand.max_wait_s``, oldest first (a request not picked up by then is abandoned, assigned
or not, and an assigned taxi is released). On a tick that is both, ``plan`` is called first.

The loop applies the assignments, then the repositions, and counts the orders the simulator
refuses (a taxi that is no longer vacant, a reservation already taken). Optionally a dispatcher
contributes ``sumo_options()`` (SUMO command-line options, e.g. SUMO's own dispatch algorithm),
``tables()`` (name -> DataFrame, each written as ``NAME.parquet`` in the run folder) and
``summary()`` (entries added to ``summary.json``). Its ``idle_algorithm`` attribute is what
SUMO does with a vacant taxi that has no order: ``"stop"`` (park where it is; the default) or
``"randomCircling"`` (keep driving at random, as ``cruise`` does). A dispatcher with
``plan_every_match = True`` is asked to ``plan`` on every matching tick, not only on dispatch
ticks; one with ``intercept_repositioning = True`` lets its taxis under way be matched, as
``dispatch.intercept_repositioning`` does for every dispatcher (``trace-cruise`` sets both).

A dispatcher is built once per run from a :class:`DispatchContext`. The easiest way to write
one is to subclass :class:`BaseDispatcher` and override ``plan`` and/or ``match``; any class
with the same methods works (``kind: custom``, see ``docs/dispatchers.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
import pandas as pd

from rhcsumo.control.matching import in_region_first, nearest_vacant
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot


@dataclass(frozen=True)
class OpenRequest:
    """An unassigned request as the dispatcher sees it."""

    reservation_id: str
    request_id: str
    time_s: float
    xy: tuple[float, float]  # network x-y of the pickup, metres
    region: int  # the pickup's region


class Assignment(NamedTuple):
    """Hand reservation ``reservation_id`` to ``taxi``."""

    taxi: str
    reservation_id: str


class Reposition(NamedTuple):
    """Send vacant ``taxi`` to park at ``pos_m`` metres along ``edge``."""

    taxi: str
    edge: str
    pos_m: float


@dataclass(frozen=True)
class DispatchContext:
    """What a dispatcher is built with: the run's road network, regions, fleet and forecast.

    ``region_edges[j]`` holds the indices (into ``edge_ids``) of the taxi-usable edges of region
    ``j``; ``partition.region_of(xy)`` maps network x-y points to regions (-1 outside).
    ``forecast`` is the demand the controller may know (:class:`rhcsumo.demand.forecast.Forecast`,
    for RHC dispatchers; None otherwise), ``true_C`` the day's true mobility (``rhc-oracle``)
    and ``vacant_motion`` the traced cabs' vacant movement (``trace-cruise``).
    """

    label: str
    seed: int
    begin_s: float
    dispatch_period_s: float
    matching_period_s: float
    partition: Any
    region_edges: list[np.ndarray]
    edge_ids: tuple[str, ...]
    edge_xy: np.ndarray  # (edges, 2) midpoints
    edge_length_m: np.ndarray
    taxi_ids: tuple[str, ...]
    start_edges: tuple[str, ...]
    forecast: Any = None
    true_C: np.ndarray | None = None
    vacant_motion: Any = None  # demand.vacant_motion.VacantMotion, for trace-cruise
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_regions(self) -> int:
        return len(self.region_edges)

    def start_xy(self) -> np.ndarray:
        """(taxis, 2): the midpoint of each taxi's start edge."""
        index = {edge: i for i, edge in enumerate(self.edge_ids)}
        return self.edge_xy[[index[e] for e in self.start_edges]]

    def rng(self, stream: int) -> np.random.Generator:
        """A random generator of its own for this run's seed and ``stream``."""
        return np.random.default_rng([self.seed, stream])


def vacant_taxis(
    fleet: FleetSnapshot, excluded: set[str] | frozenset[str] = frozenset()
) -> np.ndarray:
    """Indices (into ``fleet.ids``) of the vacant taxis, in fleet order, less ``excluded``."""
    vacant = np.flatnonzero(fleet.state == TaxiState.VACANT)
    if excluded:
        vacant = np.array([i for i in vacant if fleet.ids[i] not in excluded], dtype=np.int64)
    return vacant


@runtime_checkable
class Dispatcher(Protocol):
    """The methods the loop calls (see the module doc)."""

    label: str

    def plan(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest]
    ) -> list[Reposition]: ...

    def match(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        open_requests: list[OpenRequest],
        repositioned: set[str],
    ) -> list[Assignment]: ...


def match_in_region_first(
    context: DispatchContext,
    fleet: FleetSnapshot,
    open_requests: list[OpenRequest],
    repositioned: set[str],
    across: bool = True,
) -> list[Assignment]:
    """The RHC's matching as orders: each open request, oldest first, gets the nearest vacant
    taxi of its region, then (if ``across``) the nearest anywhere
    (:func:`~rhcsumo.control.matching.in_region_first`); taxis just repositioned are left out."""
    vacant = vacant_taxis(fleet, repositioned)
    if not open_requests or vacant.size == 0:
        return []
    xy = fleet.xy[vacant]
    pairs = in_region_first(
        np.array([q.xy for q in open_requests]),
        np.array([q.region for q in open_requests]),
        xy,
        context.partition.region_of(xy),
        across,
    )
    return [Assignment(fleet.ids[vacant[t]], open_requests[r].reservation_id) for r, t in pairs]


class BaseDispatcher:
    """A dispatcher that repositions nothing and gives each open request, oldest first, the
    nearest vacant taxi by straight-line distance (``nearest``). Subclass it and override what
    you need; ``self.context`` holds the :class:`DispatchContext`."""

    idle_algorithm = "stop"
    plan_every_match = False  # True: plan on every matching tick, not only every t2
    intercept_repositioning = False  # True: taxis under way may be matched

    def __init__(self, context: DispatchContext) -> None:
        self.context = context
        self.label = context.label

    def sumo_options(self) -> list[str]:
        return []

    def plan(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest]
    ) -> list[Reposition]:
        return []

    def match(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        open_requests: list[OpenRequest],
        repositioned: set[str],
    ) -> list[Assignment]:
        vacant = vacant_taxis(fleet, repositioned)
        if not open_requests or vacant.size == 0:
            return []
        request_xy = np.array([r.xy for r in open_requests])
        pairs = nearest_vacant(request_xy, fleet.xy[vacant])
        return [Assignment(fleet.ids[vacant[t]], open_requests[r].reservation_id) for r, t in pairs]

    def tables(self) -> dict[str, pd.DataFrame]:
        return {}

    def summary(self) -> dict[str, Any]:
        return {}
