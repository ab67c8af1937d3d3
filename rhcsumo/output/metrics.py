"""Run metrics as pure functions over arrays; each docstring states its formula."""

from __future__ import annotations

import numpy as np
import pandas as pd

from rhcsumo.sim.states import TaxiState

# Columns of the per-taxi distance accumulator, indexed by TaxiState (0..3).
N_TAXI_STATES = 4


def supply_demand_mismatch(vacant_per_region: np.ndarray, requests_per_region: np.ndarray) -> float:
    """The paper's mismatch for one slot: ``sum_j | v_j / N - r_j / R |``.

    ``v_j`` is the number of vacant taxis in region j at the start of the slot, ``N = sum_j v_j``,
    ``r_j`` the number of requests arising in region j during the slot and ``R = sum_j r_j``.
    It lies in [0, 2]; it is NaN when N = 0 or R = 0 (a ratio of nothing is undefined).
    """
    v = np.asarray(vacant_per_region, dtype=float)
    r = np.asarray(requests_per_region, dtype=float)
    if v.shape != r.shape:
        raise ValueError(f"shapes differ: {v.shape} vacant vs {r.shape} requests")
    big_n, big_r = v.sum(), r.sum()
    if big_n <= 0 or big_r <= 0:
        return float("nan")
    return float(np.abs(v / big_n - r / big_r).sum())


def accumulate_state_distance(
    totals_m: np.ndarray,
    previous_state: np.ndarray,
    previous_odometer_m: np.ndarray,
    odometer_m: np.ndarray,
) -> None:
    """Add each taxi's odometer increase to the column of the state it was in, in place.

    ``totals_m[i, s] += odometer_m[i] - previous_odometer_m[i]`` with ``s = previous_state[i]``:
    the distance driven between two samples is charged to the state at the earlier sample. State
    changes happen while a taxi stands at a pickup or drop-off stop, so sampling every SUMO step
    charges every metre to the right state. Taxis not inserted (state -1) are skipped.
    """
    delta = np.asarray(odometer_m, dtype=float) - np.asarray(previous_odometer_m, dtype=float)
    state = np.asarray(previous_state)
    inserted = state >= 0
    if np.any(delta[inserted] < -1e-6):
        raise ValueError("an odometer decreased")
    np.add.at(totals_m, (np.flatnonzero(inserted), state[inserted]), delta[inserted])


def state_distance_km(totals_m: np.ndarray) -> dict[str, float]:
    """Fleet totals in km: vacant (cruising and repositioning), to pickup, empty (their sum, the
    paper's idle distance) and occupied (states 2 and 3)."""
    col = totals_m.sum(axis=0) / 1000.0
    vacant = float(col[TaxiState.VACANT])
    pickup = float(col[TaxiState.TO_PICKUP])
    occupied = float(col[TaxiState.OCCUPIED] + col[TaxiState.OCCUPIED_AND_PICKUP])
    return {
        "vacant_km": vacant,
        "to_pickup_km": pickup,
        "idle_km": vacant + pickup,
        "occupied_km": occupied,
    }


def wait_statistics(waits_s: np.ndarray) -> dict[str, float]:
    """Mean, median and 95th percentile (linear interpolation) of pickup waits; NaN if none."""
    waits = np.asarray(waits_s, dtype=float)
    waits = waits[~np.isnan(waits)]
    if waits.size == 0:
        nan = float("nan")
        return {"wait_mean_s": nan, "wait_median_s": nan, "wait_p95_s": nan}
    return {
        "wait_mean_s": float(waits.mean()),
        "wait_median_s": float(np.median(waits)),
        "wait_p95_s": float(np.percentile(waits, 95)),
    }


def space_mean_speed(distance_m: np.ndarray, moving_time_s: np.ndarray) -> float:
    """Network-wide mean speed in m/s: total distance over total time not spent at stops.

    ``sum_v distance_v / sum_v (duration_v - stop_time_v)``; NaN if no vehicle moved.
    """
    time = float(np.sum(moving_time_s))
    return float(np.sum(distance_m)) / time if time > 0 else float("nan")


# A request time within this of a slot boundary belongs to the later slot.
_SLOT_EPS = 1e-6

# The supply sides of the mismatch forms of a slot (columns of ``slots.parquet``), and the
# demand sides: see ``docs/metrics.md``.
SUPPLY_FORMS = {
    "plan": "plan_supply",  # the plan's supply: RHC's rounded X^1, else the vacant taxis it saw
    "after": "after_supply",  # right after the orders, taxis under way at their targets
    "mean": "mean_supply",  # the time average over the slot's matching ticks
    "start": "vacant",  # at the slot's first step
}
DEMAND_FORMS = {"predicted": "predicted", "realised": "requests"}


def requests_per_slot(
    slot_starts: np.ndarray,
    n_regions: int,
    request_times: np.ndarray,
    request_regions: np.ndarray,
    period_s: float,
) -> np.ndarray:
    """(slots, regions) requests arising in each slot and region; a request outside the slots
    or in no region (-1) is not counted."""
    k = len(slot_starts)
    requests = np.zeros((k, n_regions), dtype=np.int64)
    if np.size(request_times) and k:
        slot = np.floor((request_times - slot_starts[0]) / period_s + _SLOT_EPS).astype(np.int64)
        regions = np.asarray(request_regions)
        keep = (slot >= 0) & (slot < k) & (regions >= 0) & (regions < n_regions)
        np.add.at(requests, (slot[keep], regions[keep]), 1)
    return requests


