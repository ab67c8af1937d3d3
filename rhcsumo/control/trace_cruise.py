"""``trace-cruise``: no central dispatch; vacant taxis move as the traced cabs moved when vacant
(:mod:`rhcsumo.demand.vacant_motion`) and take street hails on the way, as ``cruise`` does.

The loop calls ``plan`` on every matching tick (``plan_every_match``) and lets taxis under way
be hailed (``intercept_repositioning``). In ``plan``, every vacant taxi that is not under way
and whose stay is over draws a transition of its local hour and place (one draw each, in fleet
order, from the dispatcher's own seeded generator):

- a **stay** (a displacement shorter than ``dwell_m``, or one whose nearest taxi-usable edge is
  the taxi's own): it stays parked and draws again when the drawn transition's duration is over
  (``move_horizon_s``, or less for one that ended in a pickup), at the first matching tick
  after;
- a **move**: it is sent (a :class:`~rhcsumo.control.dispatcher.Reposition`) to the middle of
  the taxi-usable edge whose midpoint is nearest to its position plus the displacement, and
  draws again at the first matching tick it is on that edge (the loop's arrival rule,
  :mod:`rhcsumo.output.repositions`) or, if it has not got there ``STALE_HORIZONS`` horizons
  after the order (a refused order, a taxi stuck), then.

A taxi within ``hail_radius_m`` of an open request draws nothing at that tick: the request
hails it in ``match`` (the loop does not match a taxi in the tick it is sent). A taxi that stops
being vacant forgets its order and its stay, and draws as soon as it is vacant again.
``move_horizon_s`` must be a whole number of matching periods.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from rhcsumo.config.dispatchers import TraceCruiseDispatcherConfig
from rhcsumo.control.baselines import CruiseDispatcher
from rhcsumo.control.dispatcher import DispatchContext, OpenRequest, Reposition
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot

SEED_STREAM = 41  # the dispatcher's own random numbers
STALE_HORIZONS = 3
_EPS = 1e-6
# One row per matching tick: what the taxis did and drew.
STEP_COLUMNS = ["time_s", "vacant", "under_way", "standing", "draws", "moves", "stays", "near_hail"]


class TraceCruiseDispatcher(CruiseDispatcher):
    """``trace-cruise`` (module doc). ``motion`` is the learned
    :class:`~rhcsumo.demand.vacant_motion.VacantMotion`."""

    idle_algorithm = "stop"
    plan_every_match = True
    intercept_repositioning = True

    def __init__(self, context: DispatchContext, motion: Any, hail_radius_m: float) -> None:
        super().__init__(context, hail_radius_m)
        if motion is None:
            raise ValueError(
                "trace-cruise learns its taxis' movement from the traces, and this run has none "
                "(demand.kind trace with the traces for its window)"
            )
        ticks = motion.horizon_s / context.matching_period_s
        if abs(ticks - round(ticks)) > _EPS or round(ticks) < 1:
            raise ValueError(
                f"move_horizon_s ({motion.horizon_s:g}) must be a whole number of "
                f"dispatch.matching_period_s ({context.matching_period_s:g})"
            )
        self.motion = motion
        self.rng = context.rng(SEED_STREAM)
        self.tree = cKDTree(context.edge_xy)
        n = len(context.taxi_ids)
        self.target = np.full(n, -1, dtype=np.int64)  # edge index of the move under way
        self.ordered_s = np.full(n, -np.inf)
        self.next_draw_s = np.full(n, -np.inf)  # a stay lasts until then
        self.edge_index = {edge: i for i, edge in enumerate(context.edge_ids)}
        self.rows: list[tuple[float, int, int, int, int, int, int, int]] = []
        self.levels = np.zeros(4, dtype=np.int64)
        self.stale = 0

    @classmethod
    def from_config(
        cls, cfg: TraceCruiseDispatcherConfig, context: DispatchContext
    ) -> TraceCruiseDispatcher:
        return cls(context, context.vacant_motion, cfg.hail_radius_m)

    def plan(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest]
    ) -> list[Reposition]:
        vacant = fleet.state == TaxiState.VACANT
        self.target[~vacant] = -1
        self.next_draw_s[~vacant] = -np.inf
        edge = np.array([self.edge_index.get(e, -1) for e in fleet.edge], dtype=np.int64)
        arrived = (self.target >= 0) & (edge == self.target)
        stale = (self.target >= 0) & ~arrived
        stale &= now_s - self.ordered_s >= STALE_HORIZONS * self.motion.horizon_s - _EPS
        self.stale += int(stale.sum())
        self.target[arrived | stale] = -1
        due = vacant & (self.target < 0) & (now_s >= self.next_draw_s - _EPS)
        near = np.zeros(len(due), dtype=bool)
        if open_requests and due.any():
            requests = cKDTree(np.array([r.xy for r in open_requests]))
            near[due] = np.isfinite(
                requests.query(fleet.xy[due], distance_upper_bound=self.hail_radius_m)[0]
            )
        draw = np.flatnonzero(due & ~near)
        orders: list[Reposition] = []
        moves = 0
        if draw.size:
            xy = fleet.xy[draw]
            hour = int(now_s // 3600) % 24
            dxy, stay, level, duration = self.motion.draw(
                self.rng, xy, hour, self.context.partition.region_of(xy)
            )
            self.levels += np.bincount(level, minlength=4)
            goal = self.tree.query(xy + dxy)[1]
            go = ~stay & (goal != edge[draw])
            for i, g in zip(draw[go], goal[go], strict=True):
                length = float(self.context.edge_length_m[g])
                orders.append(Reposition(fleet.ids[i], self.context.edge_ids[g], length / 2))
            self.target[draw[go]] = goal[go]
            self.ordered_s[draw[go]] = now_s
            self.next_draw_s[draw[~go]] = now_s + duration[~go]
            moves = int(go.sum())
        standing = int(np.sum(vacant & (fleet.speed_mps < 0.1)))
        self.rows.append(
            (
                now_s,
                int(vacant.sum()),
                int(np.sum(vacant & (self.target >= 0))),
                standing,
                int(draw.size),
                moves,
                int(draw.size) - moves,
                int(near.sum()),
            )
        )
        return orders

    def tables(self) -> dict[str, pd.DataFrame]:
        return {
            **super().tables(),
            "trace_cruise_steps": pd.DataFrame(self.rows, columns=STEP_COLUMNS),
        }

    def summary(self) -> dict[str, Any]:
        steps = pd.DataFrame(self.rows, columns=STEP_COLUMNS)
        vacant = int(steps["vacant"].sum())
        draws = int(steps["draws"].sum())
        return {
            **super().summary(),
            "trace_cruise_draws": draws,
            "trace_cruise_moves_ordered": int(steps["moves"].sum()),
            "trace_cruise_stays": int(steps["stays"].sum()),
            "trace_cruise_stay_share": _share(int(steps["stays"].sum()), draws),
            "trace_cruise_parked_share": _share(int(steps["standing"].sum()), vacant),
            "trace_cruise_vacant_taxi_hours": vacant * self.context.matching_period_s / 3600,
            "trace_cruise_stale_moves": self.stale,
            "trace_cruise_draws_by_pool": dict(
                zip(("cell", "region", "hour", "all"), self.levels.tolist(), strict=True)
            ),
            **{f"trace_cruise_model_{k}": v for k, v in self.motion.counts.items()},
        }


def _share(part: int, whole: int) -> float:
    return part / whole if whole else float("nan")
