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

import logging
import time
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
    vacant_taxis,
)
from rhcsumo.control.matching import nearest_vacant
from rhcsumo.control.rhc.bookkeeping import (
    ForecastDemand,
    draw_stations,
    expected_positions,
    mobility_steps,
)
from rhcsumo.control.rhc.instance import make_instance, mismatch, plan_distances
from rhcsumo.control.rhc.lp import Optimizer
from rhcsumo.errors import InfeasibleError, InstanceError, SolveError, SolverLimitError
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot

log = logging.getLogger(__name__)
_EPS = 1e-6


def _shortest_move(station_xy: np.ndarray) -> float:
    """The shortest L1 distance (the LP's) between two distinct stations of one taxi."""
    shortest = np.inf
    for j in range(station_xy.shape[1]):
        moves = np.abs(station_xy - station_xy[:, [j]]).sum(axis=2)
        if (moves > 0).any():
            shortest = min(shortest, float(moves[moves > 0].min()))
    return shortest


class RhcDispatcher(BaseDispatcher):
    """``rhc``, ``rhc-no-realtime``, ``rhc-oracle`` and ``rhc-robust`` (see the module doc)."""

    def __init__(
        self,
        context: DispatchContext,
        cfg: RhcDispatcherConfig,
    ) -> None:
        super().__init__(context)
        label, period_s, forecast = context.label, context.dispatch_period_s, context.forecast
        true_C = context.true_C
        self.cfg = cfg
        self.period_s = float(period_s)
        if forecast is None:
            raise ValueError("an RHC dispatcher needs a demand forecast")
        forecast.check_period(period_s)
        if cfg.kind == "rhc-oracle" and true_C is None:
            raise ValueError("rhc-oracle needs the day's true mobility matrices (the traces)")
        self.forecast = forecast
        self.C = true_C if cfg.kind == "rhc-oracle" else forecast.C
        self.realtime = cfg.kind != "rhc-no-realtime"
        self.robust = cfg.kind == "rhc-robust"
        rng = context.rng(3)
        start_xy = context.start_xy()
        self.stations = draw_stations(rng, context.region_edges, context.edge_xy, start_xy.shape[0])
        self.station_xy = context.edge_xy[self.stations]  # (taxis, n, 2)
        self.believed_xy = start_xy.astype(float).copy()
        shortest = _shortest_move(self.station_xy)
        if cfg.alpha_m < shortest:  # the LP cannot move any taxi between two stations
            log.warning(
                "%s: alpha_m %g m is shorter than any move between region stations (the shortest "
                "is %.0f m); RHC will send no taxi; raise alpha_m",
                label,
                cfg.alpha_m,
                shortest,
            )
        self.optimizer = Optimizer(cfg.solver)
        self.demand = ForecastDemand(forecast, period_s)
        self.planned_supply: np.ndarray | None = None  # per region, of the last plan
        self.rows: list[dict[str, Any]] = []
        self.timings: list[dict[str, float]] = []
        outcomes = ("solved", "failed", "failed_infeasible", "failed_numerical", "slow", "skipped")
        self.counts = dict.fromkeys(("steps", *outcomes), 0)

    @classmethod
    def from_config(cls, cfg: RhcDispatcherConfig, context: DispatchContext) -> RhcDispatcher:
        return cls(context, cfg)

    def plan(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest] | None = None
    ) -> list[Reposition]:
        """One RHC step: the repositions (taxi, station edge, position) it orders. It plans on
        the forecast, as the paper does; ``open_requests`` are not used."""
        f, cfg = self.forecast, self.cfg
        self.counts["steps"] += 1
        vacant = np.flatnonzero(fleet.state == TaxiState.VACANT)
        # in service and not vacant: on the way to a pickup, occupied, or about to enter at the
        # drop-off of a trip it is on in the traces (a taxi that left service is not counted)
        n_o = fleet.busy()
        h2 = int((now_s + _EPS) // self.period_s)
        row: dict[str, Any] = {"time_s": now_s, "N": int(vacant.size), "n_occupied": n_o}
        P0 = (fleet.xy if self.realtime else self.believed_xy)[vacant]
        region_now = self.context.partition.region_of(P0) if vacant.size else np.zeros(0, int)
        n = f.r_hat.shape[1]
        vacant_by_region = np.bincount(region_now[region_now >= 0], minlength=n)
        row["vacant_by_region"] = vacant_by_region.tolist()
        # until the plan is solved, the plan's supply is the vacant taxis as they are
        self.planned_supply = vacant_by_region.astype(float)
        T = cfg.horizon_steps
        r_steps = self.demand.steps(now_s, n_o, T)
        row["predicted_requests"] = r_steps[0].round(3).tolist()
        if vacant.size == 0 or np.any(r_steps.sum(axis=1) <= 0):
            self.counts["skipped"] += 1
            self.rows.append({**row, "status": "skipped: no vacant taxi or no predicted demand"})
            return []
        C_steps = mobility_steps(self.C, h2, T)
        W = self.station_xy[vacant].copy()
        # A taxi that stays in its region drives nowhere: its station there is where it is, so
        # the LP charges no distance for staying (the paper: idle distance is nonzero only when
        # a vacant taxi is sent to another region).
        inside = np.flatnonzero(region_now >= 0)
        W[inside, region_now[inside]] = P0[inside]
        robust: dict[str, np.ndarray] = {}
        if self.robust:
            R1, R2 = self.demand.interval_steps(now_s, T)
            robust = {"R1": R1, "R2": R2, "Rtilde": r_steps.sum(axis=1)}
        started = time.perf_counter()
        budget = cfg.time_budget_s or self.period_s
        try:
            instance = make_instance(
                P0,
                W,
                r_steps,
                C_steps,
                np.full(T, cfg.alpha_m),
                np.full(T, cfg.beta_per_km / 1000.0),
                **robust,
            )
            solution = self.optimizer.solve(
                instance, label=f"{self.label} at t={now_s:g}", time_limit_s=budget
            )
        except SolverLimitError as exc:  # stopped at the time budget: over budget
            return self._fallback(row, "slow", now_s, exc)
        except (SolveError, InstanceError) as exc:
            cause = "infeasible" if isinstance(exc, InfeasibleError) else "numerical"
            self.counts[f"failed_{cause}"] += 1
            return self._fallback(row, "failed", now_s, exc)
        finally:
            wall = time.perf_counter() - started
            self.timings.append({"time_s": now_s, "solve_s": wall})
        row.update(
            objective=solution.objective,
            J_E=solution.J_E,
            J_D_km=solution.J_D / 1000.0,
            objective_rounded=solution.objective_rounded,
            J_E_rounded=solution.J_E_rounded,
            J_D_km_rounded=solution.J_D_rounded / 1000.0,
            rounding_loss=solution.objective_rounded - solution.objective,
            alpha_violation_m=solution.alpha_violation,
            iterations=solution.telemetry.iterations,
        )
        if wall > budget:
            return self._fallback(row, "slow", now_s, f"took {wall:.2f} s > {budget:g} s")
        self.counts["solved"] += 1
        target = np.argmax(solution.X1_rounded, axis=1)
        planned = np.bincount(target, minlength=n).astype(float)
        self.planned_supply = planned
        row.update(_step_one(instance, solution))
        if not self.realtime:  # the plan's expected end positions replace GPS for the next step
            C1 = self.C[h2 % self.C.shape[0]]
            self.believed_xy[vacant] = expected_positions(solution.X1_rounded, C1, W)
        move = np.flatnonzero(target != region_now)
        g = self.context
        orders = []
        for i in move:
            edge = self.stations[vacant[i], target[i]]
            orders.append(
                Reposition(fleet.ids[vacant[i]], g.edge_ids[edge], float(g.edge_length_m[edge] / 2))
            )
        sent = np.abs(W[move, target[move]] - P0[move]).sum() / 1000.0 if move.size else 0.0
        row.update(
            status="solved",
            moved=int(move.size),
            sent_km=float(sent),
            predicted_supply=planned.astype(int).tolist(),
        )
        self.rows.append(row)
        return orders

    def _fallback(
        self, row: dict[str, Any], outcome: str, now_s: float, cause: object
    ) -> list[Reposition]:
        """A step without a usable plan (``failed`` or ``slow``): counted, logged, and no new
        repositions; the orders already given stand."""
        self.counts[outcome] += 1
        log.warning("%s: RHC step at t=%g %s, orders kept: %s", self.label, now_s, outcome, cause)
        self.rows.append({**row, "status": f"{outcome}: {cause}"})
        return []

    def match(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        open_requests: list[OpenRequest],
        repositioned: set[str],
    ) -> list[Assignment]:
        """In-region nearest vacant taxi, oldest request first; then across regions if allowed."""
        vacant = vacant_taxis(fleet, repositioned)
        if not open_requests or vacant.size == 0:
            return []
        xy = fleet.xy[vacant]
        region = self.context.partition.region_of(xy)
        free = np.ones(vacant.size, dtype=bool)
        pairs: list[Assignment] = []
        left: list[OpenRequest] = []
        for req in open_requests:
            candidates = np.flatnonzero(free & (region == req.region))
            if candidates.size == 0:
                left.append(req)
                continue
            d = np.abs(xy[candidates] - np.asarray(req.xy)).sum(axis=1)
            t = candidates[int(np.argmin(d))]
            free[t] = False
            pairs.append(Assignment(fleet.ids[vacant[t]], req.reservation_id))
        if left and self.cfg.match_across_regions and free.any():
            rest = np.flatnonzero(free)
            for r, t in nearest_vacant(np.array([q.xy for q in left]), xy[rest]):
                pairs.append(Assignment(fleet.ids[vacant[rest[t]]], left[r].reservation_id))
        return pairs

    # ------------------------------------------------------------------ outputs
    def tables(self) -> dict[str, pd.DataFrame]:
        """``rhc_steps`` (what each step saw and decided: the same for the same scenario and
        seed) and ``rhc_timings`` (the wall time of each solve, which is not)."""
        timings = pd.DataFrame(self.timings, columns=["time_s", "solve_s"])
        return {"rhc_steps": pd.DataFrame(self.rows), "rhc_timings": timings}

    def summary(self) -> dict[str, Any]:
        solved = [r for r in self.rows if r.get("status") == "solved"]
        return {
            "rhc_steps": self.counts["steps"],
            "rhc_solved": self.counts["solved"],
            "rhc_failed": self.counts["failed"],
            "rhc_failed_infeasible": self.counts["failed_infeasible"],
            "rhc_failed_numerical": self.counts["failed_numerical"],
            "rhc_slow": self.counts["slow"],
            "rhc_skipped": self.counts["skipped"],
            "rhc_solve_mean_s": float(np.mean([t["solve_s"] for t in self.timings]))
            if self.timings
            else float("nan"),
            "rhc_moved_total": int(sum(r["moved"] for r in solved)),
            "rhc_sent_km": float(sum(r["sent_km"] for r in solved)),
            # the LP's optimum (relaxed) against the plan that is sent (every step rounded)
            "rhc_J_E_relaxed_mean": _mean(solved, "J_E"),
            "rhc_J_E_rounded_mean": _mean(solved, "J_E_rounded"),
            "rhc_J_D_km_relaxed_mean": _mean(solved, "J_D_km"),
            "rhc_J_D_km_rounded_mean": _mean(solved, "J_D_km_rounded"),
            "rhc_rounding_loss_mean": _mean(solved, "rounding_loss"),
            "rhc_J_E1_relaxed_mean": _mean(solved, "J_E1"),
            "rhc_J_E1_rounded_mean": _mean(solved, "J_E1_rounded"),
            "rhc_rounding_loss_step1_mean": _mean(solved, "rounding_loss_step1"),
        }


def _step_one(instance: Any, solution: Any) -> dict[str, float]:
    """The first step's terms, relaxed and rounded: the plan that is sent is X^1 rounded, so
    its rounding loss is ``J_E1_rounded + beta J_D1_rounded - (J_E1 + beta J_D1)``; the
    whole plan's (``rounding_loss``) also rounds steps 2..T, which are never sent."""
    X = solution.X
    rounded = X.copy()
    rounded[0] = solution.X1_rounded
    beta = float(instance.beta[0])
    e_relaxed, e_rounded = mismatch(instance, X)[0], mismatch(instance, rounded)[0]
    d_relaxed = plan_distances(instance, X)[0].sum()
    d_rounded = plan_distances(instance, rounded)[0].sum()
    return {
        "J_E1": float(e_relaxed),
        "J_E1_rounded": float(e_rounded),
        "J_D1_km": float(d_relaxed / 1000.0),
        "J_D1_km_rounded": float(d_rounded / 1000.0),
        "rounding_loss_step1": float(e_rounded + beta * d_rounded - e_relaxed - beta * d_relaxed),
    }


def _mean(rows: list[dict[str, Any]], key: str) -> float:
    values = [r[key] for r in rows if key in r]
    return float(np.mean(values)) if values else float("nan")
