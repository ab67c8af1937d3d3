"""Replications, compared: means with 95% confidence intervals and paired differences.

A replication is one (date, seed) of a scenario; every dispatcher runs on the same ones, so two
dispatchers are compared on the differences of their replications (paired), not on two separate
means. Everything here is a pure function of a table with one row per (date, seed, dispatcher)
(``replications.parquet``, or a sweep's ``results.parquet``).

- :func:`mean_interval` of values x_1..x_n (NaN dropped first): the mean x̄, the half-width
  ``t_{0.975, n-1} s / sqrt(n)`` of its 95% confidence interval (Student t with n - 1 degrees of
  freedom, s the sample sd with ddof 1) and n. n = 1 gives a NaN half-width, n = 0 a NaN mean.
- :func:`paired_differences` of a metric: per dispatcher, ``d_i = x_i - b_i`` for each
  replication i that it and the baseline both have (neither NaN), then :func:`mean_interval`.
- The ``historical`` method replays the traces and does not depend on the seed: its replicate is
  the date. Its rows of one date are averaged first, and it is paired with another method's mean
  over that date's seeds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pandas as pd
from scipy import stats

LEVEL = 0.95
REPLICATE = ("date", "seed")
SEEDLESS_KINDS = ("historical",)  # replicated by date only: the seed changes nothing


def t_quantile(n: int, level: float = LEVEL) -> float:
    """The two-sided Student t quantile ``t_{(1 + level) / 2, n - 1}``; NaN for n < 2."""
    if n < 2:
        return math.nan
    return float(stats.t.ppf((1 + level) / 2, n - 1))


def half_width_from_sd(sd: float, n: float, level: float = LEVEL) -> float:
    """The half-width ``t_{(1 + level) / 2, n - 1} sd / sqrt(n)`` of the interval of a mean of n
    values with sample sd ``sd``; NaN for n < 2 or a NaN sd."""
    if pd.isna(n) or n < 2 or pd.isna(sd):
        return math.nan
    return t_quantile(int(n), level) * float(sd) / math.sqrt(n)


def mean_interval(values: Iterable[float], level: float = LEVEL) -> tuple[float, float, int]:
    """(mean, half-width of its 95% interval, n) of ``values`` without their NaNs."""
    x = pd.to_numeric(pd.Series(list(values), dtype=object), errors="coerce").to_numpy(float)
    x = x[~np.isnan(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, 0
    mean = float(x.mean())
    if n == 1:
        return mean, math.nan, 1
    return mean, half_width_from_sd(float(x.std(ddof=1)), n, level), n


def _numeric(table: pd.DataFrame, metric: str) -> pd.Series:
    if metric not in table:
        return pd.Series(np.nan, index=table.index)
    return pd.to_numeric(table[metric], errors="coerce")


def _seedless(table: pd.DataFrame) -> pd.Series:
    kinds = table["kind"] if "kind" in table else pd.Series("", index=table.index)
    return kinds.isin(SEEDLESS_KINDS)


def replicate_values(table: pd.DataFrame, metric: str, dispatcher: str) -> pd.Series:
    """A dispatcher's values of ``metric``, one per replicate: indexed by (date, seed), or by
    date (seed NaN) for a seedless kind, whose rows of one date are averaged."""
    rows = table[table["dispatcher"] == dispatcher]
    values = rows.assign(value=_numeric(rows, metric))
    keys = _keys(values)
    if _seedless(rows).any():
        values = values.assign(seed=np.nan)
    return values.groupby(keys, dropna=False, sort=True)["value"].mean()


def _keys(table: pd.DataFrame) -> list[str]:
    return [k for k in REPLICATE if k in table]


def paired_differences(
    table: pd.DataFrame, metric: str, baseline: str, level: float = LEVEL
) -> pd.DataFrame:
    """Per dispatcher other than ``baseline`` (in the table's order): the mean of
    ``x_i - baseline_i`` over the replicates both have with a value, its half-width and n.
    Columns ``dispatcher``, ``mean``, ``half_width``, ``n``; empty without the baseline."""
    columns = ["dispatcher", "mean", "half_width", "n"]
    labels = list(dict.fromkeys(table["dispatcher"]))
    if baseline not in labels:
        return pd.DataFrame(columns=columns)
    base_rows = table[table["dispatcher"] == baseline]
    base_seedless = bool(_seedless(base_rows).any())
    records = []
    for label in labels:
        if label == baseline:
            continue
        rows = table[table["dispatcher"] == label]
        x, b = replicate_values(table, metric, label), replicate_values(table, metric, baseline)
        if base_seedless or _seedless(rows).any():
            x, b = _by_date(x), _by_date(b)  # one of them has only a value per date
        both = pd.concat([x.rename("x"), b.rename("b")], axis=1, join="inner").dropna()
        mean, half, n = mean_interval(both["x"] - both["b"], level)
        records.append({"dispatcher": label, "mean": mean, "half_width": half, "n": n})
    return pd.DataFrame(records, columns=columns)


def _by_date(values: pd.Series) -> pd.Series:
    """Per-replicate values averaged over the seeds of each date (NaN values left out)."""
    if "date" not in (values.index.names or []):
        return values
    return values.groupby(level="date", dropna=False).mean()


def intervals(table: pd.DataFrame, metrics: Iterable[str], level: float = LEVEL) -> pd.DataFrame:
    """Long form ``metric``, ``dispatcher``, ``mean``, ``half_width``, ``n``: the
    :func:`mean_interval` over each dispatcher's replicates (:func:`replicate_values`)."""
    labels = list(dict.fromkeys(table["dispatcher"]))
    records = []
    for metric in metrics:
        for label in labels:
            mean, half, n = mean_interval(replicate_values(table, metric, label), level)
            records.append(
                {"metric": metric, "dispatcher": label, "mean": mean, "half_width": half, "n": n}
            )
    return pd.DataFrame(records, columns=["metric", "dispatcher", "mean", "half_width", "n"])


def differences(
    table: pd.DataFrame, metrics: Iterable[str], baseline: str, level: float = LEVEL
) -> pd.DataFrame:
    """Long form ``metric``, ``dispatcher``, ``baseline``, ``mean``, ``half_width``, ``n``: the
    :func:`paired_differences` of every metric."""
    frames = [
        paired_differences(table, metric, baseline, level).assign(metric=metric, baseline=baseline)
        for metric in metrics
    ]
    columns = ["metric", "dispatcher", "baseline", "mean", "half_width", "n"]
    frames = [f for f in frames if not f.empty]
    if not frames:
        return pd.DataFrame(columns=columns)
    return pd.concat(frames, ignore_index=True)[columns]
