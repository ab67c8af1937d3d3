"""The report's aggregates (rhcsumo.report.stats) against hand-made results tables: replicates
by (seed, date), duplicates averaged first, sample sd, pairing by replicate, slices of the
beta table and the references they use."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from rhcsumo.errors import ConfigError
from rhcsumo.report.stats import (
    REQUIRED,
    aggregate,
    beta_table,
    configurations,
    paired_reduction,
    pareto_front,
)

NAN = math.nan
A, B = "2008-05-20", "2008-05-21"


def row(kind: str, seed: int, date: str | None = A, **values) -> dict:
    """One results row with every REQUIRED column; RHC parameters only for kind rhc."""
    rhc = kind == "rhc"
    run = values.pop("run", f"{kind}-{seed}-{date}-{values.get('beta_per_km', '')}")
    out = {
        "run_id": run,
        "dispatcher": values.pop("dispatcher", kind),
        "kind": kind,
        "folder": f"{run}/{kind}",
        "status": "completed",
        "seed": seed,
        "date": date,
        "beta_per_km": 0.0 if rhc else NAN,
        "alpha_m": 3000.0 if rhc else NAN,
        "horizon_steps": 2.0 if rhc else NAN,
        "period_s": 600.0,
        "n_regions": 4,
        "regions": "2x2",
        "begin_s": 0.0,
        "end_s": 3600.0,
        "idle_km": 30.0,
        "mismatch_mean": 0.5,
        "wait_mean_s": 120.0,
        "service_rate": 0.9,
    }
    return {**out, **values}


def sd(*values: float) -> float:
    """Sample standard deviation, by hand."""
    mean = sum(values) / len(values)
    return math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def replicate_table() -> pd.DataFrame:
    """rhc: (1, A) twice (one simulation in two runs: a replicate of 12 km and 120 s), (1, B)
    and (2, A), whose wait is missing; none: (1, A) and (2, A)."""
    return pd.DataFrame(
        [
            row("rhc", 1, A, run="r1", idle_km=10.0, wait_mean_s=100.0),
            row("rhc", 1, A, run="r2", idle_km=14.0, wait_mean_s=140.0),
            row("rhc", 1, B, idle_km=20.0, wait_mean_s=200.0),
            row("rhc", 2, A, idle_km=31.0, wait_mean_s=NAN),
            row("nearest", 1, A, idle_km=40.0, wait_mean_s=300.0),
            row("nearest", 2, A, idle_km=50.0, wait_mean_s=300.0),
        ]
    )


def test_the_table_fixture_has_every_required_column():
    assert set(REQUIRED) <= set(replicate_table().columns)


def test_aggregate_by_hand():
    out = aggregate(replicate_table(), ["kind"], ["idle_km", "wait_mean_s"]).set_index("kind")
    assert list(out.index) == ["nearest", "rhc"]  # sorted groups
    # rhc replicates: 12 (the two (1, A) rows), 20 (1, B: another date), 31
    assert out.loc["rhc", "idle_km_mean"] == pytest.approx(21.0)
    assert out.loc["rhc", "idle_km_sd"] == pytest.approx(sd(12.0, 20.0, 31.0))
    assert out.loc["rhc", "idle_km_sd"] == pytest.approx(math.sqrt(91.0))
    assert out.loc["rhc", "idle_km_n"] == 3
    # the wait of (2, A) is missing: two replicates, 120 and 200
    assert out.loc["rhc", "wait_mean_s_mean"] == pytest.approx(160.0)
    assert out.loc["rhc", "wait_mean_s_sd"] == pytest.approx(sd(120.0, 200.0))
    assert out.loc["rhc", "wait_mean_s_n"] == 2
    assert out.loc["nearest", "idle_km_mean"] == pytest.approx(45.0)
    assert out.loc["nearest", "idle_km_sd"] == pytest.approx(math.sqrt(50.0))
    assert out.loc["nearest", "wait_mean_s_sd"] == pytest.approx(0.0)


def test_aggregate_of_one_replicate_has_no_sd_and_of_nothing_no_rows():
    one = aggregate(replicate_table().iloc[[0, 1]], ["kind"], ["idle_km"]).iloc[0]
    assert one["idle_km_mean"] == pytest.approx(12.0)
    assert one["idle_km_n"] == 1 and math.isnan(one["idle_km_sd"])
    empty = aggregate(replicate_table().iloc[0:0], ["kind"], ["idle_km"])
    assert empty.empty and list(empty.columns) == [
        "kind",
        "idle_km_mean",
        "idle_km_sd",
        "idle_km_n",
    ]


def test_configurations_leave_out_failed_rows_and_pool_dates_as_replicates():
    t = replicate_table()
    failed = row("rhc", 3, A, idle_km=900.0, status="failed")
    configs = configurations(pd.concat([t, pd.DataFrame([failed])], ignore_index=True))
    configs = configs.set_index("label")
    assert sorted(configs.index) == ["nearest", "rhc"]  # nothing varies but the dispatcher
    assert configs.loc["rhc", "idle_km_mean"] == pytest.approx(21.0)
    assert configs.loc["rhc", "idle_km_n"] == 3
    assert configs.loc["rhc", "service_rate_mean"] == pytest.approx(0.9)
    assert configs.loc["nearest", "idle_km_n"] == 2


def test_configurations_split_by_a_parameter_not_by_a_replicate():
    t = pd.DataFrame(
        [
            row("rhc", seed, date, beta_per_km=beta, idle_km=km)
            for beta, seed, date, km in [
                (0.0, 1, A, 30.0),
                (0.0, 2, A, 36.0),
                (0.0, 1, B, 33.0),
                (2.0, 1, A, 12.0),
                (2.0, 2, A, 24.0),
            ]
        ]
    )
    configs = configurations(t).set_index("label")
    assert sorted(configs.index) == ["rhc β=0", "rhc β=2"]
    assert configs.loc["rhc β=0", ["idle_km_mean", "idle_km_n"]].tolist() == pytest.approx(
        [33.0, 3]
    )
    assert configs.loc["rhc β=0", "idle_km_sd"] == pytest.approx(3.0)
    assert configs.loc["rhc β=2", "idle_km_sd"] == pytest.approx(sd(12.0, 24.0))


def test_missing_columns_are_named():
    with pytest.raises(ConfigError, match="lacks column\\(s\\) wait_mean_s"):
        configurations(replicate_table().drop(columns=["wait_mean_s"]))


# ----------------------------------------------------------------------------- paired reduction


def test_paired_reduction_pairs_by_seed_and_date_only():
    t = replicate_table()
    rows = pd.concat(
        [
            t[t["kind"] == "rhc"],
            pd.DataFrame(
                [
                    row("rhc", 3, A, idle_km=5.0),  # no reference of (3, A): left out
                    row("rhc", 5, A, idle_km=3.0),  # a reference of 0 km: left out
                ]
            ),
        ]
    )
    reference = pd.DataFrame(
        [
            row("nearest", 1, A, idle_km=40.0),
            row("nearest", 1, B, idle_km=25.0),
            row("nearest", 2, A, idle_km=62.0),
            row("nearest", 4, A, idle_km=99.0),  # no rhc row of (4, A)
            row("nearest", 5, A, idle_km=0.0),
        ]
    )
    mean, spread, n = paired_reduction(rows, reference, "idle_km")
    # (1, A): 1 - 12/40 = 70 %; (1, B): 1 - 20/25 = 20 %; (2, A): 1 - 31/62 = 50 %
    assert n == 3
    assert mean == pytest.approx((70.0 + 20.0 + 50.0) / 3)
    assert spread == pytest.approx(sd(70.0, 20.0, 50.0))


def test_paired_reduction_skips_a_missing_metric_and_needs_two_pairs_for_an_sd():
    t = replicate_table()
    rhc, none = t[t["kind"] == "rhc"], t[t["kind"] == "nearest"]
    # waits: rhc (1, A) 120 s, (2, A) missing; none 300 s each: only (1, A) pairs
    mean, spread, n = paired_reduction(rhc, none, "wait_mean_s")
    assert (n, mean) == (1, pytest.approx(60.0)) and math.isnan(spread)
    mean, spread, n = paired_reduction(rhc.iloc[0:0], none, "wait_mean_s")
    assert n == 0 and math.isnan(mean) and math.isnan(spread)


def test_paired_reduction_without_dates_pairs_by_seed():
    rows = pd.DataFrame([row("rhc", s, None, idle_km=km) for s, km in [(1, 5.0), (2, 15.0)]])
    ref = pd.DataFrame([row("nearest", s, None, idle_km=km) for s, km in [(2, 30.0), (1, 10.0)]])
    mean, spread, n = paired_reduction(rows, ref, "idle_km")
    assert (n, mean, spread) == (2, pytest.approx(50.0), pytest.approx(0.0))


# ----------------------------------------------------------------------------- beta table


def beta_slices() -> pd.DataFrame:
    """Two horizons x two betas x two seeds of rhc, a T = 8 run at one beta only, the none
    reference, and a none run with another t2 (another context: no reference of these)."""
    rows = []
    rhc = {
        (2.0, 0.0): [(0.4, 30.0), (0.6, 36.0)],
        (2.0, 2.0): [(0.5, 12.0), (0.7, 24.0)],
        (4.0, 0.0): [(0.3, 18.0), (0.5, 30.0)],
        (4.0, 2.0): [(0.45, 6.0), (0.65, 12.0)],
    }
    for (horizon, beta), cells in rhc.items():
        for seed, (mismatch, idle) in enumerate(cells, start=1):
            rows.append(
                row(
                    "rhc",
                    seed,
                    horizon_steps=horizon,
                    beta_per_km=beta,
                    mismatch_mean=mismatch,
                    idle_km=idle,
                )
            )
    rows.append(row("rhc", 1, horizon_steps=8.0, beta_per_km=0.0, mismatch_mean=0.1))
    rows += [
        row("nearest", 1, mismatch_mean=1.0, idle_km=60.0),
        row("nearest", 2, mismatch_mean=0.8, idle_km=48.0),
        row("nearest", 1, period_s=300.0, mismatch_mean=9.0, idle_km=999.0),
    ]
    return pd.DataFrame(rows)


def test_beta_table_slices_by_horizon_with_their_reference():
    table = beta_table(beta_slices()).set_index(["slice", "column", "quantity"])
    assert sorted(set(table.index.get_level_values("slice"))) == ["T=2", "T=4"]  # not T=8
    assert set(table.index.get_level_values("column")) == {"β=0", "β=2", "no dispatch"}
    cell = table.loc[("T=4", "β=0", "mismatch")]
    assert [cell["mean"], cell["sd"], cell["n"]] == pytest.approx([0.4, sd(0.3, 0.5), 2])
    # six slots of 600 s: 18 and 30 km are 3 and 5 km per slot
    assert table.loc[("T=4", "β=0", "idle_km_per_slot"), "mean"] == pytest.approx(4.0)
    # beta 2: 0.45 + 2 * 1 and 0.65 + 2 * 2 per replicate
    cost = table.loc[("T=4", "β=2", "total_cost")]
    assert [cost["mean"], cost["sd"]] == pytest.approx([3.55, sd(2.45, 4.65)])
    assert table.loc[("T=4", "β=2", "total_cost"), "beta_per_km"] == 2.0
    # the reference: the two none rows of t2 = 600 s, costed at the slice's largest beta
    ref = table.loc[("T=4", "no dispatch", "mismatch")]
    assert [ref["mean"], ref["n"]] == pytest.approx([0.9, 2])
    assert math.isnan(ref["beta_per_km"])
    ref_cost = table.loc[("T=4", "no dispatch", "total_cost"), "mean"]
    assert ref_cost == pytest.approx((1.0 + 2 * 10 + 0.8 + 2 * 8) / 2)
    # paired: T=4 beta 0 mismatch 1 - 0.3/1.0 and 1 - 0.5/0.8; beta 2 idle 1 - 6/60, 1 - 12/48
    red = table.loc[("T=4", "β=0", "mismatch_reduction_pct")]
    assert [red["mean"], red["sd"], red["n"]] == pytest.approx([53.75, sd(70.0, 37.5), 2])
    assert table.loc[("T=4", "β=2", "idle_km_reduction_pct"), "mean"] == pytest.approx(82.5)
    assert table.loc[("T=2", "β=2", "idle_km_reduction_pct"), "mean"] == pytest.approx(65.0)
    # the reference column has no reduction against itself
    assert ("T=4", "no dispatch", "mismatch_reduction_pct") not in table.index


def test_beta_table_without_a_swept_beta_is_empty():
    t = beta_slices()
    one_beta = t[(t["kind"] != "rhc") | (t["beta_per_km"] == 0.0)]
    table = beta_table(one_beta)
    assert table.empty
    assert list(table.columns) == ["slice", "column", "beta_per_km", "quantity", "mean", "sd", "n"]


# ----------------------------------------------------------------------------- Pareto front


def test_pareto_front_in_two_objectives_by_hand():
    values = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [2.0, 3.0], [3.0, 3.0], [1.0, 3.0]])
    # (2, 3) and (3, 3) are dominated by (2, 2); the two (1, 3) do not dominate each other
    assert pareto_front(values).tolist() == [True, True, True, False, False, True]
    assert pareto_front(np.array([[np.inf, 0.0], [5.0, 5.0]])).tolist() == [False, True]
