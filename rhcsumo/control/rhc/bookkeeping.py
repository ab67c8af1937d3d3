"""The bookkeeping of the paper's Algorithm 1 (Section IV), as pure functions over arrays.

Glossary (the paper's names; slots are 0-based here, 1-based in the paper):

- t1 (``slot_s``): the slot of the demand model, h1 its index in the day; t2 (``period_s``):
  the dispatch period, h2 its index in the day; H = t1 / t2 (an integer).
- n_o: taxis not vacant at the step (occupied, or on their way to a pickup).
- r_o(h1) = ceil(pd(h1) * n_o): what the occupied taxis will serve after they drop off in
  region j (Section IV-A, "Update r"); r = r_hat(h1) - r_o(h1), clipped at 0 (a negative
  request count has no meaning for the supply-demand ratio).
- r^k, k = 1..T: r / H while step k ends inside the current t1 slot, else r_hat of the slot in
  which step k ends, divided by H ("Update r^k"). Intervals for the robust problem follow the
  same rule with R1, R2 in place of r_hat.
- C^k, k = 1..T-1: C_hat of the t2 slot of step k (the matrix that takes a taxi from its step-k
  region to its step-(k+1) position).
"""

from __future__ import annotations

import math

import numpy as np


def slots_ratio(slot_s: float, period_s: float) -> int:
    """H = t1 / t2; raise ValueError unless t2 divides t1."""
    ratio = slot_s / period_s
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(
            f"the dispatch period t2 ({period_s:g} s) must divide the demand slot t1 ({slot_s:g} s)"
        )
    return round(ratio)


def occupied_service(pd_h1: np.ndarray, n_occupied: int) -> np.ndarray:
    """r_o(h1) = ceil(pd(h1) * n_o), per region."""
    return np.ceil(np.asarray(pd_h1, dtype=float) * n_occupied - 1e-9)


def slot_demand(r_hat_h1: np.ndarray, pd_h1: np.ndarray, n_occupied: int) -> np.ndarray:
    """r = max(r_hat(h1) - r_o(h1), 0): what the vacant taxis should serve in slot h1."""
    return np.maximum(np.asarray(r_hat_h1, dtype=float) - occupied_service(pd_h1, n_occupied), 0)


def demand_steps(
    r: np.ndarray,
    r_hat: np.ndarray,
    h2: int,
    slot_s: float,
    period_s: float,
    T: int,
) -> np.ndarray:
    """(T, n) predicted requests r^k of the next T steps from the current t2 slot ``h2``.

    ``r`` is the current slot's demand (:func:`slot_demand`) and ``r_hat`` the model's (S1, n)
    requests per t1 slot of the day; slots past midnight wrap to the next day's.
    """
    H = slots_ratio(slot_s, period_s)
    r_hat = np.asarray(r_hat, dtype=float)
    slots = r_hat.shape[0]
    h1 = (h2 * period_s) // slot_s
    out = np.empty((T, r_hat.shape[1]))
    for k in range(1, T + 1):
        end = (h2 + k) * period_s
        if end <= (h1 + 1) * slot_s + 1e-9:
            out[k - 1] = np.asarray(r, dtype=float) / H
        else:
            out[k - 1] = r_hat[(math.ceil(end / slot_s - 1e-9) - 1) % slots] / H
    return out


def mobility_steps(C: np.ndarray, h2: int, T: int) -> np.ndarray:
    """(T-1, n, n): C^k = C_hat of the t2 slot of step k, for k = 1..T-1 (wrapping the day)."""
    C = np.asarray(C, dtype=float)
    return (
        np.stack([C[(h2 + k - 1) % C.shape[0]] for k in range(1, T)])
        if T > 1
        else np.zeros((0, C.shape[1], C.shape[2]))
    )


def draw_stations(
    rng: np.random.Generator, region_edges: list[np.ndarray], edge_xy: np.ndarray, taxis: int
) -> np.ndarray:
    """(taxis, n) edge index of each taxi's station in every region, drawn once (the paper picks
    a random station per region for each taxi). A region without an edge gets the edge nearest
    to the centroid of all edges instead, so that W is always defined; no demand is ever there."""
    n = len(region_edges)
    out = np.empty((taxis, n), dtype=np.int64)
    centre = edge_xy.mean(axis=0)
    fallback = int(np.argmin(((edge_xy - centre) ** 2).sum(axis=1)))
    for j, edges in enumerate(region_edges):
        out[:, j] = rng.choice(edges, size=taxis) if edges.size else fallback
    return out


def expected_positions(X1: np.ndarray, C1: np.ndarray, W: np.ndarray) -> np.ndarray:
    """The paper's predicted end-of-step position P_i = X_i^1 C^1 W_i (eq. EP), (N, 2)."""
    p = np.asarray(X1, dtype=float) @ np.asarray(C1, dtype=float)  # (N, n)
    return np.einsum("in,inc->ic", p, np.asarray(W, dtype=float))


class ForecastDemand:
    """The requests Algorithm 1 plans on at each step, from a forecast
    (:class:`rhcsumo.demand.forecast.Forecast`): r (and its interval) updated with n_o at the
    start of each t1 slot, the paper's "update r", then r^k of the next T steps. The RHC plans
    on it, and the loop computes the same r^1 for every other dispatcher, so that the plan's
    mismatch compares across dispatchers."""

    def __init__(self, forecast, period_s: float) -> None:
        self.forecast = forecast
        self.period_s = float(period_s)
        self._h1: int | None = None
        self.r = self.r_lo = self.r_hi = None

    def _h2(self, now_s: float) -> int:
        return int((now_s + 1e-6) // self.period_s)

    def update(self, now_s: float, n_occupied: int) -> None:
        """At the first step of a t1 slot, r = r_hat(h1) - r_o(h1) for the n_o taxis now busy."""
        f = self.forecast
        h1 = int((now_s + 1e-6) // f.slot_s) % f.r_hat.shape[0]
        if self._h1 != h1:
            self._h1 = h1
            self.r = slot_demand(f.r_hat[h1], f.pd[h1], n_occupied)
            self.r_lo = slot_demand(f.r_lo[h1], f.pd[h1], n_occupied)
            self.r_hi = slot_demand(f.r_hi[h1], f.pd[h1], n_occupied)

    def steps(self, now_s: float, n_occupied: int, T: int) -> np.ndarray:
        """(T, n) r^k for the step at ``now_s``."""
        self.update(now_s, n_occupied)
        f = self.forecast
        return demand_steps(self.r, f.r_hat, self._h2(now_s), f.slot_s, self.period_s, T)

    def interval_steps(self, now_s: float, T: int) -> tuple[np.ndarray, np.ndarray]:
        """(T, n) lower and upper r^k of the robust problem (after :meth:`steps`)."""
        f, h2 = self.forecast, self._h2(now_s)
        return (
            demand_steps(self.r_lo, f.r_lo, h2, f.slot_s, self.period_s, T),
            demand_steps(self.r_hi, f.r_hi, h2, f.slot_s, self.period_s, T),
        )
