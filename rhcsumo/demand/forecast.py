"""The forecast the controller sees: the learned model's (or the Poisson rates') demand per t1
slot and mobility per t2 slot, for one day type. Pure over arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.errors import ConfigError

# Poisson rates are per hour: their t1.
POISSON_SLOT_S = 3600


@dataclass(frozen=True)
class Forecast:
    """What the controller knows of demand for one day type: per t1 slot (S1, n) r_hat, the
    interval [r_lo, r_hi] and pd; per t2 slot (S2, n, n) the mobility matrices."""

    r_hat: np.ndarray
    r_lo: np.ndarray
    r_hi: np.ndarray
    pd: np.ndarray
    C: np.ndarray
    slot_s: int
    mobility_slot_s: int

    def check_period(self, period_s: float) -> None:
        """Raise ValueError unless this forecast fits the dispatch period t2: its mobility
        matrices are per t2 slot and t2 divides its demand slot t1."""
        if abs(self.mobility_slot_s - period_s) > 1e-6:
            raise ValueError(
                f"the mobility matrices are per {self.mobility_slot_s} s slot but t2 is "
                f"{period_s:g} s; learn the model with history.mobility_slot_s = t2"
            )
        ratio = self.slot_s / period_s
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"the dispatch period t2 ({period_s:g} s) must divide the model's demand slot "
                f"t1 ({self.slot_s:g} s)"
            )


def poisson_forecast(
    rates_per_hour: list[float], region_edges: list[np.ndarray], destination: str, period_s: int
) -> Forecast:
    """The RHC's demand knowledge in a Poisson scenario: the true rates, no uncertainty, drop-offs
    uniform over the regions with edges, and the destination rule as the mobility matrix.
    ``period_s`` (t2) divides an hour, as the scenario's validation ensures."""
    n = len(region_edges)
    usable = np.array([e.size > 0 for e in region_edges], dtype=float)
    rates = np.asarray(rates_per_hour, dtype=float)
    r_hat = np.tile(rates, (86_400 // POISSON_SLOT_S, 1))
    if destination == "same-region":
        C = np.eye(n)
    else:
        C = np.tile(usable, (n, 1))
        if destination == "other-region":
            np.fill_diagonal(C, 0.0)
        sums = C.sum(axis=1, keepdims=True)
        C = np.where(sums > 0, C / np.where(sums > 0, sums, 1), np.eye(n))
    return Forecast(
        r_hat=r_hat,
        r_lo=r_hat,
        r_hi=r_hat,
        pd=np.tile(usable / usable.sum(), (86_400 // POISSON_SLOT_S, 1)),
        C=np.broadcast_to(C, (86_400 // period_s, n, n)).copy(),
        slot_s=POISSON_SLOT_S,
        mobility_slot_s=period_s,
    )


def model_forecast(model: Any, date: str, scale: float = 1.0) -> Forecast:
    """The RHC's demand knowledge from a learned model, for the day type of ``date``; requests
    (and their interval) times ``scale`` (``demand.scale``)."""
    from rhcsumo.demand.replay import local_midnight

    t = model.day_type(local_midnight(date) + 12 * 3600)
    if np.isnan(model.r_mean[t]).all():
        raise ConfigError(f"the demand model has no {('weekday', 'weekend')[t]} data for {date}")
    return Forecast(
        r_hat=np.nan_to_num(model.r_mean[t]) * scale,
        r_lo=np.nan_to_num(model.r_lo[t]) * scale,
        r_hi=np.nan_to_num(model.r_hi[t]) * scale,
        pd=np.nan_to_num(model.pd[t]),
        C=model.C[t],
        slot_s=model.slot_s,
        mobility_slot_s=model.mobility_slot_s,
    )


def true_mobility(day_requests: pd.DataFrame, n: int, period_s: float) -> np.ndarray:
    """The day's own mobility matrices per t2 slot (rhc-oracle), (S2, n, n): C[h, j, l] is the
    share of the day's replayed trips picked up in region j during t2 slot h that end in
    region l, from the requests a run of the whole day replays (``day_requests``, the layout of
    :func:`rhcsumo.demand.replay.trace_requests`; a trip that ends outside the network is no
    move between regions). A slot and region without any trip keeps its taxis (identity row)."""
    from rhcsumo.demand.model import row_normalise

    slots = int(86_400 // period_s)
    counts = np.zeros((slots, n, n))
    origin = day_requests["origin_region"].to_numpy()
    destination = day_requests["destination_region"].to_numpy()
    inside = (origin >= 0) & (destination >= 0) & ~day_requests["dropoff_outside"].to_numpy(bool)
    slot = np.floor(day_requests["time_s"].to_numpy() / period_s).astype(np.int64)
    inside &= (slot >= 0) & (slot < slots)
    np.add.at(counts, (slot[inside], origin[inside], destination[inside]), 1.0)
    return row_normalise(counts)[0]
