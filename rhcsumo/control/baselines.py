"""The baselines: ``nearest`` (central nearest-vacant-taxi matching, taxis parked, no
rebalancing), ``cruise`` (taxis cruise and take street hails near them) and ``sumo-greedy``
(SUMO's own taxi dispatch, run inside SUMO)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.dispatchers import (
    CruiseDispatcherConfig,
    NearestDispatcherConfig,
    SumoGreedyDispatcherConfig,
)
from rhcsumo.control.dispatcher import (
    Assignment,
    BaseDispatcher,
    DispatchContext,
    OpenRequest,
    vacant_taxis,
)
from rhcsumo.control.matching import nearest_within
from rhcsumo.sim.types import FleetSnapshot


class NearestVacantDispatcher(BaseDispatcher):
    """``nearest``: no rebalancing. Idle taxis wait where they dropped off; every matching period
    each open request, oldest first, gets the nearest vacant taxi by straight-line distance."""

    @classmethod
    def from_config(cls, cfg: NearestDispatcherConfig, context: DispatchContext) -> BaseDispatcher:
        return cls(context)


# A hail: when, which taxi from where (network x-y, metres), which request, and how far the
# taxi was from the pickup in a straight line.
HAIL_COLUMNS = ["time_s", "taxi", "taxi_x", "taxi_y", "reservation_id", "request_id", "distance_m"]


class CruiseDispatcher(BaseDispatcher):
    """``cruise``: street hails. Vacant taxis cruise (SUMO's ``randomCircling``) and nothing is
    repositioned; every matching period each open request, oldest first, gets the nearest vacant
    taxi within ``hail_radius_m`` (straight line), else it keeps waiting. Each hail is a row of
    ``hails.parquet`` (``HAIL_COLUMNS``), the orders as sent (one the simulator refuses is also
    counted in ``orders_refused``)."""

    idle_algorithm = "randomCircling"

    def __init__(self, context: DispatchContext, hail_radius_m: float) -> None:
        super().__init__(context)
        if not hail_radius_m > 0:
            raise ValueError(f"hail_radius_m must be > 0 (got {hail_radius_m})")
        self.hail_radius_m = hail_radius_m
        self.hails: list[tuple[float, str, float, float, str, str, float]] = []

    @classmethod
    def from_config(cls, cfg: CruiseDispatcherConfig, context: DispatchContext) -> CruiseDispatcher:
        return cls(context, cfg.hail_radius_m)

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
        taxi_xy = fleet.xy[vacant]
        orders = []
        for r, t in nearest_within(request_xy, taxi_xy, self.hail_radius_m):
            taxi, request = fleet.ids[vacant[t]], open_requests[r]
            x, y = (float(v) for v in taxi_xy[t])
            distance_m = float(np.linalg.norm(request_xy[r] - taxi_xy[t]))
            self.hails.append(
                (now_s, taxi, x, y, request.reservation_id, request.request_id, distance_m)
            )
            orders.append(Assignment(taxi, request.reservation_id))
        return orders

    def tables(self) -> dict[str, pd.DataFrame]:
        return {"hails": pd.DataFrame(self.hails, columns=HAIL_COLUMNS)}

    def summary(self) -> dict[str, Any]:
        return {"hails_total": len(self.hails)}


class SumoGreedyDispatcher(BaseDispatcher):
    """``sumo-greedy``: SUMO's device.taxi dispatch algorithm, run by SUMO every matching period;
    the harness sends no orders of its own."""

    def __init__(self, context: DispatchContext, algorithm: str, routing_algorithm: str) -> None:
        super().__init__(context)
        self.algorithm = algorithm
        self.routing_algorithm = routing_algorithm

    @classmethod
    def from_config(
        cls, cfg: SumoGreedyDispatcherConfig, context: DispatchContext
    ) -> SumoGreedyDispatcher:
        return cls(context, cfg.algorithm, cfg.routing_algorithm)

    def sumo_options(self) -> list[str]:
        return [
            "--device.taxi.dispatch-algorithm",
            self.algorithm,
            "--device.taxi.dispatch-period",
            f"{self.context.matching_period_s:g}",
            "--routing-algorithm",
            self.routing_algorithm,
        ]

    def match(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        open_requests: list[OpenRequest],
        repositioned: set[str],
    ) -> list[Assignment]:
        return []
