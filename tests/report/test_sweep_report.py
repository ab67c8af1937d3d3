"""The sweep report: numbers as pure functions over hand-made tables, then the written report."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.cli import main
from rhcsumo.errors import ConfigError
from rhcsumo.report.stats import (
    aggregate,
    beta_table,
    common_window_shares,
    configurations,
    load_results,
    paired_reduction,
    pareto_front,
)
from rhcsumo.report.sweep_report import write_report

NAN = math.nan
RHC = {"beta_per_km": 0.005, "alpha_m": 3000.0, "horizon_steps": 2.0}


def row(kind: str = "rhc", seed: int = 1, run: str | None = None, **values) -> dict:
    """One results row; RHC parameters only for RHC kinds, ``run`` defaults to the seed."""
    run = run or f"run{seed}"
    label = values.pop("dispatcher", kind)
    out = {
        "run_id": run,
        "dispatcher": label,
        "kind": kind,
        "folder": f"{run}/{label}",
        "status": "completed",
        "date": None,
        "seed": seed,
        "begin_s": 0.0,
        "end_s": 3600.0,
        "period_s": 600.0,
        "regions": "2x2",
        "n_regions": 4,
        **(RHC if kind.startswith("rhc") else dict.fromkeys(RHC, NAN)),
        "mismatch_mean": 0.5,
        "idle_km": 30.0,
        "wait_mean_s": 120.0,
        "service_rate": 0.9,
        "wall_time_s": 60.0,
    }
    return {**out, **values}


def beta_sweep() -> pd.DataFrame:
    """Two betas x two seeds; every run also has the same `none` dispatcher (one simulation per
    seed, repeated in both runs of that seed), and one failed run with absurd numbers."""
    rows = []
    none = {1: (1.0, 60.0), 2: (0.8, 48.0)}
    rhc = {
        (0.0, 1): (0.4, 30.0),
        (0.0, 2): (0.6, 36.0),
        (2.0, 1): (0.5, 12.0),
        (2.0, 2): (0.7, 24.0),
    }
    for (beta, seed), (mismatch, idle) in rhc.items():
        run = f"b{beta:g}s{seed}"
        rows.append(row("rhc", seed, run, beta_per_km=beta, mismatch_mean=mismatch, idle_km=idle))
        mismatch, idle = none[seed]
        rows.append(row("nearest", seed, run, mismatch_mean=mismatch, idle_km=idle))
    failed = row("rhc", 3, "b2s3", beta_per_km=2.0, mismatch_mean=9.0, idle_km=900.0)
    rows.append({**failed, "status": "failed"})
    return pd.DataFrame(rows)


def sample_sd(values: list[float]) -> float:
    return float(np.std(values, ddof=1))


def cells(table: pd.DataFrame) -> pd.DataFrame:
    return table.set_index(["column", "quantity"])


def test_beta_table_means_sds_costs_and_paired_reductions():
    table = cells(beta_table(beta_sweep()))
    b0, b2, none = "β=0", "β=2", "no dispatch"
    assert table.loc[(b0, "mismatch"), "mean"] == pytest.approx(0.5)
    assert table.loc[(b0, "mismatch"), "sd"] == pytest.approx(sample_sd([0.4, 0.6]))
    assert table.loc[(b0, "idle_km"), ["mean", "n"]].tolist() == pytest.approx([33.0, 2])
    # 6 slots of 600 s in the hour: 30 and 36 km are 5 and 6 km per slot
    assert table.loc[(b0, "idle_km_per_slot"), "mean"] == pytest.approx(5.5)
    assert table.loc[(b0, "total_cost"), "mean"] == pytest.approx(0.5)  # beta 0: the mismatch
    # beta 2: 0.5 + 2 * 2 and 0.7 + 2 * 4; the failed seed 3 stays out
    assert table.loc[(b2, "total_cost"), ["mean", "n"]].tolist() == pytest.approx([6.6, 2])
    assert table.loc[(b2, "total_cost"), "sd"] == pytest.approx(sample_sd([4.5, 8.7]))
    # no dispatch: 2 replicates (not 4: the repeated none rows are one simulation per seed),
    # its cost at the largest beta: 1.0 + 2 * 10 and 0.8 + 2 * 8
    assert table.loc[(none, "mismatch"), ["mean", "n"]].tolist() == pytest.approx([0.9, 2])
    assert table.loc[(none, "total_cost"), "mean"] == pytest.approx((21.0 + 16.8) / 2)
    assert (none, "mismatch_reduction_pct") not in table.index
    # paired per seed: 1 - 0.4/1.0 = 60 %, 1 - 0.6/0.8 = 25 %
    assert table.loc[(b0, "mismatch_reduction_pct"), "mean"] == pytest.approx(42.5)
    assert table.loc[(b0, "mismatch_reduction_pct"), "sd"] == pytest.approx(sample_sd([60, 25]))
    assert table.loc[(b2, "idle_km_reduction_pct"), "mean"] == pytest.approx(
        (80.0 + 50.0) / 2  # 1 - 12/60, 1 - 24/48
    )
    assert "historical (traces)" not in table.index.get_level_values(0)


def test_beta_table_has_the_traces_column_and_the_split_of_idle_km():
    sweep = beta_sweep()
    sweep["vacant_km"] = np.where(sweep["kind"] == "rhc", 10.0, 0.0)
    traces = [row("historical", seed, f"b0s{seed}", idle_km=km) for seed, km in [(1, 90), (2, 70)]]
    table = cells(beta_table(pd.concat([sweep, pd.DataFrame(traces)], ignore_index=True)))
    history = "historical (traces)"
    assert table.loc[(history, "idle_km"), ["mean", "n"]].tolist() == pytest.approx([80.0, 2])
    # its cost at the largest beta (2): 0.5 + 2 * 90 / 6 and 0.5 + 2 * 70 / 6
    assert table.loc[(history, "total_cost"), "mean"] == pytest.approx(0.5 + 2 * 80 / 6)
    assert table.loc[("β=0", "vacant_km"), "mean"] == pytest.approx(10.0)
    assert table.loc[("no dispatch", "vacant_km"), "mean"] == pytest.approx(0.0)
    assert (history, "mismatch_reduction_pct") not in table.index


def test_aggregate_averages_duplicate_replicates_and_keeps_nan_groups():
    t = pd.DataFrame(
        [
            row("nearest", 1, "a", idle_km=10.0),
            row("nearest", 1, "b", idle_km=20.0),  # the same simulation, another run: one replicate
            row("nearest", 2, "a", idle_km=30.0),
        ]
    )
    out = aggregate(t, ["kind", "beta_per_km"], ["idle_km"]).iloc[0]
    assert math.isnan(out["beta_per_km"])
    assert [out["idle_km_mean"], out["idle_km_n"]] == pytest.approx([22.5, 2])
    assert out["idle_km_sd"] == pytest.approx(np.std([15.0, 30.0], ddof=1))
    # paired by seed: 1 - 5/15 and 1 - 15/30
    mean, sd, n = paired_reduction(t.assign(idle_km=[5.0, 5.0, 15.0]), t, "idle_km")
    assert (mean, sd, n) == (
        pytest.approx(350 / 6),
        pytest.approx(np.std([200 / 3, 50], ddof=1)),
        2,
    )


def test_configurations_label_by_what_varies_and_hidden_axes_split():
    t = beta_sweep()
    labels = sorted(configurations(t)["label"])
    assert labels == ["nearest", "rhc β=0", "rhc β=2"]
    # a fleet-size axis is a parameter, not a replicate; a seed axis is a replicate
    t = pd.DataFrame(
        [
            row("nearest", s, f"f{f}s{s}", **{"fleet.size": f, "simulation.seed": s})
            for f in (10, 20)
            for s in (1, 2)
        ]
    )
    configs = configurations(t)
    assert sorted(configs["label"]) == ["nearest fleet.size=10", "nearest fleet.size=20"]
    assert configs["idle_km_n"].tolist() == [2, 2]


def test_pareto_front_with_ties_duplicates_and_nan():
    values = np.array(
        [
            [1.0, 2.0, 3.0],
            [2.0, 1.0, 3.0],
            [2.0, 2.0, 3.0],  # dominated by both above
            [1.0, 2.0, 3.0],  # a duplicate of the first: neither dominates the other
            [1.0, 2.0, 4.0],  # equal in two, worse in one: dominated
            [NAN, 0.0, 0.0],  # incomparable: never on the front, dominates nothing
            [0.5, 9.0, 9.0],
        ]
    )
    assert pareto_front(values).tolist() == [True, True, False, True, False, False, True]
    assert pareto_front(np.zeros((0, 3))).tolist() == []
    with pytest.raises(ValueError, match="2-d"):
        pareto_front(np.zeros(3))


def slots_table(vacant: list[list[int]], requests: list[list[int]], period_s: float, begin_s=0.0):
    k, n = len(vacant), len(vacant[0])
    return pd.DataFrame(
        {
            "slot": np.repeat(np.arange(k), n),
            "start_s": np.repeat(begin_s + period_s * np.arange(k), n),
            "region": np.tile(np.arange(n), k),
            "vacant": np.ravel(vacant),
            "requests": np.ravel(requests),
        }
    )


def test_common_window_shares_average_vacant_and_sum_requests():
    # slots of 600 s from 07:00; windows of 1200 s: slots 0+1, 2+3 (no requests: dropped), 4 alone
    slots = slots_table(
        [[2, 2], [4, 0], [1, 1], [1, 1], [5, 5]],
        [[1, 3], [2, 2], [0, 0], [0, 0], [1, 1]],
        600.0,
        begin_s=25200.0,
    )
    out = common_window_shares(slots, 600.0, 1200.0, 25200.0)
    assert out["window"].tolist() == [0, 0]  # window 2 has one of its two slots: incomplete
    assert out["vacant"].tolist() == [3.0, 1.0]
    assert out["requests"].tolist() == [3, 5]
    assert out["vacant_share"].tolist() == pytest.approx([0.75, 0.25])
    assert out["request_share"].tolist() == pytest.approx([3 / 8, 5 / 8])
    assert out["mismatch"].tolist() == pytest.approx([0.75, 0.75])
    same = common_window_shares(slots, 600.0, 600.0, 25200.0)  # windows = slots
    assert same["window"].unique().tolist() == [0, 1, 4]
    assert same.loc[same["window"] == 1, "vacant"].tolist() == [4.0, 0.0]
    with pytest.raises(ValueError, match="window_s"):
        common_window_shares(slots, 600.0, 300.0, 25200.0)


# ----------------------------------------------------------------------------- written reports


def write_runs(folder: Path, table: pd.DataFrame) -> None:
    """results.parquet and, per completed row, steps and slots scaled by its idle km."""
    folder.mkdir(parents=True, exist_ok=True)
    table.to_parquet(folder / "results.parquet", index=False)
    for r in table.to_dict("records"):
        run = folder / r["folder"]
        run.mkdir(parents=True, exist_ok=True)
        if r["kind"] == "historical":
            hourly = pd.DataFrame({"hour": [0], "idle_km": [r["idle_km"]]})
            hourly.to_parquet(run / "idle_by_hour.parquet")
            continue
        # idle km accrues evenly over [begin_s, end_s], sampled every 600 s
        time = np.arange(r["begin_s"], r["end_s"] + 1, 600.0)
        share = (time - r["begin_s"]) / (r["end_s"] - r["begin_s"])
        pd.DataFrame({"time_s": time, "idle_km_total": share * r["idle_km"]}).to_parquet(
            run / "steps.parquet"
        )
        k = int((r["end_s"] - r["begin_s"]) // r["period_s"])
        n = int(r["n_regions"])
        vacant = [[1 + (j + i) % 3 for j in range(n)] for i in range(k)]
        requests = [[1 + j % 2 for j in range(n)] for _ in range(k)]
        slots_table(vacant, requests, r["period_s"], r["begin_s"]).to_parquet(run / "slots.parquet")


def test_report_of_a_beta_sweep_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture):
    folder = tmp_path / "beta"
    write_runs(folder, beta_sweep())
    assert main(["report", str(folder)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [
        f"report: {folder / 'report.md'}",
        f"figure: {folder / 'report-beta.png'}",
        f"figure: {folder / 'report-pareto.png'}",
    ]
    for name in ("report-beta.png", "report-pareto.png"):
        assert (folder / name).stat().st_size > 1000
    text = (folder / "report.md").read_text(encoding="utf-8")
    assert "![mismatch and idle km against β](report-beta.png)" in text
    assert "5 runs, 9 dispatcher rows: 8 completed, 1 failed" in text
    assert "failed: `b2s3/rhc` (rhc, run b2s3)" in text
    # cells are mean ± the 95% half-width; for n = 2, t_{0.975, 1} |x_1 - x_2| / 2 with
    # t_{0.975, 1} = 12.706: reductions 60 and 25 %, total costs 0.4 and 0.6
    assert "| s/d error reduction vs no dispatch [%] | 42.5 ± 222.4 (2) |" in text
    assert "| total cost = s/d error + β × idle km per slot | 0.500 ± 1.271 (2) |" in text
    assert "2.049" in text  # the paper's table beside ours
    missing = text.split("## Not in this sweep")[1]
    for title, reason in [
        ("distance threshold α", "needs ≥2 values of alpha_m"),
        ("number of regions", "needs ≥2 values of n_regions"),
        ("horizon T", "needs ≥2 values of horizon_steps"),
        ("Dispatch period t2", "needs ≥2 values of period_s"),
        ("Robust against nominal", "both kind rhc and kind rhc-robust"),
    ]:
        line = next(x for x in missing.splitlines() if title in x)
        assert reason in line
    assert "β (paper Table" not in missing and "Pareto" not in missing
    assert "9.000" not in text and "900.0" not in text  # the failed run is in no aggregate


def test_report_with_every_section(tmp_path: Path):
    rows = []
    for seed in (1, 2):
        base = {"seed": seed, "run": f"base{seed}"}
        rows += [
            row("nearest", **base, idle_km=60.0 + seed),
            row("rhc", **base, idle_km=30.0 + seed, mismatch_mean=0.4),
            row("rhc-robust", **base, idle_km=33.0 + seed, mismatch_mean=0.3),
            row("historical", **base, idle_km=70.0, mismatch_mean=0.9, wait_mean_s=NAN),
        ]
        for key, value in [
            ("beta_per_km", 0.02),
            ("alpha_m", 1000.0),
            ("horizon_steps", 4.0),
        ]:
            rows.append(row("rhc", seed, f"{key}{seed}", **{key: value}, idle_km=20.0 + 2 * seed))
        for key, value in [("period_s", 1200.0), ("n_regions", 9)]:
            run = f"{key}{seed}"
            change = {key: value, "regions": "3x3"} if key == "n_regions" else {key: value}
            rows.append(row("rhc", seed, run, **change, idle_km=25.0))
            rows.append(row("nearest", seed, run, **change, idle_km=61.0))
    folder = tmp_path / "all"
    write_runs(folder, pd.DataFrame(rows).assign(end_s=7200.0))  # two hours
    report = write_report(folder)
    names = {p.name for p in report.figures}
    assert names - {"report-pareto.png"} == {
        f"report-{x}.png"
        for x in ("beta", "alpha", "regions", "horizon", "period", "period-regions", "robust")
    }
    text = report.path.read_text(encoding="utf-8")
    # every section but the replications' comparison, which needs one configuration a dispatcher
    assert text.split("## Not in this sweep")[1].strip().startswith("- Replications: needs")
    assert text.split("## Not in this sweep")[1].strip().count("\n- ") == 0
    # the curve over alpha leaves out the T=4, beta, t2 and regions variants of the sweep
    alpha = text.split("## Mismatch against")[1].split("##")[0]
    assert alpha.count("| rhc |") == 2 and "| rhc | 1 |" in alpha
    # T=4: 22 and 24 km evenly over two hours: 11 and 12 km in each
    hours = text.split("## Idle distance by hour")[1].split("Totals")[0]
    # n = 2: half-width 12.706 |x_1 - x_2| / 2 (30.5 and 31 km, 15.5 and 16, 11 and 12)
    assert "| 01:00 | 30.8 ± 3.2 (2) | 15.8 ± 3.2 (2) | 11.5 ± 6.4 (2) |" in hours
    # idle km reductions 1 - 34/31 and 1 - 35/32: -9.68 and -9.38 %
    assert "| rhc-robust vs rhc | 25.0 ± 0.0 (2) | -9.5 ± 1.9 (2) |" in text
    assert "s/d error on 20-min windows" in text


def test_load_results_errors(tmp_path: Path):
    with pytest.raises(ConfigError, match="no such results folder"):
        load_results(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match=r"no results\.parquet"):
        load_results(tmp_path)
    pd.DataFrame({"run_id": pd.Series(dtype=str)}).to_parquet(tmp_path / "results.parquet")
    with pytest.raises(ConfigError, match="has no rows"):
        load_results(tmp_path)
    pd.DataFrame([{"run_id": "x", "kind": "none"}]).to_parquet(tmp_path / "results.parquet")
    with pytest.raises(ConfigError, match="lacks column"):
        load_results(tmp_path)


def test_cli_report_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture):
    missing = tmp_path / "missing"
    assert main(["report", str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {missing}: no such results folder")
    assert main(["report", str(tmp_path)]) == 2
    assert "no results.parquet" in capsys.readouterr().err
