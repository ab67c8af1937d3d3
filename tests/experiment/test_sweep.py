"""Sweep expansion: axes, ranges, product and zip, validation before any run, stable run ids."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rhcsumo.errors import ConfigError
from rhcsumo.experiment.sweep_spec import axis_values, combinations, expand, load_sweep, run_id
from tests.conftest import MINIMAL, start_cli, wait_for, write_scenario

pytestmark = pytest.mark.slow  # every test here runs SUMO or a whole scenario

BASE = yaml.safe_load(MINIMAL)


def test_axis_values_lists_and_ranges():
    assert axis_values("a", [0, 2, 10], "s") == [0, 2, 10]
    assert axis_values("a", yaml.safe_load("[2008-05-20, [2008-05-21]]"), "s") == [
        "2008-05-20",
        ["2008-05-21"],
    ]
    assert axis_values("a", {"start": 1, "stop": 4}, "s") == [1, 2, 3]
    assert axis_values("a", {"start": 60, "stop": 3601, "step": 1770}, "s") == [60, 1830, 3600]
    assert axis_values("a", {"start": 0.0, "stop": 1.0, "num": 3}, "s") == [0.0, 0.5, 1.0]
    for bad, message in [
        ([], "at least one value"),
        ({"start": 0}, "a range is"),
        ({"start": 0, "stop": 5, "step": 1, "num": 2}, "a range is"),
        ({"start": 0, "stop": 5, "step": -1}, "never gets"),
        ({"start": 0, "stop": 5, "num": 0}, "num must be"),
        ("1,2", "expected a list"),
    ]:
        with pytest.raises(ConfigError, match=message):
            axis_values("x.y", bad, "s")


def test_product_and_zip():
    axes = {"a": [1, 2], "b": ["x", "y", "z"]}
    product = combinations(axes, "product")
    assert (
        len(product) == 6
        and product[0] == {"a": 1, "b": "x"}
        and product[-1]
        == {
            "a": 2,
            "b": "z",
        }
    )
    assert combinations({"a": [1, 2], "b": [3, 4]}, "zip") == [{"a": 1, "b": 3}, {"a": 2, "b": 4}]
    with pytest.raises(ConfigError, match="one length"):
        combinations(axes, "zip")
    with pytest.raises(ConfigError, match="unknown sweep mode"):
        combinations(axes, "grid")


def test_expand_validates_every_run_and_gives_stable_ids(tmp_path: Path):
    axes = {"simulation.seed": [1, 2], "regions.grid": [[1, 2], [2, 2]]}
    runs = expand(BASE, axes)
    assert [r.params for r in runs][:2] == [
        {"simulation.seed": 1, "regions.grid": [1, 2]},
        {"simulation.seed": 1, "regions.grid": [2, 2]},
    ]
    assert [r.scenario.simulation.seed for r in runs] == [1, 1, 2, 2]
    assert [r.scenario.regions.n for r in runs] == [2, 4, 2, 4]
    assert len({r.run_id for r in runs}) == 4
    assert [r.run_id for r in expand(BASE, axes)] == [r.run_id for r in runs]  # stable
    # the output folder is not part of a run's identity; a parameter is
    moved = expand({**BASE, "output": {"folder": str(tmp_path)}}, axes)
    assert [r.run_id for r in moved] == [r.run_id for r in runs]
    assert run_id(runs[0].scenario) != run_id(runs[1].scenario)


def test_a_bad_axis_value_fails_before_any_run_naming_the_run():
    with pytest.raises(ConfigError, match=r"run simulation.end_s=-5.*end_s: must be greater"):
        expand(BASE, {"simulation.end_s": [600, -5]})
    with pytest.raises(ConfigError, match="same scenario"):
        expand(BASE, {"simulation.seed": [1, 1]})
    with pytest.raises(
        ConfigError, match=r"axes.dispatchers.3.name: dispatchers.3 is not an index"
    ):
        expand(BASE, {"dispatchers.3.name": ["a"]})


def test_load_sweep_reads_a_base_relative_to_the_file(tmp_path: Path):
    write_scenario(tmp_path, MINIMAL, "base.yaml")
    sweep = write_scenario(
        tmp_path,
        "base: base.yaml\nmode: zip\naxes:\n  simulation.seed: [4, 5]\n"
        "  dispatch.period_s: [300, 600]\n",
        "sweep.yaml",
    )
    runs = load_sweep(sweep)
    assert [(r.scenario.simulation.seed, r.scenario.dispatch.period_s) for r in runs] == [
        (4, 300.0),
        (5, 600.0),
    ]
    bad = write_scenario(tmp_path, "base: base.yaml\naxes: {}\nextra: 1\n", "bad.yaml")
    with pytest.raises(ConfigError, match="unknown key"):
        load_sweep(bad)


TINY = MINIMAL.replace("simulation: {end_s: 600, seed: 3}", "simulation: {end_s: 300, seed: 3}")
TWO = TINY.replace("dispatchers: [{kind: nearest}]", "dispatchers: [{kind: nearest}, {kind: rhc}]")


def _sweep_files(tmp_path: Path, base: str, axes: str) -> tuple[Path, Path]:
    write_scenario(tmp_path, base + f"output: {{folder: {tmp_path / 'out'}}}\n", "base.yaml")
    sweep = write_scenario(tmp_path, f"base: base.yaml\naxes:\n{axes}", "sweep.yaml")
    return sweep, tmp_path / "out" / "sweep"


def test_a_sweep_runs_resumes_and_never_deletes(tmp_path: Path):
    import json

    import pandas as pd

    from tests.conftest import run_cli

    sweep, folder = _sweep_files(tmp_path, TWO, "  simulation.seed: [1, 2]\n")
    done = run_cli("sweep", str(sweep), "--no-progress", "-j", "2")
    assert done.returncode == 0, done.stderr
    assert "2 runs: 4 dispatcher run(s) done now, 0 already complete" in done.stdout
    table = pd.read_parquet(folder / "results.parquet")
    assert table["simulation.seed"].tolist() == [1, 1, 2, 2]
    assert table["dispatcher"].tolist() == ["nearest", "rhc", "nearest", "rhc"]
    assert (table["status"] == "completed").all() and (table["requests_total"] > 0).all()
    # the context columns the report groups by
    assert table["kind"].tolist() == ["nearest", "rhc", "nearest", "rhc"]
    assert table["n_regions"].tolist() == [4] * 4 and table["regions"].iloc[0] == "2x2"
    assert table["beta_per_km"].isna().tolist() == [True, False, True, False]
    assert table["folder"].iloc[1] == f"{table['run_id'].iloc[1]}/rhc"
    assert pd.read_csv(folder / "results.csv")["run_id"].tolist() == table["run_id"].tolist()
    ids = table["run_id"].unique().tolist()
    for rid in ids:
        assert (folder / rid / "complete.json").is_file()
        assert (folder / rid / "comparison.md").is_file()
    # a rerun does nothing again
    again = run_cli("sweep", str(sweep), "--no-progress")
    assert "0 dispatcher run(s) done now, 4 already complete" in again.stdout
    cols = ["run_id", "simulation.seed", "dispatcher", "status", "requests_total", "idle_km"]
    assert pd.read_parquet(folder / "results.parquet")[cols].equals(table[cols])
    # a dispatcher run without a completed summary (killed, failed) is moved aside, not
    # deleted, and done again; its finished sibling is not
    sibling = (folder / ids[1] / "nearest" / "summary.json").stat().st_mtime_ns
    (folder / ids[1] / "complete.json").unlink()
    (folder / ids[1] / "rhc" / "summary.json").unlink()
    third = run_cli("sweep", str(sweep), "--no-progress")
    assert "1 dispatcher run(s) done now, 3 already complete" in third.stdout, third.stdout
    aside = list((folder / ids[1]).glob("rhc.incomplete-*"))
    assert len(aside) == 1 and (aside[0] / "steps.parquet").is_file()
    assert (folder / ids[1] / "nearest" / "summary.json").stat().st_mtime_ns == sibling
    marker = json.loads((folder / ids[1] / "complete.json").read_text())
    assert marker["params"] == {"simulation.seed": 2} and set(marker["summaries"]) == {
        "nearest",
        "rhc",
    }
    assert pd.read_parquet(folder / "results.parquet")[cols[:4]].equals(table[cols[:4]])


def test_a_sweep_killed_on_purpose_loses_only_the_runs_in_flight(tmp_path: Path):
    """SIGKILL the sweep while a run is in flight: its run process is interrupted with it (it
    writes what it had, status interrupted), finished runs stay; the rerun does the rest."""
    import json
    import os
    import signal
    import time

    import pandas as pd

    # runs of about 10 s each: the second is still simulating when the first is complete
    longer = MINIMAL.replace("end_s: 600", "end_s: 36000").replace("size: 10", "size: 30")
    sweep, folder = _sweep_files(tmp_path, longer, "  simulation.seed: [1, 2, 3]\n")
    proc = start_cli("sweep", str(sweep), "--no-progress", "-j", "1")
    # the first run complete, the second one simulating
    assert wait_for(folder, "*/complete.json") and wait_for(folder, "*/nearest/tripinfo.xml", 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)  # reaped, its pipes closed
    # the orphaned run process notices and records an interrupted run (on a busy machine the
    # writing can take a while; the loop ends as soon as it is there)
    deadline = time.monotonic() + 240
    summaries: list[dict] = []
    while time.monotonic() < deadline:
        started = len(list(folder.glob("*/nearest/tripinfo.xml")))
        summaries = [json.loads(p.read_text()) for p in folder.glob("*/nearest/summary.json")]
        if len(summaries) == started:
            break
        time.sleep(0.1)
    statuses = sorted(s["status"] for s in summaries)
    assert statuses == ["completed", "interrupted"], statuses
    finished = next(p for p in folder.glob("*/complete.json"))
    finished_mtime = (finished.parent / "nearest" / "summary.json").stat().st_mtime_ns

    from tests.conftest import run_cli

    rerun = run_cli("sweep", str(sweep), "--no-progress")
    assert rerun.returncode == 0, rerun.stderr
    assert "3 runs: 2 dispatcher run(s) done now, 1 already complete" in rerun.stdout
    assert (finished.parent / "nearest" / "summary.json").stat().st_mtime_ns == finished_mtime
    assert len(list(folder.glob("*/nearest.incomplete-*"))) == 1
    table = pd.read_parquet(folder / "results.parquet")
    assert sorted(table["simulation.seed"]) == [1, 2, 3] and (table["status"] == "completed").all()


def test_ctrl_c_stops_a_sweep_gracefully(tmp_path: Path):
    import json
    import signal
    import time

    import pandas as pd

    # a run of about 20 s if not interrupted: long enough for any delay before the signal
    longer = MINIMAL.replace("end_s: 600", "end_s: 86400").replace("size: 10", "size: 30")
    sweep, folder = _sweep_files(tmp_path, longer, "  simulation.seed: [1, 2]\n")
    proc = start_cli("sweep", str(sweep), "--no-progress", "-j", "1")
    assert wait_for(folder, "*/nearest/tripinfo.xml")
    time.sleep(1.0)  # SUMO started: the run is simulating
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert "interrupted; finished runs are kept" in err
    summaries = [json.loads(p.read_text()) for p in folder.glob("*/nearest/summary.json")]
    assert [s["status"] for s in summaries] == ["interrupted"]
    assert not list(folder.glob("*/nearest.incomplete-*"))
    table = pd.read_parquet(folder / "results.parquet")  # what was done, with its status
    assert table[["dispatcher", "status"]].values.tolist() == [["nearest", "interrupted"]]


def test_a_run_process_that_dies_leaves_a_failed_summary(tmp_path: Path):
    from rhcsumo.experiment.executors import run_process

    seen: list[float] = []
    summary = run_process(
        {"name": "broken"}, "nearest", tmp_path / "n.xml", tmp_path / "run", seen.append
    )
    assert summary["status"] == "failed"
    assert summary["reason"].startswith("run process exited with status 1: ")
    assert "ValidationError" in summary["reason"]
    assert (tmp_path / "run" / "summary.json").is_file() and seen == []


def test_a_tiny_dask_sweep_on_loopback_matches_the_local_one(tmp_path: Path):
    import pandas as pd
    from distributed import LocalCluster

    from rhcsumo.experiment.executors import DaskExecutor, LocalExecutor
    from rhcsumo.experiment.sweep import run_sweep
    from rhcsumo.experiment.sweep_spec import load_sweep

    sweep, _ = _sweep_files(tmp_path, TWO, "  simulation.seed: [1, 2]\n")
    runs = load_sweep(sweep)
    local = run_sweep(runs, tmp_path / "local", LocalExecutor(2), show_progress=False)
    with LocalCluster(
        n_workers=1, threads_per_worker=2, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = run_sweep(
            runs, tmp_path / "dask", DaskExecutor(cluster.scheduler_address), show_progress=False
        )
    assert remote.ran == 4
    metrics = ["run_id", "dispatcher", "status", "requests_served", "idle_km", "mismatch_mean"]
    pd.testing.assert_frame_equal(remote.table[metrics], local.table[metrics])
    for row in remote.table.itertuples():
        files = {p.name for p in (tmp_path / "dask" / row.folder).iterdir()}
        assert {"summary.json", "steps.parquet", "slots.parquet", "manifest.json"} <= files
    assert not list((tmp_path / "dask").glob("*/.*"))  # no partial folders left


def test_sweep_cli_checks_its_executor_options(tmp_path: Path):
    from rhcsumo.cli import main
    from rhcsumo.experiment.executors import DaskExecutor

    sweep, _ = _sweep_files(tmp_path, TINY, "  simulation.seed: [1]\n")
    assert main(["sweep", str(sweep), "--executor", "dask"]) == 2
    assert main(["sweep", str(sweep), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        DaskExecutor("tcp://127.0.0.1:9", connect_timeout_s=1).run([], print, print)


def test_set_changes_the_base_for_every_run(tmp_path: Path):
    write_scenario(tmp_path, MINIMAL, "base.yaml")
    sweep = write_scenario(
        tmp_path,
        "base: base.yaml\nset:\n  simulation.end_s: 900\n  dispatchers: [{kind: nearest}, "
        "{kind: rhc, name: r2, beta_per_km: 0.02}]\naxes:\n  simulation.seed: [1, 2]\n",
        "sweep.yaml",
    )
    runs = load_sweep(sweep)
    assert [r.scenario.simulation.end_s for r in runs] == [900.0, 900.0]
    assert [d.kind for d in runs[0].scenario.dispatchers] == ["nearest", "rhc"]
    bad = write_scenario(tmp_path, "base: base.yaml\nset: [1]\naxes: {a: [1]}\n", "bad.yaml")
    with pytest.raises(ConfigError, match="set must be a mapping"):
        load_sweep(bad)
