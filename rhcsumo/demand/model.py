"""The paper's learned demand and mobility model (Section V-A), from historical traces.

Glossary (the paper's names): n regions; slots h1 of length t1 (``slot_s``, default 1 h) for
requests and drop-offs, slots h2 of length t2 (``mobility_slot_s``) for the mobility matrix;
d days of one day type (weekday or weekend); B bootstrap resamples.

- ``r_d(h1)``, ``dp_d(h1)``: pickups and drop-offs per region in slot h1 of day d.
- Bootstrap: draw d days with replacement B times; each draw gives the mean over its days,
  ``r^b(h1)``. Then ``r_hat = mean_b r^b`` and ``V_hat = mean_b (r^b - r_hat)**2`` (the paper's
  eq. (variance_r) prints the difference without its square; the variance is meant).
- Robust interval: ``[max(0, r_hat - sqrt(V_hat)), r_hat + sqrt(V_hat)]`` (clipped at 0 because
  a negative demand bound means nothing to the robust problem).
- ``pd_j(h1) = dp_hat_j(h1) / sum_j dp_hat_j(h1)`` (zero when no drop-off was recorded).
- Mobility ``C_hat(h2)``: ``T_d(h2)_ij`` counts trips picked up in region i during slot h2 of day
  d and dropped off in region j; ``T_hat`` is its bootstrap mean and ``C_hat_ij = T_hat_ij /
  sum_j T_hat_ij``. A region with no outgoing trip in a slot gets the identity row: a vacant taxi
  there is predicted to stay in place. The bootstrap mean is computed exactly from the mean of
  the resampling weights (the mean of B linear estimates is the estimate at the mean weights).

Events and trips are placed by their position (pickup, drop-off) and local time; those outside
every region do not count. Only complete days are used (:func:`complete_days`).
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from zipfile import BadZipFile

import numpy as np
import pandas as pd

from rhcsumo.demand import history
from rhcsumo.demand.model_checks import _ARRAYS, DAY_TYPES, check_model
from rhcsumo.errors import ModelError, clip
from rhcsumo.files import npz_shapes
from rhcsumo.network.regions import Partition, partition_from_dict

MODEL_VERSION = 1


@dataclass(frozen=True)
class DemandModel:
    """Learned r_hat, V_hat, intervals, pd and C_hat, indexed ``[day_type, slot, ...]``.

    Day type 0 is weekday, 1 weekend. ``r_*``, ``dp_*``, ``pd`` are (2, S1, n) with S1 = 86400 /
    slot_s; ``C`` is (2, S2, n, n) and ``C_no_trips`` (2, S2, n) with S2 = 86400 /
    mobility_slot_s. A day type with no day has all-NaN demand (and identity C). ``learning``
    says how it was learned (empty in files written before it was recorded): ``replayable``,
    the network and ``max_snap_m``, ``exclude_dates`` and ``held_out``.
    """

    slot_s: int
    mobility_slot_s: int
    bootstrap: int
    seed: int
    partition: dict[str, Any]
    days: dict[str, list[str]]
    r_mean: np.ndarray
    r_var: np.ndarray
    r_lo: np.ndarray
    r_hi: np.ndarray
    dp_mean: np.ndarray
    dp_var: np.ndarray
    pd: np.ndarray
    C: np.ndarray
    C_no_trips: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)
    learning: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.r_mean.shape[2]

    @property
    def dates(self) -> list[str]:
        """The local dates (YYYY-MM-DD) the model was learned on, of both day types, sorted."""
        return sorted(d for days in self.days.values() for d in days)

    def regions(self) -> Partition:
        return partition_from_dict(self.partition)

    def day_type(self, unix_s: float) -> int:
        """0 for a local weekday, 1 for a weekend day."""
        day = history.local_day(np.array([int(unix_s)]))
        return int(history.is_weekend_day(day)[0])

    def save(self, path: str | Path) -> None:
        """Write the model as one compressed ``.npz``: the arrays plus a JSON ``meta`` string."""
        path = Path(path)
        meta = {
            "version": MODEL_VERSION,
            "slot_s": self.slot_s,
            "mobility_slot_s": self.mobility_slot_s,
            "bootstrap": self.bootstrap,
            "seed": self.seed,
            "partition": self.partition,
            "days": self.days,
            "info": self.info,
            "learning": self.learning,
        }
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> DemandModel:
        path = Path(path)
        if path.is_file():  # sized from the headers before anything is loaded
            try:
                names = set(npz_shapes(path))
            except ValueError as exc:
                raise ModelError(f"{path}: not a demand model file ({exc})") from None
            unknown = sorted(names - {*_ARRAYS, "meta"})
            if unknown:
                raise ModelError(
                    f"{path}: unknown array(s) {', '.join(unknown)}; not a demand model"
                )
        try:
            # our own handle: np.load leaves its file open when the zip is corrupt
            with path.open("rb") as handle, np.load(handle, allow_pickle=False) as data:
                arrays = {name: data[name] for name in _ARRAYS}
                meta = json.loads(str(data["meta"]))
        except FileNotFoundError:
            raise ModelError(f"{path}: demand model file not found") from None
        except (
            OSError,
            ValueError,
            KeyError,
            EOFError,
            TypeError,
            BadZipFile,
            zlib.error,
        ) as exc:
            raise ModelError(
                f"{path}: not a demand model file ({exc}); learn one with python -m rhcsumo "
                "learn-demand"
            ) from None
        if not isinstance(meta, dict):
            raise ModelError(f"{path}: not a demand model file (its meta is not a mapping)")
        if meta.get("version") != MODEL_VERSION:
            raise ModelError(
                f"{path}: demand model version {meta.get('version')} is not {MODEL_VERSION}; "
                "learn it again with python -m rhcsumo learn-demand"
            )
        for key in ("slot_s", "mobility_slot_s", "bootstrap", "seed"):
            value = meta.get(key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ModelError(f"{path}: its meta {key} is {clip(value)}, not a whole number")
        for key in ("info", "learning"):
            if not isinstance(meta.get(key, {}), dict):
                raise ModelError(f"{path}: its meta {key} is not a mapping")
        try:
            model = cls(
                slot_s=int(meta["slot_s"]),
                mobility_slot_s=int(meta["mobility_slot_s"]),
                bootstrap=int(meta["bootstrap"]),
                seed=int(meta["seed"]),
                partition=meta["partition"],
                days=meta["days"],
                info=meta.get("info", {}),
                learning=meta.get("learning", {}),
                **arrays,
            )
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise ModelError(f"{path}: a malformed demand model file ({exc!r})") from None
        check_model(model, path)
        return model


# ----------------------------------------------------------------------------- days


@dataclass(frozen=True)
class DaySelection:
    used: np.ndarray  # local day numbers, sorted
    excluded: dict[str, str]  # date -> reason


def complete_days(records: pd.DataFrame, min_share: float = 0.75) -> DaySelection:
    """Local days that the traces cover: records in the day's first and last hour, and at least
    ``min_share`` of the median day's number of records (a day when much of the fleet stopped
    reporting would bias every count down)."""
    local = history.local_seconds(records["time"].to_numpy())
    day = local // history.SECONDS_PER_DAY
    second = local % history.SECONDS_PER_DAY
    frame = pd.DataFrame({"day": day, "second": second})
    stats = frame.groupby("day")["second"].agg(["min", "max", "size"])
    median = float(stats["size"].median()) if len(stats) else 0.0
    used, excluded = [], {}
    for d, row in stats.iterrows():
        label = history.day_label(int(d))
        if row["min"] >= 3600 or row["max"] < history.SECONDS_PER_DAY - 3600:
            excluded[label] = (
                f"partial: records from {row['min'] // 3600:02.0f}:{row['min'] % 3600 // 60:02.0f}"
                f" to {row['max'] // 3600:02.0f}:{row['max'] % 3600 // 60:02.0f}"
            )
        elif row["size"] < min_share * median:
            excluded[label] = (
                f"{int(row['size']):,} records, {row['size'] / median:.0%} of the median day"
            )
        else:
            used.append(int(d))
    return DaySelection(np.array(used, dtype=np.int64), excluded)


# ----------------------------------------------------------------------------- counting


def daily_counts(
    day: np.ndarray,
    slot: np.ndarray,
    cell: np.ndarray,
    days: np.ndarray,
    slots: int,
    cells: int,
) -> np.ndarray:
    """(len(days), slots, cells) counts of events; events outside ``days`` or with cell < 0 skip."""
    if days.size == 0:
        return np.zeros((0, slots, cells))
    position = np.minimum(np.searchsorted(days, day), days.size - 1)
    keep = (cell >= 0) & (days[position] == day)
    flat = (position[keep] * slots + slot[keep]) * cells + cell[keep]
    counts = np.bincount(flat, minlength=days.size * slots * cells)
    return counts.reshape(days.size, slots, cells).astype(float)


def bootstrap_weights(rng: np.random.Generator, days: int, draws: int) -> np.ndarray:
    """(draws, days) multiplicities: how often each day is picked in each resample of ``days``."""
    picks = rng.integers(0, days, size=(draws, days))
    weights = np.zeros((draws, days))
    np.add.at(weights, (np.repeat(np.arange(draws), days), picks.reshape(-1)), 1.0)
    return weights


def bootstrap_mean_var(counts: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance over resamples of the per-resample mean of ``counts`` (days first)."""
    days = counts.shape[0]
    estimates = weights @ counts.reshape(days, -1) / days
    mean = estimates.mean(axis=0).reshape(counts.shape[1:])
    var = estimates.var(axis=0).reshape(counts.shape[1:])
    return mean, var


