"""The sweep report: Section V-D of the paper (design parameters) from a sweep's results folder.

``python -m rhcsumo report RESULTS_DIR`` reads ``RESULTS_DIR/results.parquet`` (one row per run
and dispatcher, written by the sweep) and the run folders beside it, and writes
``RESULTS_DIR/report.md`` with figures ``RESULTS_DIR/report-*.png``: the objective weight beta
(the paper's Table ``table_beta``), the distance threshold alpha, the number of regions, the
horizon T, the dispatch period t2, robust against nominal RHC and the Pareto front of every
configuration. A section is written only when the sweep varies what it needs; the others are
listed under "Not in this sweep" with the reason.

Replicates: rows that differ only in ``seed`` and/or ``date`` are replicates of one
configuration. Rows of one configuration with the same (seed, date) are one replicate (a
``nearest`` dispatcher repeated in every run of a beta sweep is one simulation, not several) and
are averaged first. Aggregates are the mean, the sample standard deviation (ddof 1) and n over
replicates, of completed rows only. Reductions are paired: ``100 (1 - x_i / ref_i)`` for each
replicate i that both have, then mean, sd and n.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from rhcsumo.errors import ConfigError

RESULTS_FILE = "results.parquet"
REPORT_FILE = "report.md"
REPLICATE = ("seed", "date")
# With the dispatcher label and kind, these identify a configuration.
PARAMS = (
    "beta_per_km",
    "alpha_m",
    "horizon_steps",
    "period_s",
    "n_regions",
    "regions",
    "begin_s",
    "end_s",
)
# What a no-dispatch row shares with the rows it is the reference of.
CONTEXT = ("begin_s", "end_s", "period_s", "regions")
REFERENCE_KIND = "nearest"  # no rebalancing (kind `none` before it was renamed)
HISTORICAL_KIND = "historical"  # what the traces show: the paper's "without dispatch"
REFERENCE_KINDS = (REFERENCE_KIND, HISTORICAL_KIND)
IDENTITY = ("run_id", "dispatcher", "kind", "folder")
REQUIRED = (*IDENTITY, "status", *REPLICATE, *PARAMS, "idle_km", "mismatch_mean", "wait_mean_s")
SUMMARY = ("idle_km", "mismatch_mean", "wait_mean_s", "service_rate")
# The paper's Table table_beta (idle distance in GPS degrees, not km).
PAPER_BETA = {
    "s/d error": [0.645, 1.998, 2.049, 2.664],
    "idle distance [deg]": [3.056, 1.718, 1.096, 4.519],
    "total cost": [0.645, 5.434, 13.009, 47.854],
}
PAPER_BETA_COLUMNS = ["β=0", "β=2", "β=10", "without dispatch"]
DPI = 110


# ----------------------------------------------------------------------------- loading


def _prepare(table: pd.DataFrame, source: str = "results table") -> pd.DataFrame:
    """Numeric columns as floats, missing metrics as NaN, and the derived per-slot columns:
    ``slots = (end_s - begin_s) / period_s`` and ``idle_km_per_slot = idle_km / slots``."""
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise ConfigError(
            f"{source}: lacks column(s) {', '.join(missing)}; rerun the sweep with this version"
        )
    t = table.copy()
    if "kind" in t:  # results of the versions before `none` was renamed `nearest`
        t["kind"] = t["kind"].replace({"none": REFERENCE_KIND})
    for name in (*PARAMS, *SUMMARY, "wall_time_s", "vacant_km", "to_pickup_km"):
        if name != "regions":
            t[name] = pd.to_numeric(t[name], errors="coerce") if name in t else np.nan
    t["slots"] = (t["end_s"] - t["begin_s"]) / t["period_s"]
    t["idle_km_per_slot"] = t["idle_km"] / t["slots"]
    return t


def load_results(folder: str | Path) -> pd.DataFrame:
    """A sweep's ``results.parquet``, prepared; ConfigError if the folder, file or rows are
    missing."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such results folder (pass a sweep's output folder)")
    path = folder / RESULTS_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: no {RESULTS_FILE} in this folder (is it a sweep's output?)")
    try:
        table = pd.read_parquet(path)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: unreadable ({str(exc).splitlines()[0]})") from None
    if table.empty:
        raise ConfigError(f"{path}: the results table has no rows")
    return _prepare(table, str(path))


# ----------------------------------------------------------------------------- numbers


def completed(table: pd.DataFrame) -> pd.DataFrame:
    """The rows whose run completed (the only ones that enter aggregates)."""
    return table[table["status"] == "completed"]


def parameter_columns(table: pd.DataFrame) -> list[str]:
    """:data:`PARAMS` plus the sweep's axis columns (dotted key paths) that are hidden
    parameters: those that vary within one (dispatcher, kind, PARAMS) group, are not a replicate
    axis (fixed by seed and date) and are not a dispatcher's setting (``dispatchers.*``, in
    PARAMS already), e.g. a ``fleet.size`` axis. Without them, different fleets would be pooled
    as replicates."""
    extras = []
    for name in table.columns:
        if "." not in name or name.startswith("dispatchers"):
            continue
        keyed = table.groupby(["dispatcher", "kind", *PARAMS], dropna=False)[name]
        if keyed.nunique(dropna=False).max() <= 1:
            continue
        if table.groupby(list(REPLICATE), dropna=False)[name].nunique(dropna=False).max() <= 1:
            continue
        extras.append(name)
    return [*PARAMS, *extras]


def _stats(rows: pd.DataFrame, metric: str) -> tuple[float, float, int]:
    """Mean, sample sd and n over the replicates (seed, date) of ``rows`` (one configuration)."""
    per_replicate = rows.groupby(list(REPLICATE), dropna=False)[metric].mean().dropna()
    n = len(per_replicate)
    mean = float(per_replicate.mean()) if n else np.nan
    return mean, float(per_replicate.std(ddof=1)) if n > 1 else np.nan, n


def aggregate(rows: pd.DataFrame, by: Iterable[str], metrics: Iterable[str] = SUMMARY):
    """One row per group of ``by`` (NaN-safe) with ``<metric>_mean``, ``_sd`` (ddof 1) and
    ``_n`` over replicates: rows of a group with the same (seed, date) are averaged first."""
    by, metrics = list(by), list(metrics)
    columns = by + [f"{m}_{s}" for m in metrics for s in ("mean", "sd", "n")]
    if rows.empty:
        return pd.DataFrame(columns=columns)
    replicates = rows.groupby([*by, *REPLICATE], dropna=False, sort=False)[metrics].mean()
    grouped = replicates.reset_index().groupby(by, dropna=False, sort=True)[metrics]
    mean, sd, n = grouped.mean(), grouped.std(ddof=1), grouped.count()
    out = pd.DataFrame(index=mean.index)
    for m in metrics:
        out[f"{m}_mean"], out[f"{m}_sd"], out[f"{m}_n"] = mean[m], sd[m], n[m]
    return out.reset_index()[columns]


def paired_reduction(
    rows: pd.DataFrame, reference: pd.DataFrame, metric: str
) -> tuple[float, float, int]:
    """Reduction of ``metric`` in percent against ``reference``, paired by replicate:
    ``100 (1 - x_i / ref_i)`` for each (seed, date) i in both (ref_i != 0); mean, sd, n."""
    keys = list(REPLICATE)
    x = rows.groupby(keys, dropna=False)[metric].mean().rename("x").reset_index()
    ref = reference.groupby(keys, dropna=False)[metric].mean().rename("ref").reset_index()
    both = x.merge(ref, on=keys).dropna(subset=["x", "ref"])
    both = both[both["ref"] != 0]
    reduction = 100 * (1 - both["x"] / both["ref"])
    n = len(reduction)
    mean = float(reduction.mean()) if n else np.nan
    return mean, float(reduction.std(ddof=1)) if n > 1 else np.nan, n


def _varying(frame: pd.DataFrame, columns: Iterable[str]) -> list[str]:
    return [c for c in columns if frame[c].dropna().nunique() > 1]


def _clock(seconds: float) -> str:
    return f"{int(seconds // 3600):02d}:{int(seconds % 3600 // 60):02d}"


LABELS = {
    "beta_per_km": lambda v: f"β={v:g}",
    "alpha_m": lambda v: f"α={v / 1000:g} km",
    "horizon_steps": lambda v: f"T={v:g}",
    "period_s": lambda v: f"t2={v / 60:g} min",
    "n_regions": lambda v: f"n={v:g}",
    "begin_s": lambda v: f"from {_clock(v)}",
    "end_s": lambda v: f"to {_clock(v)}",
}


def _param_label(values: dict) -> str:
    """Short text of parameter values: ``β=2 T=4 t2=10 min``; NaN values are left out, and the
    number of regions when the partition's name is there."""
    return " ".join(
        LABELS.get(name, lambda v, name=name: f"{name}={v}")(value)
        for name, value in values.items()
        if not pd.isna(value) and not (name == "n_regions" and "regions" in values)
    )


def configurations(table: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration (dispatcher, kind, parameters) of the completed rows: the
    :func:`aggregate` of :data:`SUMMARY` and a short ``label`` (the dispatcher label and the
    parameters that vary across configurations)."""
    t = _prepare(table)
    params = parameter_columns(t)
    out = aggregate(completed(t), ["dispatcher", "kind", *params])
    shown = _varying(out, params)
    labels = [
        " ".join(filter(None, [row["dispatcher"], _param_label({c: row[c] for c in shown})]))
        for row in out.to_dict("records")
    ]
    return out.assign(label=labels)


def pareto_front(values: np.ndarray) -> np.ndarray:
    """Which rows of ``values`` (points x objectives, all minimised) are Pareto-optimal: no other
    row is <= in every objective and < in one. Equal rows do not dominate each other (both stay
    on the front). Rows with a NaN are never on the front and dominate nothing."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 2:
        raise ValueError(f"values must be a 2-d array (points x objectives), got shape {v.shape}")
    finite = np.isfinite(v).all(axis=1)
    others = v[finite]
    front = np.zeros(len(v), dtype=bool)
    for i in np.flatnonzero(finite):
        dominated = np.all(others <= v[i], axis=1) & np.any(others < v[i], axis=1)
        front[i] = not dominated.any()
    return front


def _slices(rows: pd.DataFrame, params: list[str], exclude: Iterable[str]):
    """``rows`` split by the parameters that vary among them (except ``exclude``): a list of
    (label, rows); one slice with an empty label when nothing else varies."""
    keys = [c for c in _varying(rows, params) if c not in set(exclude)]
    if not keys:
        return [("", rows)]
    return [
        (_param_label(dict(zip(keys, values, strict=True))), part)
        for values, part in rows.groupby(keys, dropna=False, sort=True)
    ]


def _swept(rows: pd.DataFrame, x: str, params: list[str], exclude: Iterable[str] = ()):
    """The rows of the curves that sweep ``x``: rows of one kind and equal other parameters
    (except ``exclude``) form a curve; kept are the curves with >=2 values of ``x``. A
    one-at-a-time sweep thus leaves out, say, the T=4 run from the curve over alpha."""
    others = [c for c in _varying(rows, params) if c != x and c not in set(exclude)]
    values = rows.groupby(["kind", *others], dropna=False)[x].transform("nunique")
    return rows[values >= 2]


def _reference(
    done: pd.DataFrame, rows: pd.DataFrame, params: list[str], kind: str = REFERENCE_KIND
) -> pd.DataFrame:
    """The completed no-dispatch rows (or those of ``kind``) with the window, t2, regions (and
    hidden parameters) of ``rows``."""
    context = [*CONTEXT, *(p for p in params if p not in PARAMS)]
    reference = done[done["kind"] == kind]
    return reference.merge(rows[context].drop_duplicates(), on=context)


def beta_table(table: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table ``table_beta`` for the completed ``rhc`` rows: one slice per setting of
    the other parameters that has >=2 values of beta, each with its no-dispatch rows. Long
    form: ``slice``, ``column`` ("β=<value>" ascending, then "no dispatch"), ``beta_per_km``,
    ``quantity``, ``mean``, ``sd``, ``n``. Quantities:

    - ``mismatch``: ``mismatch_mean``, the mean over slots of ``sum_j |v_j/N - r_j/R|``;
    - ``idle_km`` and ``idle_km_per_slot = idle_km / ((end_s - begin_s) / period_s)``;
    - ``total_cost = mismatch + beta * idle_km_per_slot`` per replicate, the no-dispatch
      column at the largest beta of the slice (as the paper uses its largest beta, 10);
    - ``mismatch_reduction_pct`` and ``idle_km_reduction_pct`` against no dispatch,
      :func:`paired_reduction` (beta columns only).
    """
    t = _prepare(table)
    params, done = parameter_columns(t), completed(t)
    records = []
    swept = _swept(done[done["kind"] == "rhc"], "beta_per_km", params)
    for label, rows in _slices(swept, params, ["beta_per_km"]):
        betas = sorted(rows["beta_per_km"].dropna().unique())
        reference = _reference(done, rows, params)
        columns = [(f"β={b:g}", b, rows[rows["beta_per_km"] == b]) for b in betas]
        if not reference.empty:
            columns.append(("no dispatch", max(betas), reference))
        traces = _reference(done, rows, params, kind=HISTORICAL_KIND)
        if not traces.empty:
            columns.append(("historical (traces)", max(betas), traces))
        for name, beta, part in columns:
            part = part.assign(total_cost=part["mismatch_mean"] + beta * part["idle_km_per_slot"])
            quantities = {
                "mismatch": _stats(part, "mismatch_mean"),
                "idle_km": _stats(part, "idle_km"),
                "vacant_km": _stats(part, "vacant_km"),
                "to_pickup_km": _stats(part, "to_pickup_km"),
                "wait_mean_s": _stats(part, "wait_mean_s"),
                "idle_km_per_slot": _stats(part, "idle_km_per_slot"),
                "total_cost": _stats(part, "total_cost"),
            }
            if name.startswith("β=") and not reference.empty:
                quantities["mismatch_reduction_pct"] = paired_reduction(
                    part, reference, "mismatch_mean"
                )
                quantities["idle_km_reduction_pct"] = paired_reduction(part, reference, "idle_km")
            for quantity, (mean, sd, n) in quantities.items():
                records.append(
                    {
                        "slice": label,
                        "column": name,
                        "beta_per_km": beta if name != "no dispatch" else np.nan,
                        "quantity": quantity,
                        "mean": mean,
                        "sd": sd,
                        "n": n,
                    }
                )
    columns = ["slice", "column", "beta_per_km", "quantity", "mean", "sd", "n"]
    return pd.DataFrame(records, columns=columns)


def common_window_shares(
    slots: pd.DataFrame, period_s: float, window_s: float, begin_s: float
) -> pd.DataFrame:
    """A run's slots (length ``period_s``) on common windows of ``window_s`` (the largest t2
    of the sweep), so that runs with different t2 compare on one footing.

    A slot starting at ``s`` falls in window ``w = floor((s - begin_s) / window_s)``. Per window
    and region j: ``v_j(w)`` = the mean of the slots' vacant counts, ``r_j(w)`` = the sum of their
    requests; ``N(w) = sum_j v_j(w)``, ``R(w) = sum_j r_j(w)``. Kept are the complete windows (at
    least ``floor(window_s / period_s)`` slots; the run's last one may be cut short) with
    ``N(w) > 0`` and ``R(w) > 0``. One row per (window, region): ``window``, ``region``,
    ``vacant``, ``requests``, ``vacant_share = v_j/N``, ``request_share = r_j/R`` and the
    window's ``mismatch = sum_j |v_j/N - r_j/R|``.
    """
    columns = ["window", "region", "vacant", "requests", "vacant_share", "request_share"]
    if window_s < period_s:
        raise ValueError(f"window_s ({window_s:g}) must be >= period_s ({period_s:g})")
    if slots.empty:
        return pd.DataFrame(columns=[*columns, "mismatch"])
    window = np.floor((slots["start_s"] - begin_s) / window_s + 1e-6).astype(int)
    t = slots.assign(window=window)
    per = t.groupby(["window", "region"]).agg(
        vacant=("vacant", "mean"), requests=("requests", "sum")
    )
    per = per.reset_index()
    sub_slots = t.groupby("window")["start_s"].nunique()
    need = max(1, int(np.floor(window_s / period_s + 1e-6)))
    totals = per.groupby("window")[["vacant", "requests"]].transform("sum")
    keep = per["window"].map(sub_slots).ge(need) & (totals["vacant"] > 0)
    keep &= totals["requests"] > 0
    per = per.assign(
        vacant_share=per["vacant"] / totals["vacant"],
        request_share=per["requests"] / totals["requests"],
    )[keep]
    gap = (per["vacant_share"] - per["request_share"]).abs()
    per = per.assign(mismatch=gap.groupby(per["window"]).transform("sum"))
    return per.reset_index(drop=True)
