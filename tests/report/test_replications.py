"""The comparison of replications (rhcsumo.report.replications) and its figures
(rhcsumo.report.replication_figures) on hand-made run folders: the cells, the paired table, the
CSV, the per-run numbers behind each figure, figures skipped for missing columns, and the sweep
report's replications section."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rhcsumo.report.replication_figures import (
    over_replications,
    per_run,
    run_idle_by_hour,
    run_mismatch_since_plan,
    run_shares,
    write_replication_figures,
)
from rhcsumo.report.replications import (
    interval_cell,
    replication_markdown,
    write_replication_comparison,
)
from rhcsumo.report.sweep_report import write_report

T1 = math.tan(math.pi * 0.475)  # t_{0.975, 1}: the half-width of two values is T1 |a - b| / 2
A, B = "2008-05-20", "2008-05-21"


def run_rows() -> pd.DataFrame:
    """Two dates x two seeds of nearest and rhc, historical once per date; rhc's idle km is
    nearest's less 10 km, except on (B, 8), where rhc failed."""
    rows = []
    for date_index, date in enumerate((A, B)):
        for seed in (7, 8):
            rid = f"{date}-{seed}"
            idle = 100.0 + 10 * date_index + 4 * (seed - 7)
            labels = ["historical", "nearest", "rhc"] if seed == 7 else ["nearest", "rhc"]
            for label in labels:
                failed = label == "rhc" and (date, seed) == (B, 8)
                rows.append(
                    {
                        "date": date,
                        "seed": seed,
                        "dispatcher": label,
                        "kind": label,
                        "status": "failed" if failed else "completed",
                        "run_id": rid,
                        "folder": f"{rid}/{label}",
                        "begin_s": 0.0,
                        "end_s": 7200.0,
                        "reason": "SUMO crashed" if failed else None,
                        "idle_km": 999.0 if failed else idle - 10 * (label == "rhc"),
                        "service_rate": 0.9 if label != "historical" else None,
                        "requests_total": 500 + seed,
                        "demand_source": "traces",
                    }
                )
    return pd.DataFrame(rows)


def write_folders(folder: Path, table: pd.DataFrame, new_columns: bool = True) -> None:
    """Per row: steps (idle km at 30 km an hour plus the row's seed offset, and the mismatch
    by time since the plan), slots (two regions, two slots), or historical's tables."""
    for r in table.to_dict("records"):
        run = folder / r["folder"]
        run.mkdir(parents=True)
        slots = pd.DataFrame(
            {
                "slot": [0, 0, 1, 1],
                "start_s": [0.0, 0.0, 3600.0, 3600.0],
                "region": [0, 1, 0, 1],
                "vacant": [1, 1, 0, 0],
                "requests": [1, 3, 0, 0],  # slot 1 has no request: left out of the share
                "plan_supply": [2.0, 2.0, 3.0, 1.0],
                "mean_supply": [1.0, 1.0 + (r["seed"] - 7), 0.0, 0.0],
            }
        )
        if r["kind"] == "historical":
            hourly = pd.DataFrame({"hour": [0, 0, 1], "idle_km": [20.0, 10.0, 40.0]})
            hourly.to_parquet(run / "idle_by_hour.parquet")
            slots.drop(columns="plan_supply").to_parquet(run / "slots.parquet")
            continue
        slots.to_parquet(run / ("slots.parquet" if new_columns else "slots.old.parquet"))
        time = np.arange(0.0, 7201.0, 600.0)
        extra = r["seed"] - 7  # km in the first hour
        steps = pd.DataFrame(
            {
                "time_s": time,
                "idle_km_total": 30.0 * time / 3600 + extra * (time > 0),
                "since_plan_s": time % 1200,  # plans every 20 min: 0, 600, 0, ...
                "mismatch_realised": np.where(time % 1200 == 0, 0.2, 0.5 + 0.1 * extra),
            }
        )
        if not new_columns:
            steps = steps.drop(columns=["since_plan_s", "mismatch_realised"])
        steps.to_parquet(run / "steps.parquet")


def test_cells():
    assert interval_cell(0.8634, 0.0123, 3, "{:.1%}") == "86.3% ± 1.2% (3)"
    assert interval_cell(593.0, 12.25, 3, "{:d}") == "593.0 ± 12.2 (3)"  # counts get decimals
    assert interval_cell(10.0, 1.0, 2, "kmh") == "36.0 ± 3.6 (2)"
    assert interval_cell(5.0, math.nan, 1, "{:.3f}") == "5.000 (1)"
    assert interval_cell(math.nan, math.nan, 0, "{:.3f}") == "-"
    assert interval_cell(2.0, 1.0, 4, "{:.1f}", signed=True) == "+2.0 ± 1.0 (4)"
    assert interval_cell(-0.01, 1.0, 4, "{:.1f}", signed=True) == "0.0 ± 1.0 (4)"


