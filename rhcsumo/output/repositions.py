"""Repositioning orders and what became of them (pure: arrays in, rows out).

A taxi sent to a station is *under way* from its order until one of:

- ``arrived``: it is on the station's edge (it reached its station; it parks there);
- ``intercepted``: it was given a request on the way (only where the run allows it,
  ``dispatch.intercept_repositioning``, or where a dispatcher assigns it regardless);
- ``superseded``: a new order sent it elsewhere before it arrived;
- ``left service``: it left the network (its shift ended) or stopped being vacant otherwise;
- ``under way at end``: the window ended first.

The paper assumes that vacant taxis follow the dispatch solution: an order that did not arrive
moved supply the plan did not intend. Each order's kilometres are its odometer increase while
under way; those of orders that arrived are *arrived* kilometres, those intercepted, superseded
or ended by leaving service *wasted*, and those still under way at the end are counted apart.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot

ARRIVED = "arrived"
INTERCEPTED = "intercepted"
SUPERSEDED = "superseded"
LEFT_SERVICE = "left service"
UNDER_WAY_AT_END = "under way at end"
OUTCOMES = (ARRIVED, INTERCEPTED, SUPERSEDED, LEFT_SERVICE, UNDER_WAY_AT_END)
ORDER_COLUMNS = [
    "taxi_id",
    "ordered_s",
    "from_region",
    "target_region",
    "target_edge",
    "outcome",
    "ended_s",
    "km",
]


class RepositionTracker:
    """The orders under way, by taxi index in the fleet's fixed order."""

    def __init__(self, taxi_ids: tuple[str, ...] | list[str]) -> None:
        self.taxi_ids = tuple(taxi_ids)
        self.index = {taxi: i for i, taxi in enumerate(self.taxi_ids)}
        n = len(self.taxi_ids)
        self.active = np.zeros(n, dtype=bool)
        self.target_region = np.full(n, -1, dtype=np.int64)
        self.target_edge: list[str] = [""] * n
        self._ordered_s = np.zeros(n)
        self._from_region = np.full(n, -1, dtype=np.int64)
        self._odometer_m = np.zeros(n)
        self.rows: list[dict[str, Any]] = []

    def under_way(self) -> set[str]:
        """The taxis driving to a station now."""
        return {self.taxi_ids[i] for i in np.flatnonzero(self.active)}

    def ordered(
        self,
        now_s: float,
        taxi: str,
        edge: str,
        target_region: int,
        from_region: int,
        odometer_m: float,
    ) -> None:
        """``taxi`` was sent to ``edge`` in ``target_region``; an order still under way ends."""
        i = self.index[taxi]
        if self.active[i]:
            self._close(i, SUPERSEDED, now_s, odometer_m)
        self.active[i] = True
        self.target_edge[i] = edge
        self.target_region[i] = target_region
        self._ordered_s[i] = now_s
        self._from_region[i] = from_region
        self._odometer_m[i] = odometer_m

    def intercepted(self, now_s: float, taxi: str, odometer_m: float) -> bool:
        """``taxi`` was given a request; True if it was under way (an interception)."""
        i = self.index[taxi]
        if not self.active[i]:
            return False
        self._close(i, INTERCEPTED, now_s, odometer_m)
        return True

    def update(self, now_s: float, fleet: FleetSnapshot) -> None:
        """Close the orders of taxis that reached their station or stopped being vacant."""
        for i in np.flatnonzero(self.active):
            state = fleet.state[i]
            if state != TaxiState.VACANT:
                self._close(i, LEFT_SERVICE, now_s, fleet.odometer_m[i])
            elif fleet.edge[i] == self.target_edge[i]:
                self._close(i, ARRIVED, now_s, fleet.odometer_m[i])

    def finish(self, now_s: float, fleet: FleetSnapshot) -> None:
        """The window ended: what is still under way is counted as such."""
        for i in np.flatnonzero(self.active):
            self._close(i, UNDER_WAY_AT_END, now_s, fleet.odometer_m[i])

    def _close(self, i: int, outcome: str, now_s: float, odometer_m: float) -> None:
        self.active[i] = False
        self.rows.append(
            {
                "taxi_id": self.taxi_ids[i],
                "ordered_s": float(self._ordered_s[i]),
                "from_region": int(self._from_region[i]),
                "target_region": int(self.target_region[i]),
                "target_edge": self.target_edge[i],
                "outcome": outcome,
                "ended_s": float(now_s),
                "km": max(float(odometer_m) - float(self._odometer_m[i]), 0.0) / 1000.0,
            }
        )
        self.target_region[i] = -1
        self.target_edge[i] = ""

    def table(self) -> pd.DataFrame:
        """One row per order (``repositions.parquet``), in the order they ended."""
        return pd.DataFrame(self.rows, columns=ORDER_COLUMNS)


def reposition_summary(orders: pd.DataFrame) -> dict[str, Any]:
    """Counts per outcome, kilometres that arrived and that were wasted, and how long after
    its order an intercepted taxi was taken (median)."""
    outcome = orders["outcome"]
    arrived = outcome == ARRIVED
    wasted = outcome.isin([INTERCEPTED, SUPERSEDED, LEFT_SERVICE])
    intercepted = orders[outcome == INTERCEPTED]
    after = (intercepted["ended_s"] - intercepted["ordered_s"]).to_numpy(dtype=float)
    return {
        "repositions_ordered": len(orders),
        "repositions_arrived": int(arrived.sum()),
        "repositions_intercepted": len(intercepted),
        "repositions_superseded": int((outcome == SUPERSEDED).sum()),
        "repositions_left_service": int((outcome == LEFT_SERVICE).sum()),
        "repositions_under_way_at_end": int((outcome == UNDER_WAY_AT_END).sum()),
        "reposition_km_arrived": float(orders.loc[arrived, "km"].sum()),
        "reposition_km_wasted": float(orders.loc[wasted, "km"].sum()),
        "reposition_km_under_way_at_end": float(
            orders.loc[outcome == UNDER_WAY_AT_END, "km"].sum()
        ),
        "interception_median_s": float(np.median(after)) if after.size else float("nan"),
    }
