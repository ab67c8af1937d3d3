"""Intervals over replications (rhcsumo.report.intervals) against hand-computed cases: the mean,
the Student t half-width with n - 1 degrees of freedom, NaN dropped, pairing by date and seed,
and the seedless historical method replicated by date."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from scipy import stats

from rhcsumo.report.intervals import (
    differences,
    half_width_from_sd,
    intervals,
    mean_interval,
    paired_differences,
    t_quantile,
)

NAN = math.nan
# Student t quantiles t_{0.975, df}: closed forms for df 1 (tan(pi (p - 1/2))) and 2
# ((2p - 1) / sqrt(2 p (1 - p))), the printed tables' 3.182446 for df 3
T975 = {
    1: math.tan(math.pi * 0.475),
    2: 0.95 / math.sqrt(2 * 0.975 * 0.025),
    3: 3.182446305284263,
}


def test_the_t_quantiles_are_scipys():
    assert T975[1] == pytest.approx(12.7062047, rel=1e-8)
    assert T975[2] == pytest.approx(4.3026527, rel=1e-8)
    for df, value in T975.items():
        assert t_quantile(df + 1) == pytest.approx(value, rel=1e-12)
        assert stats.t.ppf(0.975, df) == pytest.approx(value, rel=1e-12)
    assert math.isnan(t_quantile(1)) and math.isnan(t_quantile(0))


def test_mean_interval_by_hand():
    # 1, 2, 3: mean 2, sample sd 1, half-width t_{0.975, 2} / sqrt(3)
    mean, half, n = mean_interval([1.0, 2.0, 3.0])
    assert (mean, n) == (2.0, 3)
    assert half == pytest.approx(T975[2] / math.sqrt(3), rel=1e-12)
    # 2, 4, 4, 6: mean 4, sd sqrt(8/3), half-width t_{0.975, 3} sqrt(8/3) / 2
    mean, half, n = mean_interval([2, 4, 4, 6])
    assert (mean, n) == (4.0, 4)
    assert half == pytest.approx(T975[3] * math.sqrt(8 / 3) / 2, rel=1e-12)
    # n = 2: t_{0.975, 1} |x1 - x2| / 2
    assert mean_interval([10.0, 12.0])[1] == pytest.approx(T975[1], rel=1e-12)
    # the same as scipy's interval for a mean
    low, high = stats.t.interval(0.95, 3, loc=4.0, scale=stats.sem([2, 4, 4, 6]))
    assert (high - low) / 2 == pytest.approx(half, rel=1e-12)


def test_one_value_none_and_nan():
    mean, half, n = mean_interval([5.0])
    assert (mean, n) == (5.0, 1) and math.isnan(half)
    mean, half, n = mean_interval([])
    assert n == 0 and math.isnan(mean) and math.isnan(half)
    mean, half, n = mean_interval([NAN, 1.0, None, 3.0])  # NaN and None are dropped, n says so
    assert (mean, n) == (2.0, 2) and half == pytest.approx(T975[1], rel=1e-12)
    assert mean_interval([NAN, NAN])[2] == 0
    assert mean_interval([4.0, 4.0]) == (4.0, 0.0, 2)
    assert half_width_from_sd(2.0, 3) == pytest.approx(T975[2] * 2 / math.sqrt(3))
    assert math.isnan(half_width_from_sd(2.0, 1)) and math.isnan(half_width_from_sd(NAN, 5))


def rows(dispatcher: str, kind: str, values: dict) -> list[dict]:
    return [
        {"date": date, "seed": seed, "dispatcher": dispatcher, "kind": kind, "m": value}
        for (date, seed), value in values.items()
    ]


A, B = "2008-05-20", "2008-05-21"
TABLE = pd.DataFrame(
    rows("historical", "historical", {(A, 7): 1.0, (B, 7): 2.0})
    + rows("nearest", "nearest", {(A, 7): 2.0, (A, 8): 4.0, (B, 7): 3.0, (B, 8): 5.0})
    + rows("rhc", "rhc", {(A, 7): 1.0, (A, 8): NAN, (B, 7): 2.0, (B, 8): 3.0})
    + rows("cruise", "cruise", {(B, 8): 4.0, (B, 7): 1.0})
)


def test_paired_differences_pair_by_date_and_seed():
    out = paired_differences(TABLE, "m", "nearest").set_index("dispatcher")
    assert list(out.index) == ["historical", "rhc", "cruise"]
    # rhc - nearest: (A,7) -1, (B,7) -1, (B,8) -2; (A,8) is NaN and drops out
    mean, half, n = out.loc["rhc", ["mean", "half_width", "n"]]
    assert (mean, n) == (pytest.approx(-4 / 3), 3)
    sd = math.sqrt(((1 / 3) ** 2 * 2 + (2 / 3) ** 2) / 2)
    assert half == pytest.approx(T975[2] * sd / math.sqrt(3))
    # cruise - nearest: (B,7) -2, (B,8) -1, whatever order its rows come in
    mean, half, n = out.loc["cruise", ["mean", "half_width", "n"]]
    assert (mean, half, n) == (-1.5, pytest.approx(T975[1] * 0.5), 2)
    assert paired_differences(TABLE, "m", "absent").empty


def test_historical_is_replicated_by_date():
    spread = intervals(TABLE, ["m"]).set_index("dispatcher")
    assert spread.loc["historical", "n"] == 2  # two dates
    assert spread.loc["nearest", "n"] == 4 and spread.loc["rhc", "n"] == 3
    # a repeated historical row (one per seed, as in a sweep over seeds) is one replicate
    repeated = pd.concat([TABLE, pd.DataFrame(rows("historical", "historical", {(A, 8): 1.0}))])
    assert intervals(repeated, ["m"]).set_index("dispatcher").loc["historical", "n"] == 2
    # nearest - historical by date: nearest's mean per date (3, 4) minus 1 and 2
    out = paired_differences(repeated, "m", "historical").set_index("dispatcher")
    assert out.loc["nearest", ["mean", "half_width", "n"]].tolist() == [2.0, 0.0, 2]
    # rhc by date: A 1 (its NaN seed left out), B 2.5
    assert out.loc["rhc", "mean"] == pytest.approx(((1 - 1) + (2.5 - 2)) / 2)
    back = paired_differences(repeated, "m", "nearest").set_index("dispatcher")
    assert back.loc["historical", ["mean", "n"]].tolist() == [-2.0, 2]


def test_long_tables_and_missing_metrics():
    spread = intervals(TABLE, ["m", "absent"])
    assert spread.columns.tolist() == ["metric", "dispatcher", "mean", "half_width", "n"]
    absent = spread[spread["metric"] == "absent"]
    assert (absent["n"] == 0).all() and absent["mean"].isna().all()
    paired = differences(TABLE, ["m"], "nearest")
    assert paired.columns.tolist() == [
        "metric",
        "dispatcher",
        "baseline",
        "mean",
        "half_width",
        "n",
    ]
    assert set(paired["baseline"]) == {"nearest"} and len(paired) == 3
    assert differences(TABLE, ["m"], "absent").empty
