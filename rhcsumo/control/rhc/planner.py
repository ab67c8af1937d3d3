"""One step of the paper's Algorithm 1 over arrays: the controller that both plants share.

The SUMO loop's :class:`~rhcsumo.control.rhc.dispatcher.RhcDispatcher` and the trace replay
(:mod:`rhcsumo.replay`) call the same :meth:`RhcPlanner.step` with the vacant taxis' positions
and the number of busy taxis; it updates the forecast (:class:`ForecastDemand`), builds and
solves the LP, rounds X^1 and records the step. Only what surrounds it differs: the SUMO
dispatcher turns a target region into an order to a station edge, the replay into a leg to a
station point. Distances are in the plant's unit (metres on the road network, degrees in the
replay); ``unit`` names it in the step rows (``J_D_km`` or ``J_D_deg``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rhcsumo.control.rhc.bookkeeping import ForecastDemand, expected_positions, mobility_steps
from rhcsumo.control.rhc.instance import make_instance, mismatch, plan_distances
from rhcsumo.control.rhc.lp import Optimizer
from rhcsumo.control.rhc.scalable import ScalableOptimizer
from rhcsumo.errors import InfeasibleError, InstanceError, SolveError, SolverLimitError

log = logging.getLogger(__name__)
_EPS = 1e-6

METHODS = ("exact", "scalable")
KINDS = ("rhc", "rhc-no-realtime", "rhc-oracle", "rhc-robust")
OUTCOMES = ("solved", "failed", "failed_infeasible", "failed_numerical", "slow", "skipped")


def shortest_move(station_xy: np.ndarray) -> float:
    """The shortest L1 distance (the LP's) between two distinct stations of one taxi."""
    shortest = np.inf
    for j in range(station_xy.shape[1]):
        moves = np.abs(station_xy - station_xy[:, [j]]).sum(axis=2)
        if (moves > 0).any():
            shortest = min(shortest, float(moves[moves > 0].min()))
    return shortest


@dataclass(frozen=True)
class StepPlan:
    """What one step decided for its vacant taxis (in the order they were given): ``target``
    is each taxi's region in the rounded X^1, or None when the step sent nothing (skipped,
    failed or slow); ``move`` the taxis whose region changes; ``W`` their stations (N, n, 2)
    with a taxi's own-region station at its position."""

    target: np.ndarray | None
    region_now: np.ndarray
    move: np.ndarray
    W: np.ndarray


class RhcPlanner:
    """Algorithm 1 for a fleet of ``station_xy.shape[0]`` taxis (the rows of ``station_xy``,
    (taxis, n, 2): each taxi's station in every region, drawn once).

    ``kind`` is one of :data:`KINDS`: ``rhc-no-realtime`` plans on the positions its previous
    plan predicted (X_i^1 C^1 W_i, from ``start_xy`` at the start), ``rhc-robust`` on the
    forecast's interval, and ``C`` is the mobility the LP uses (the forecast's, or the day's
    true matrices for ``rhc-oracle``). ``method`` is ``exact`` (the paper's LP, rounded) or
    ``scalable`` (:mod:`rhcsumo.control.rhc.scalable`). ``alpha`` and ``beta`` are in the
    plant's unit."""

    def __init__(
        self,
        kind: str,
        forecast: Any,
        C: np.ndarray,
        period_s: float,
        station_xy: np.ndarray,
        start_xy: np.ndarray,
        region_of: Callable[[np.ndarray], np.ndarray],
        alpha: float,
        beta: float,
        horizon_steps: int,
        solver: str = "clarabel",
        method: str = "exact",
        time_budget_s: float | None = None,
        label: str = "rhc",
        unit: str = "km",
        unit_scale: float = 1e-3,
        raw_unit: str = "m",
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown RHC kind {kind!r}; choose one of {', '.join(KINDS)}")
        if method not in METHODS:
            raise ValueError(f"unknown RHC method {method!r}; choose one of {', '.join(METHODS)}")
        forecast.check_period(period_s)
        self.kind, self.forecast, self.C = kind, forecast, np.asarray(C, dtype=float)
        self.period_s = float(period_s)
        self.realtime = kind != "rhc-no-realtime"
        self.robust = kind == "rhc-robust"
        self.station_xy = np.asarray(station_xy, dtype=float)
        self.believed_xy = np.asarray(start_xy, dtype=float).copy()
        self.region_of = region_of
        self.alpha, self.beta, self.T = float(alpha), float(beta), int(horizon_steps)
        self.budget_s = time_budget_s or self.period_s
        self.label, self.unit, self.unit_scale = label, unit, float(unit_scale)
        self.raw_unit = raw_unit
        shortest = shortest_move(self.station_xy)
        if self.alpha < shortest:  # the LP cannot move any taxi between two stations
            name = f"alpha_{raw_unit}"
            log.warning(
                "%s: %s %g %s is shorter than any move between region stations (the shortest "
                "is %.4g %s); RHC will send no taxi; raise %s",
                label,
                name,
                self.alpha,
                raw_unit,
                shortest,
                raw_unit,
                name,
            )
        self.method = method
        self.optimizer = ScalableOptimizer() if method == "scalable" else Optimizer(solver)
        self.demand = ForecastDemand(forecast, period_s)
        self.planned_supply: np.ndarray | None = None  # per region, of the last step
        self.rows: list[dict[str, Any]] = []
        self.timings: list[dict[str, float]] = []
        self.counts = dict.fromkeys(("steps", *OUTCOMES), 0)

    def step(self, now_s: float, taxis: np.ndarray, xy: np.ndarray, n_o: int) -> StepPlan:
        """One RHC step for the vacant taxis ``taxis`` (indices into the fleet) at their
        positions ``xy`` (N, 2), with ``n_o`` taxis busy (the paper's occupied taxis)."""
        f = self.forecast
        self.counts["steps"] += 1
        taxis = np.asarray(taxis, dtype=np.int64)
        h2 = int((now_s + _EPS) // self.period_s)
        row: dict[str, Any] = {"time_s": now_s, "N": int(taxis.size), "n_occupied": int(n_o)}
        P0 = np.asarray(xy, dtype=float) if self.realtime else self.believed_xy[taxis]
        region_now = self.region_of(P0) if taxis.size else np.zeros(0, np.int64)
        n = f.r_hat.shape[1]
        vacant_by_region = np.bincount(region_now[region_now >= 0], minlength=n)
        row["vacant_by_region"] = vacant_by_region.tolist()
        # until the plan is solved, the plan's supply is the vacant taxis as they are
        self.planned_supply = vacant_by_region.astype(float)
        T = self.T
        r_steps = self.demand.steps(now_s, n_o, T)
        row["predicted_requests"] = r_steps[0].round(3).tolist()
        W = self.station_xy[taxis].copy()
        # A taxi that stays in its region drives nowhere: its station there is where it is, so
        # the LP charges no distance for staying (the paper: idle distance is nonzero only when
        # a vacant taxi is sent to another region).
        inside = np.flatnonzero(region_now >= 0)
        W[inside, region_now[inside]] = P0[inside]
        nothing = StepPlan(None, region_now, np.zeros(0, np.int64), W)
        # A taxi farther than alpha from every station of its own (a position outside every
        # region, or believed there without real-time data) cannot take part: it would make the
        # LP infeasible. It stays, counted in the row.
        reach = np.abs(W - P0[:, None, :]).sum(axis=2).min(axis=1) <= self.alpha + 1e-12
        row["beyond_alpha"] = int((~reach).sum())
        if taxis.size == 0 or not reach.any() or np.any(r_steps.sum(axis=1) <= 0):
            self.counts["skipped"] += 1
            self.rows.append({**row, "status": "skipped: no vacant taxi or no predicted demand"})
            return nothing
        C_steps = mobility_steps(self.C, h2, T)
        robust: dict[str, np.ndarray] = {}
        if self.robust:
            R1, R2 = self.demand.interval_steps(now_s, T)
            robust = {"R1": R1, "R2": R2, "Rtilde": r_steps.sum(axis=1)}
        started = time.perf_counter()
        try:
            instance = make_instance(
                P0[reach],
                W[reach],
                r_steps,
                C_steps,
                np.full(T, self.alpha),
                np.full(T, self.beta),
                **robust,
            )
            solution = self.optimizer.solve(
                instance, label=f"{self.label} at t={now_s:g}", time_limit_s=self.budget_s
            )
        except SolverLimitError as exc:  # stopped at the time budget: over budget
            return self._fallback(row, "slow", now_s, exc, nothing)
        except (SolveError, InstanceError) as exc:
            cause = "infeasible" if isinstance(exc, InfeasibleError) else "numerical"
            self.counts[f"failed_{cause}"] += 1
            return self._fallback(row, "failed", now_s, exc, nothing)
        finally:
            wall = time.perf_counter() - started
            self.timings.append({"time_s": now_s, "solve_s": wall})
        u, s = self.unit, self.unit_scale
        row.update(
            {
                "objective": solution.objective,
                "J_E": solution.J_E,
                f"J_D_{u}": solution.J_D * s,
                "objective_rounded": solution.objective_rounded,
                "J_E_rounded": solution.J_E_rounded,
                f"J_D_{u}_rounded": solution.J_D_rounded * s,
                "rounding_loss": solution.objective_rounded - solution.objective,
                # in the LP's own unit (metres on the road, degrees in the replay)
                f"alpha_violation_{self.raw_unit}": solution.alpha_violation,
                "iterations": solution.telemetry.iterations,
            }
        )
        if wall > self.budget_s:
            return self._fallback(
                row, "slow", now_s, f"took {wall:.2f} s > {self.budget_s:g} s", nothing
            )
        self.counts["solved"] += 1
        target = region_now.copy()
        target[reach] = np.argmax(solution.X1_rounded, axis=1)
        planned = np.bincount(target[target >= 0], minlength=n).astype(float)
        self.planned_supply = planned
        row.update(_step_one(instance, solution, u, s))
        if not self.realtime:  # the plan's expected end positions replace GPS for the next step
            C1 = self.C[h2 % self.C.shape[0]]
            self.believed_xy[taxis[reach]] = expected_positions(solution.X1_rounded, C1, W[reach])
        move = np.flatnonzero(reach & (target != region_now))
        sent = np.abs(W[move, target[move]] - P0[move]).sum() * s if move.size else 0.0
        row.update(
            {
                "status": "solved",
                "moved": int(move.size),
                f"sent_{u}": float(sent),
                "predicted_supply": planned.astype(int).tolist(),
            }
        )
        self.rows.append(row)
        return StepPlan(target, region_now, move, W)

    def _fallback(
        self, row: dict[str, Any], outcome: str, now_s: float, cause: object, nothing: StepPlan
    ) -> StepPlan:
        """A step without a usable plan (``failed`` or ``slow``): counted, logged, and no new
        orders; the orders already given stand."""
        self.counts[outcome] += 1
        log.warning("%s: RHC step at t=%g %s, orders kept: %s", self.label, now_s, outcome, cause)
        self.rows.append({**row, "status": f"{outcome}: {cause}"})
        return nothing

    def summary(self) -> dict[str, Any]:
        """The run's RHC counts, solve time and the relaxed against the rounded plan."""
        solved = [r for r in self.rows if r.get("status") == "solved"]
        u = self.unit
        c = self.counts
        return {
            "rhc_steps": c["steps"],
            "rhc_solved": c["solved"],
            "rhc_failed": c["failed"],
            "rhc_failed_infeasible": c["failed_infeasible"],
            "rhc_failed_numerical": c["failed_numerical"],
            "rhc_slow": c["slow"],
            "rhc_skipped": c["skipped"],
            "rhc_solve_mean_s": float(np.mean([t["solve_s"] for t in self.timings]))
            if self.timings
            else float("nan"),
            "rhc_moved_total": int(sum(r["moved"] for r in solved)),
            f"rhc_sent_{u}": float(sum(r[f"sent_{u}"] for r in solved)),
            # the LP's optimum (relaxed) against the plan that is sent (every step rounded)
            "rhc_J_E_relaxed_mean": _mean(solved, "J_E"),
            "rhc_J_E_rounded_mean": _mean(solved, "J_E_rounded"),
            f"rhc_J_D_{u}_relaxed_mean": _mean(solved, f"J_D_{u}"),
            f"rhc_J_D_{u}_rounded_mean": _mean(solved, f"J_D_{u}_rounded"),
            "rhc_rounding_loss_mean": _mean(solved, "rounding_loss"),
            "rhc_J_E1_relaxed_mean": _mean(solved, "J_E1"),
            "rhc_J_E1_rounded_mean": _mean(solved, "J_E1_rounded"),
            "rhc_rounding_loss_step1_mean": _mean(solved, "rounding_loss_step1"),
        }


def _step_one(instance: Any, solution: Any, unit: str, scale: float) -> dict[str, float]:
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
        f"J_D1_{unit}": float(d_relaxed * scale),
        f"J_D1_{unit}_rounded": float(d_rounded * scale),
        "rounding_loss_step1": float(e_rounded + beta * d_rounded - e_relaxed - beta * d_relaxed),
    }


def _mean(rows: list[dict[str, Any]], key: str) -> float:
    values = [r[key] for r in rows if key in r]
    return float(np.mean(values)) if values else float("nan")