def test_the_tables_of_the_comparison():
    table = run_rows()
    text = replication_markdown(table, "nearest")
    assert "Replications: 4 (dates x seeds)" in text
    intervals, paired = text.split("Paired differences against nearest")
    assert "| metric | historical | nearest | rhc |" in intervals
    # historical 100 and 110 km (by date): half-width T1 * 10 / 2 = 63.5; nearest 100, 104,
    # 110, 114: mean 107, sd sqrt(116 / 3), half-width t_{0.975, 3} sd / 2 = 9.9; rhc 90, 94,
    # 100 (its failed run left out): mean 94.7, sd sqrt(76 / 3), t_{0.975, 2} sd / sqrt(3)
    assert f"{T1 * 5:.1f}" == "63.5"
    assert f"{3.182446305284263 * math.sqrt(116 / 3) / 2:.1f}" == "9.9"
    assert f"{0.95 / math.sqrt(0.04875) * math.sqrt(76 / 3) / math.sqrt(3):.1f}" == "12.5"
    assert "| idle km (empty) | 105.0 ± 63.5 (2) | 107.0 ± 9.9 (4) | 94.7 ± 12.5 (3) |" in text
    assert "| status | 2 completed | 4 completed | 3 completed, 1 failed |" in intervals
    assert "| demand from | 2 traces | 4 traces | 4 traces |" in intervals
    assert "| wait mean [s] | - | - | - |" in intervals  # no row has it: an older version
    assert "- rhc (1 failed): SUMO crashed" in intervals
    assert "| metric | historical − nearest | rhc − nearest |" in paired
    # rhc - nearest is -10 on the three replications both completed: 0 wide, apart from 0;
    # historical - nearest by date: 100 - (100 + 104) / 2 and 110 - (110 + 114) / 2
    assert "| idle km (empty) | -2.0 ± 0.0 (2) * | -10.0 ± 0.0 (3) * |" in paired
    assert "| requests | -0.5 ± 0.0 (2) * | 0.0 ± 0.0 (3) |" in paired
    assert "status" not in paired and "wall time" not in paired and "demand from" not in paired
    # rows no pair measured, and headings left with nothing under them, are left out of the
    # paired table (the intervals keep them)
    assert "| wait mean [s] |" not in paired and "**RHC rounding" not in paired
    assert "**RHC rounding" in intervals and "**repositioning**" not in paired
    alone = replication_markdown(table, None)
    assert "No paired differences: no baseline" in alone


def test_the_traces_own_figures_are_not_paired():
    # the traced cabs' moving speed is the same for every method of a date: a difference of 0
    # by construction, not a result
    table = run_rows().assign(
        plant_trace_occupied_moving_kmh=18.0, plant_sumo_occupied_moving_kmh=20.0
    )
    intervals, paired = replication_markdown(table, "nearest").split("Paired differences")
    assert intervals.count("    traced [km/h]") >= 1
    assert "occupied moving speed, SUMO [km/h]" in paired
    assert "    traced [km/h] | 0.0" not in paired


def test_the_written_comparison_and_its_figures(tmp_path: Path):
    table = run_rows()
    write_folders(tmp_path, table)
    text = write_replication_comparison(tmp_path, table, "nearest")
    assert (tmp_path / "comparison.md").read_text(encoding="utf-8") == text + "\n"
    csv = pd.read_csv(tmp_path / "comparison.csv")
    assert csv.columns.tolist() == [
        "table",
        "metric",
        "dispatcher",
        "baseline",
        "mean",
        "half_width",
        "n",
    ]
    idle = csv[(csv["metric"] == "idle_km")].set_index(["table", "dispatcher"])
    assert idle.loc[("interval", "nearest"), "mean"] == 107.0
    assert idle.loc[("difference", "rhc"), ["mean", "half_width", "n"]].tolist() == [-10, 0, 3]
    assert "wall_time_s" not in set(csv.loc[csv["table"] == "difference", "metric"])
    for name in ("idle_per_hour.png", "supply_demand_ratio.png", "mismatch_since_plan.png"):
        assert (tmp_path / name).stat().st_size > 1000
        assert f"]({name})" in text
    assert "not drawn" not in text