def row_normalise(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C_ij = T_ij / sum_j T_ij over the last two axes; rows with no trip become identity rows."""
    n = T.shape[-1]
    totals = T.sum(axis=-1, keepdims=True)
    empty = totals[..., 0] <= 0
    C = np.divide(T, totals, out=np.zeros_like(T, dtype=float), where=totals > 0)
    eye = np.broadcast_to(np.eye(n), T.shape)
    C = np.where(empty[..., None], eye, C)
    return C, empty


def mobility_matrices(
    trip_counts: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """C_hat per slot from (days, S2, n, n) trip counts: bootstrap-mean T_hat, row-normalised."""
    days = trip_counts.shape[0]
    mean_weights = weights.mean(axis=0)
    T_hat = np.tensordot(mean_weights, trip_counts, axes=(0, 0)) / days
    return row_normalise(T_hat)


def mobility_cv_error(trip_counts: np.ndarray, bootstrap: int, seed: int) -> dict[str, float]:
    """Leave-one-day-out cross-validation error of C_hat.

    For each day e and slot h in which day e has trips: C_hat(h) is learned (bootstrap, as in
    :func:`mobility_matrices`) from the other days, C_e(h) is day e's own row-normalised trip
    counts, and over the rows i where day e has trips out of region i::

        error(e, h) = ||C_hat(h)[rows] - C_e(h)[rows]||_F / ||C_e(h)[rows]||_F

    ``relative_frobenius`` is the mean of error(e, h) over all (e, h). ``total_variation`` is the
    trip-weighted mean over those rows of 0.5 * sum_j |C_hat_ij - C_e,ij| (the share of trips
    whose destination region the estimate gets wrong).
    """
    days = trip_counts.shape[0]
    if days < 2:
        return {"relative_frobenius": float("nan"), "total_variation": float("nan"), "cases": 0}
    rng = np.random.default_rng(seed)
    errors, tv_sum, tv_weight = [], 0.0, 0.0
    for e in range(days):
        rest = np.delete(trip_counts, e, axis=0)
        C_hat, _ = mobility_matrices(rest, bootstrap_weights(rng, days - 1, bootstrap))
        held = trip_counts[e]
        out = held.sum(axis=-1)  # (S2, n) trips out of each region
        C_e, _ = row_normalise(held)
        for h in np.flatnonzero(out.sum(axis=-1) > 0):
            rows = out[h] > 0
            diff = C_hat[h][rows] - C_e[h][rows]
            errors.append(np.linalg.norm(diff) / np.linalg.norm(C_e[h][rows]))
            tv = 0.5 * np.abs(diff).sum(axis=1)
            tv_sum += float((tv * out[h][rows]).sum())
            tv_weight += float(out[h][rows].sum())
    return {
        "relative_frobenius": float(np.mean(errors)) if errors else float("nan"),
        "total_variation": tv_sum / tv_weight if tv_weight else float("nan"),
        "cases": len(errors),
    }


# ----------------------------------------------------------------------------- learning


@dataclass
class LearnInputs:
    """Events and trips placed in regions and local slots (pure arrays, for the estimators)."""

    pickup_day: np.ndarray
    pickup_second: np.ndarray
    pickup_region: np.ndarray
    dropoff_day: np.ndarray
    dropoff_second: np.ndarray
    dropoff_region: np.ndarray
    trip_day: np.ndarray
    trip_second: np.ndarray
    trip_origin: np.ndarray
    trip_destination: np.ndarray


def place(events: pd.DataFrame, trips: pd.DataFrame, partition: Partition) -> LearnInputs:
    """Local day, second of day and region of each pickup, drop-off and trip."""

    def where(lon: pd.Series, lat: pd.Series) -> np.ndarray:
        return partition.region_of(np.column_stack([lon.to_numpy(), lat.to_numpy()]), clip=False)

    def when(unix: pd.Series) -> tuple[np.ndarray, np.ndarray]:
        local = history.local_seconds(unix.to_numpy())
        return local // history.SECONDS_PER_DAY, local % history.SECONDS_PER_DAY

    pickups = events[events["kind"] == "pickup"]
    dropoffs = events[events["kind"] == "dropoff"]
    p_day, p_sec = when(pickups["time"])
    d_day, d_sec = when(dropoffs["time"])
    t_day, t_sec = when(trips["pickup_time"])
    return LearnInputs(
        pickup_day=p_day,
        pickup_second=p_sec,
        pickup_region=where(pickups["lon"], pickups["lat"]),
        dropoff_day=d_day,
        dropoff_second=d_sec,
        dropoff_region=where(dropoffs["lon"], dropoffs["lat"]),
        trip_day=t_day,
        trip_second=t_sec,
        trip_origin=where(trips["pickup_lon"], trips["pickup_lat"]),
        trip_destination=where(trips["dropoff_lon"], trips["dropoff_lat"]),
    )


def trip_counts(inputs: LearnInputs, days: np.ndarray, slot_s: int, n: int) -> np.ndarray:
    """T_d(h2): (days, S2, n, n) trips by pickup slot, origin and destination region."""
    od = np.where(
        (inputs.trip_origin >= 0) & (inputs.trip_destination >= 0),
        inputs.trip_origin * n + inputs.trip_destination,
        -1,
    )
    slots = history.SECONDS_PER_DAY // slot_s
    counts = daily_counts(inputs.trip_day, inputs.trip_second // slot_s, od, days, slots, n * n)
    return counts.reshape(days.size, slots, n, n)


def fit(
    inputs: LearnInputs,
    days: np.ndarray,
    partition: Partition,
    slot_s: int = 3600,
    mobility_slot_s: int = 3600,
    bootstrap: int = 1000,
    seed: int = 0,
    cv: bool = True,
) -> DemandModel:
    """Bootstrap r_hat, V_hat, intervals, pd and C_hat per day type; optionally the CV error."""
    for name, value in (("slot_s", slot_s), ("mobility_slot_s", mobility_slot_s)):
        if value <= 0 or history.SECONDS_PER_DAY % value:
            raise ValueError(f"{name} must divide a day into whole slots (got {value})")
    n = partition.n
    s1 = history.SECONDS_PER_DAY // slot_s
    s2 = history.SECONDS_PER_DAY // mobility_slot_s
    shape1, shape2 = (2, s1, n), (2, s2, n, n)
    out = {name: np.full(shape1, np.nan) for name in ("r_mean", "r_var", "dp_mean", "dp_var")}
    C = np.broadcast_to(np.eye(n), shape2).copy()
    C_no_trips = np.ones((2, s2, n), dtype=bool)
    rng = np.random.default_rng(seed)
    weekend = history.is_weekend_day(days)
    day_lists: dict[str, list[str]] = {}
    info: dict[str, Any] = {"cv_error": {}}
    for t, name in enumerate(DAY_TYPES):
        chosen = days[weekend == bool(t)]
        day_lists[name] = [history.day_label(int(d)) for d in chosen]
        if chosen.size == 0:
            continue
        r_d = daily_counts(
            inputs.pickup_day, inputs.pickup_second // slot_s, inputs.pickup_region, chosen, s1, n
        )
        dp_d = daily_counts(
            inputs.dropoff_day,
            inputs.dropoff_second // slot_s,
            inputs.dropoff_region,
            chosen,
            s1,
            n,
        )
        trips_d = trip_counts(inputs, chosen, mobility_slot_s, n)
        weights = bootstrap_weights(rng, chosen.size, bootstrap)
        out["r_mean"][t], out["r_var"][t] = bootstrap_mean_var(r_d, weights)
        out["dp_mean"][t], out["dp_var"][t] = bootstrap_mean_var(dp_d, weights)
        C[t], C_no_trips[t] = mobility_matrices(trips_d, weights)
        info[f"{name}_pickups_per_day"] = float(r_d.sum() / chosen.size)
        info[f"{name}_trips_per_day"] = float(trips_d.sum() / chosen.size)
        if cv:
            info["cv_error"][name] = mobility_cv_error(trips_d, bootstrap, seed + 1 + t)
    sd = np.sqrt(out["r_var"])
    totals = out["dp_mean"].sum(axis=2, keepdims=True)
    pd_ = np.divide(out["dp_mean"], totals, out=np.zeros(shape1), where=np.nan_to_num(totals) > 0)
    pd_ = np.where(np.isnan(out["dp_mean"]), np.nan, pd_)
    return DemandModel(
        slot_s=int(slot_s),
        mobility_slot_s=int(mobility_slot_s),
        bootstrap=int(bootstrap),
        seed=int(seed),
        partition=partition.to_dict(),
        days=day_lists,
        r_mean=out["r_mean"],
        r_var=out["r_var"],
        r_lo=np.maximum(out["r_mean"] - sd, 0.0),
        r_hi=out["r_mean"] + sd,
        dp_mean=out["dp_mean"],
        dp_var=out["dp_var"],
        pd=pd_,
        C=C,
        C_no_trips=C_no_trips,
        info=info,
    )
