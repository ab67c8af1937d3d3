"""The RHC dispatcher: the paper's Algorithm 1 in the SUMO loop.

On every dispatch tick of the loop's clock (t2, ``dispatch.period_s``), ``plan``:

1. snapshot: vacant taxis give N and P0 (``rhc-no-realtime``: P0 is the position predicted by
   the previous plan, X_i^1 C^1 W_i, never read from SUMO after the start); the taxis in
   service that are not vacant (also those about to enter at the drop-off of their trace trip,
   :meth:`~rhcsumo.sim.types.FleetSnapshot.busy`) give n_o;
2. forecast: at each t1 boundary r = r_hat(h1) - r_o, then r^k and C^k
   (:mod:`~rhcsumo.control.rhc.bookkeeping`), alpha^k = ``alpha_m`` and beta^k =
   ``beta_per_km`` / 1000 per metre; ``rhc-oracle`` uses the day's true mobility matrices,
   ``rhc-robust`` the bootstrap interval;
3. solve the LP (:class:`~rhcsumo.control.rhc.lp.Optimizer`); a taxi's station in its own
   region is where it is, so staying costs no distance (the paper: idle distance is nonzero
   only when a taxi is sent to another region);
4. assign: X^1 rounded; a vacant taxi whose region changes is sent to its station in the new
   region (one order per taxi per step); the others stay. A failed, infeasible or slower-than-t2
   solve sends nothing (the taxis keep their previous orders) and is counted;
5. ``match``, on every matching tick: each open request (oldest first) gets the nearest vacant
   taxi in its own region (the paper's in-region rule); with ``match_across_regions`` the
   requests left then get the nearest vacant taxi anywhere. A taxi repositioned in the same
   tick is not matched in it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.dispatchers import RhcDispatcherConfig
from rhcsumo.control.dispatcher import (
    Assignment,
    BaseDispatcher,
    DispatchContext,
    OpenRequest,
    Reposition,
    match_in_region_first,
)
from rhcsumo.control.rhc.bookkeeping import draw_stations
from rhcsumo.control.rhc.planner import RhcPlanner
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot


class RhcDispatcher(BaseDispatcher):
    """``rhc``, ``rhc-no-realtime``, ``rhc-oracle`` and ``rhc-robust`` (see the module doc):
    the step itself is :class:`~rhcsumo.control.rhc.planner.RhcPlanner`'s, shared with the
    trace replay; this class reads the snapshot and turns target regions into station edges."""

    def __init__(
        self,
        context: DispatchContext,
        cfg: RhcDispatcherConfig,
    ) -> None:
        super().__init__(context)
        label, period_s, forecast = context.label, context.dispatch_period_s, context.forecast
        self.cfg = cfg
        self.period_s = float(period_s)
        if forecast is None:
            raise ValueError("an RHC dispatcher needs a demand forecast")
        forecast.check_period(period_s)
        if cfg.kind == "rhc-oracle" and context.true_C is None:
            raise ValueError("rhc-oracle needs the day's true mobility matrices (the traces)")
        self.forecast = forecast
        rng = context.rng(3)
        start_xy = context.start_xy()
        self.stations = draw_stations(rng, context.region_edges, context.edge_xy, start_xy.shape[0])
        self.planner = RhcPlanner(
            cfg.kind,
            forecast,
            context.true_C if cfg.kind == "rhc-oracle" else forecast.C,
            period_s,
            context.edge_xy[self.stations],  # (taxis, n, 2)
            start_xy,
            context.partition.region_of,
            cfg.alpha_m,
            cfg.beta_per_km / 1000.0,
            cfg.horizon_steps,
            solver=cfg.solver,
            method=cfg.method,
            time_budget_s=cfg.time_budget_s,
            label=label,
        )

    # the planner's state, under the names the loop and the tests read
    @property
    def planned_supply(self) -> np.ndarray | None:
        return self.planner.planned_supply

    @property
    def rows(self) -> list[dict[str, Any]]:
        return self.planner.rows

    @property
    def counts(self) -> dict[str, int]:
        return self.planner.counts

    @property
    def believed_xy(self) -> np.ndarray:
        return self.planner.believed_xy

    @property
    def station_xy(self) -> np.ndarray:
        return self.planner.station_xy

    @classmethod
    def from_config(cls, cfg: RhcDispatcherConfig, context: DispatchContext) -> RhcDispatcher:
        return cls(context, cfg)

    def plan(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest] | None = None
    ) -> list[Reposition]:
        """One RHC step: the repositions (taxi, station edge, position) it orders. It plans on
        the forecast, as the paper does; ``open_requests`` are not used."""
        vacant = np.flatnonzero(fleet.state == TaxiState.VACANT)
        # in service and not vacant: on the way to a pickup, occupied, or about to enter at the
        # drop-off of a trip it is on in the traces (a taxi that left service is not counted)
        step = self.planner.step(now_s, vacant, fleet.xy[vacant], fleet.busy())
        if step.target is None:
            return []
        g = self.context
        orders = []
        for i in step.move:
            edge = self.stations[vacant[i], step.target[i]]
            orders.append(
                Reposition(fleet.ids[vacant[i]], g.edge_ids[edge], float(g.edge_length_m[edge] / 2))
            )
        return orders

    def match(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        open_requests: list[OpenRequest],
        repositioned: set[str],
    ) -> list[Assignment]:
        """In-region nearest vacant taxi, oldest request first; then across regions if allowed
        (:func:`~rhcsumo.control.matching.in_region_first`)."""
        return match_in_region_first(
            self.context, fleet, open_requests, repositioned, self.cfg.match_across_regions
        )

    # ------------------------------------------------------------------ outputs
    def tables(self) -> dict[str, pd.DataFrame]:
        """``rhc_steps`` (what each step saw and decided: the same for the same scenario and
        seed) and ``rhc_timings`` (the wall time of each solve, which is not)."""
        timings = pd.DataFrame(self.planner.timings, columns=["time_s", "solve_s"])
        return {"rhc_steps": pd.DataFrame(self.planner.rows), "rhc_timings": timings}

    def summary(self) -> dict[str, Any]:
        return self.planner.summary()