def test_the_numbers_behind_the_figures(tmp_path: Path):
    table = run_rows()
    write_folders(tmp_path, table)
    first = tmp_path / f"{A}-8" / "nearest"
    assert run_idle_by_hour(first).to_dict("list") == {"hour": [0, 1], "value": [31.0, 30.0]}
    assert run_idle_by_hour(tmp_path / f"{A}-7" / "historical").to_dict("list") == {
        "hour": [0, 1],
        "value": [30.0, 40.0],
    }
    hourly = over_replications(per_run(tmp_path, table, run_idle_by_hour), ["dispatcher", "hour"])
    row = hourly.set_index(["dispatcher", "hour"]).loc[("nearest", 0)]
    # first hours 30, 31, 30, 31 km: mean 30.5, sd sqrt(1/3)
    assert row["mean"] == 30.5 and row["n"] == 4
    assert row["half_width"] == pytest.approx(3.182446305284263 * math.sqrt(1 / 3) / 2)
    assert hourly.set_index(["dispatcher", "hour"]).loc[("rhc", 0), "n"] == 3  # one failed

    shares = run_shares(first).set_index(["form", "region"])["value"]
    assert shares[("requests", 0)] == 0.25  # slot 0 only (slot 1 has no request)
    assert shares[("plan", 0)] == pytest.approx((0.5 + 0.75) / 2)
    assert shares[("road", 0)] == pytest.approx(1 / 3)  # 1 of 1 + 2 vacant on the road
    historical = run_shares(tmp_path / f"{A}-7" / "historical")
    assert set(historical["form"]) == {"requests", "road"}  # no plan
    stats = over_replications(
        per_run(tmp_path, table, run_shares), ["dispatcher", "form", "region"]
    )
    road = stats.set_index(["dispatcher", "form", "region"]).loc[("nearest", "road", 0)]
    # seed 7: 1/2, seed 8: 1/3, on both dates
    assert road["mean"] == pytest.approx(5 / 12) and road["n"] == 4

    curve = run_mismatch_since_plan(first).to_dict("list")
    assert curve == {"since_s": [0.0, 600.0], "value": [0.2, pytest.approx(0.6)]}
    since = over_replications(
        per_run(tmp_path, table, run_mismatch_since_plan), ["dispatcher", "since_s"]
    )
    late = since.set_index(["dispatcher", "since_s"]).loc[("nearest", 600.0)]
    assert late["mean"] == pytest.approx(0.55) and late["n"] == 4
    assert "historical" not in set(since["dispatcher"])  # no steps table


def test_figures_without_their_columns_are_skipped_and_named(tmp_path: Path):
    table = run_rows()
    table = table[table["dispatcher"] != "historical"]
    write_folders(tmp_path, table, new_columns=False)
    written, notes = write_replication_figures(tmp_path, table)
    assert [p.name for p in written] == ["idle_per_hour.png"]
    assert len(notes) == 2
    assert notes[0].startswith("supply_demand_ratio.png not drawn: no completed run has slots")
    assert notes[1].startswith("mismatch_since_plan.png not drawn: no completed run has steps")
    text = write_replication_comparison(tmp_path, table, "nearest")
    assert "- mismatch_since_plan.png not drawn" in text


def test_the_sweep_report_of_dates_and_seeds(tmp_path: Path):
    table = run_rows().assign(
        period_s=600.0,
        regions="4x4",
        n_regions=16,
        beta_per_km=math.nan,
        alpha_m=math.nan,
        horizon_steps=math.nan,
        mismatch_mean=0.5,
        wait_mean_s=100.0,
    )
    write_folders(tmp_path, table)
    table.to_parquet(tmp_path / "results.parquet", index=False)
    report = write_report(tmp_path)
    assert report.replications is not None
    text = report.path.read_text(encoding="utf-8")
    section = text.split("## Replications")[1]
    assert "Paired differences against nearest" in section
    assert "| idle km (empty) | -2.0 ± 0.0 (2) * | -10.0 ± 0.0 (3) * |" in section
    names = {p.name for p in report.figures}
    assert "report-replications-idle_per_hour.png" in names
    assert "Replications:" not in text.split("## Not in this sweep")[-1]


def test_a_dispatcher_skipped_in_every_replication_has_empty_cells(tmp_path: Path):
    # without the traces historical is skipped on every date: its column says so, no crash
    table = run_rows()
    skipped = table["kind"] == "historical"
    table.loc[skipped, "status"] = "skipped"
    table.loc[skipped, "reason"] = "needs the traces"
    for column in ("idle_km", "requests_total"):
        table.loc[skipped, column] = math.nan
    text = replication_markdown(table, "nearest")
    assert "| status | 2 skipped | 4 completed | 3 completed, 1 failed |" in text
    assert "| idle km (empty) | - | 107.0 ± 9.9 (4) | 94.7 ± 12.5 (3) |" in text
    assert "- historical (2 skipped): needs the traces" in text
    write_folders(tmp_path, table)
    write_replication_comparison(tmp_path, table, "nearest")
    assert (tmp_path / "comparison.md").is_file()