def slot_table(
    slot_starts: np.ndarray,
    vacant_per_region: np.ndarray,
    request_times: np.ndarray,
    request_regions: np.ndarray,
    period_s: float,
    supply: dict[str, np.ndarray] | None = None,
    predicted: np.ndarray | None = None,
    weight: np.ndarray | None = None,
) -> pd.DataFrame:
    """One row per (slot, region): vacant taxis at the slot's start, requests arising in it, and
    the slot's supply-demand mismatch in each form (same value on every row of a slot).

    ``supply`` maps ``plan``, ``after`` and ``mean`` to (slots, regions) counts (a form not
    given, or a slot's NaN row, has NaN mismatch); ``predicted`` is the (slots, regions)
    forecast r^1 of each slot's plan; ``weight`` the slot's weight in a weighted mean (its
    vacant taxis at the plan tick; by default those at its start). ``mismatch`` is the legacy
    name of ``mismatch_start_realised``. A request outside the slots or in no region (-1) is
    not counted; no slot (a run stopped before its first one) is an empty table."""
    vacant_per_region = np.asarray(vacant_per_region)
    k, n = vacant_per_region.shape
    requests = requests_per_slot(slot_starts, n, request_times, request_regions, period_s)
    nan = np.full((k, n), np.nan)
    sides = {
        "plan_supply": nan,
        "after_supply": nan,
        "mean_supply": nan,
        **{
            SUPPLY_FORMS[name]: np.asarray(v, float).reshape(k, n)
            for name, v in (supply or {}).items()
        },
        "vacant": vacant_per_region,
    }
    demand = {
        "predicted": nan if predicted is None else np.asarray(predicted, float).reshape(k, n),
        "requests": requests,
    }
    if weight is None:
        weight = vacant_per_region.sum(axis=1)
    table = {
        "slot": np.repeat(np.arange(k), n),
        "start_s": np.repeat(np.asarray(slot_starts, dtype=float), n),
        "region": np.tile(np.arange(n), k),
        "vacant": vacant_per_region.reshape(-1).astype(np.int64),
        "requests": requests.reshape(-1),
        "plan_supply": sides["plan_supply"].reshape(-1),
        "after_supply": sides["after_supply"].reshape(-1),
        "mean_supply": sides["mean_supply"].reshape(-1),
        "predicted": demand["predicted"].reshape(-1),
        "weight": np.repeat(np.asarray(weight, dtype=float), n),
    }
    for s_name, s_column in SUPPLY_FORMS.items():
        for d_name, d_column in DEMAND_FORMS.items():
            values = [_mismatch_or_nan(sides[s_column][i], demand[d_column][i]) for i in range(k)]
            table[f"mismatch_{s_name}_{d_name}"] = np.repeat(np.array(values, dtype=float), n)
    table["mismatch"] = table["mismatch_start_realised"]
    return pd.DataFrame(table)


def _mismatch_or_nan(supply: np.ndarray, demand: np.ndarray) -> float:
    if np.isnan(supply).any() or np.isnan(demand).any():
        return float("nan")
    return supply_demand_mismatch(supply, demand)


def mismatch_summary(slots: pd.DataFrame) -> dict[str, float]:
    """Every mismatch form of ``slots`` over its slots: ``mismatch_<supply>_<demand>`` weighted by
    the slots' ``weight`` (their vacant taxis), ``..._unweighted`` the plain mean over slots
    where the form is defined; ``mismatch_mean`` is the legacy unweighted slot-start form."""
    per_slot = slots.drop_duplicates("slot")
    weight = per_slot["weight"].to_numpy(dtype=float) if "weight" in per_slot else None
    out: dict[str, float] = {}
    for s_name in SUPPLY_FORMS:
        for d_name in DEMAND_FORMS:
            key = f"mismatch_{s_name}_{d_name}"
            if key not in per_slot:
                continue
            m = per_slot[key].to_numpy(dtype=float)
            ok = np.isfinite(m)
            out[f"{key}_unweighted"] = float(m[ok].mean()) if ok.any() else float("nan")
            if weight is not None:
                w_ok = ok & np.isfinite(weight) & (weight > 0)
                out[key] = (
                    float(np.average(m[w_ok], weights=weight[w_ok])) if w_ok.any() else float("nan")
                )
    legacy = per_slot["mismatch"].to_numpy(dtype=float) if "mismatch" in per_slot else np.zeros(0)
    finite = np.isfinite(legacy)
    out["mismatch_mean"] = float(legacy[finite].mean()) if finite.any() else float("nan")
    out["mismatch_slots"] = int(finite.sum())
    return out


def tick_mismatch(counts: np.ndarray, slot: np.ndarray, per_slot_demand: np.ndarray) -> np.ndarray:
    """The mismatch of each matching tick's vacant taxis per region (``counts``, (ticks, n))
    against the demand of its slot (``per_slot_demand[slot]``); NaN for a tick before the first
    slot or whose slot's demand is unknown."""
    out = np.full(len(counts), np.nan)
    for t, k in enumerate(np.asarray(slot, dtype=np.int64)):
        if 0 <= k < len(per_slot_demand):
            out[t] = _mismatch_or_nan(np.asarray(counts[t], float), per_slot_demand[k])
    return out
