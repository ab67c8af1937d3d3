"""Replications of ``run``: the section's checks, the expansion into runs (pure), the command
line's one-line errors, and one short run of the grid with two seeds."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from rhcsumo.cli import main
from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.loading import load_scenario
from rhcsumo.errors import ConfigError
from rhcsumo.experiment import replications as replications_module
from rhcsumo.experiment.batch import BatchInterrupted
from rhcsumo.experiment.replications import (
    replication_runs,
    run_replications,
    single_replication,
)
from tests.conftest import MINIMAL, ROOT, SMOKE, run_cli, write_scenario
from tests.experiment.test_sweep_resume import FakeExecutor

SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
# Trace demand on sf-north (validation only: nothing here reads the traces).
TRACE = f"""
name: tr
simulation: {{begin_s: 61200, end_s: 61800, seed: 7}}
network: {{path: {SF_NET}}}
regions: {{grid: [4, 4]}}
fleet: {{size: 10}}
demand: {{kind: trace, date: 2008-05-20}}
dispatchers: [{{kind: historical}}, {{kind: rhc}}, {{kind: nearest}}]
output: {{folder: out}}
"""
POISSON = MINIMAL  # Poisson demand on the grid, one nearest dispatcher


def load(tmp_path: Path, text: str, *overrides: str):
    return load_scenario(write_scenario(tmp_path, text), list(overrides))


def test_the_section_checks(tmp_path: Path):
    s = load(tmp_path, TRACE, "replications={dates: [2008-05-21, 2008-05-22], seeds: 2}")
    assert s.replications.count == 4 and s.baseline == "nearest"  # nearest, though listed last
    assert load(tmp_path, TRACE, "dispatchers=[{kind: historical}, {kind: rhc}]").baseline == "rhc"
    for overrides, message in [
        (["replications.dates=[2008-05-21, 2008-05-21]"], "lists 2008-05-21 more than once"),
        (["replications.dates=[2008-02-30]"], "replications.dates[0]: must be a date"),
        (["replications.dates=[]"], "replications.dates"),
        (["replications.seeds=0"], "replications.seeds: must be >= 1"),
        (
            ["replications.baseline=rhcc"],
            "unknown dispatcher 'rhcc'; choose one of: historical, rhc, nearest",
        ),
        (["replications.colour=red"], "replications.colour: unknown key"),
        (["simulation.seed=2147483647", "replications.seeds=2"], "past the largest seed"),
    ]:
        with pytest.raises(ConfigError, match=re.escape(message)):
            load(tmp_path, TRACE, *overrides)
    with pytest.raises(ConfigError, match=r"need demand\.kind trace, model or records"):
        load(tmp_path, POISSON, "replications.dates=[2008-05-20, 2008-05-21]")
    # a scenario without the section dumps as before (run ids and caches do not change)
    assert "replications" not in load(tmp_path, TRACE).resolved()


def test_one_replication_is_the_scenario_itself(tmp_path: Path):
    plain = load(tmp_path, TRACE)
    assert single_replication(plain) is plain
    one = single_replication(load(tmp_path, TRACE, "replications={seeds: 1}"))
    assert one.resolved() == plain.resolved()
    moved = single_replication(load(tmp_path, TRACE, "replications.dates=[2008-05-22]"))
    assert moved.demand.date == "2008-05-22" and moved.replications is None
    assert single_replication(load(tmp_path, TRACE, "replications.seeds=2")) is None


def test_the_runs_are_dates_times_seeds_and_historical_once_a_date(tmp_path: Path):
    section = "replications={dates: [2008-05-22, 2008-05-21], seeds: 3}"
    runs = replication_runs(load(tmp_path, TRACE, section))
    got = [
        (r.scenario.demand.date, r.scenario.simulation.seed, len(r.scenario.dispatchers))
        for r in runs
    ]
    assert got == [
        ("2008-05-21", 7, 3),
        ("2008-05-21", 8, 2),
        ("2008-05-21", 9, 2),
        ("2008-05-22", 7, 3),
        ("2008-05-22", 8, 2),
        ("2008-05-22", 9, 2),
    ]
    assert [dispatcher_label(d) for d in runs[1].scenario.dispatchers] == ["rhc", "nearest"]
    assert all(r.scenario.replications is None for r in runs)
    assert runs[0].params == {"demand.date": "2008-05-21", "simulation.seed": 7}
    assert len({r.run_id for r in runs}) == 6
    again = replication_runs(load(tmp_path, TRACE, section))
    assert [r.run_id for r in again] == [r.run_id for r in runs]  # stable
    seeds = replication_runs(load(tmp_path, POISSON, "replications.seeds=2"))
    assert [(r.params, r.scenario.simulation.seed) for r in seeds] == [
        ({"simulation.seed": 3}, 3),
        ({"simulation.seed": 4}, 4),
    ]


def test_replications_run_as_a_sweep_and_an_interruption_keeps_what_finished(
    tmp_path: Path, monkeypatch
):
    """With a fake executor (no SUMO): two seeds of nearest and rhc into one invocation folder,
    the table and the comparison; then Ctrl-C after three runs."""
    text = POISSON.replace("[{kind: nearest}]", "[{kind: nearest}, {kind: rhc}]")
    scenario = load(tmp_path, text, "replications.seeds=2", f"output.folder={tmp_path}")
    monkeypatch.setattr(replications_module, "LocalExecutor", lambda jobs: FakeExecutor())
    result = run_replications(scenario, show_progress=False)
    assert result.folder.parent == tmp_path / "t" and result.all_completed
    table = pd.read_parquet(result.folder / "replications.parquet")
    assert table[["seed", "dispatcher"]].values.tolist() == [
        [3, "nearest"],
        [3, "rhc"],
        [4, "nearest"],
        [4, "rhc"],
    ]
    assert (result.folder / "results.parquet").is_file()
    text = (result.folder / "comparison.md").read_text(encoding="utf-8")
    assert "| idle km (empty) | 1.0 ± 0.0 (2) | 1.0 ± 0.0 (2) |" in text
    assert "Paired differences against nearest" in text
    assert "idle_per_hour.png not drawn" in text  # the fake runs wrote no tables

    fake = FakeExecutor(interrupt_after=3)
    monkeypatch.setattr(replications_module, "LocalExecutor", lambda jobs: fake)
    with pytest.raises(BatchInterrupted) as caught:
        run_replications(scenario, show_progress=False)
    folder = caught.value.folder
    table = pd.read_parquet(folder / "replications.parquet")
    assert table["status"].tolist() == ["completed"] * 3
    assert "| idle km (empty) | 1.0 ± 0.0 (2) | 1.0 (1) |" in (folder / "comparison.md").read_text()


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--replications", "0"], "--replications must be a whole number >= 1"),
        (["--replications", "two"], "(got 'two')"),
        (["--replications", "2.5"], "--replications must be a whole number >= 1"),
        (["--dates", "2008-05-20,2008-13-01"], "--dates: '2008-13-01' is not a date YYYY-MM-DD"),
        (["--dates", ""], "--dates: '' is not a date"),
        (["--dates", "20080520"], "--dates: '20080520' is not a date YYYY-MM-DD"),
        (["--replications", "²"], "--replications must be a whole number >= 1"),
        (["--baseline", "rhcc"], "replications.baseline: unknown dispatcher 'rhcc'"),
        (["--dates", "2008-05-20,2008-05-21"], "need demand.kind trace, model or records"),
        (["--dates", "2008-05-20,2008-05-20"], "lists 2008-05-20 more than once"),
    ],
)
def test_command_line_errors_are_one_line(tmp_path: Path, capsys, argv, expected):
    scenario = write_scenario(tmp_path, POISSON)
    status = main(["run", str(scenario), "--no-progress", *argv])
    out, err = capsys.readouterr()
    assert status == 2, (out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], err
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob("results*"))


@pytest.mark.slow
def test_two_replications_of_the_grid(tmp_path: Path):
    labels = [dispatcher_label(d) for d in load_scenario(SMOKE).dispatchers]
    started = time.monotonic()
    result = run_cli(
        "run",
        str(SMOKE),
        "--replications",
        "2",
        "--set",
        "simulation.end_s=600",
        "--set",
        f"output.folder={tmp_path}",
        "--no-progress",
        "--jobs",
        "1",  # one SUMO process at a time
    )
    wall_s = time.monotonic() - started
    assert result.returncode == 0, result.stderr
    (folder,) = (tmp_path / "grid-smoke").iterdir()
    table = pd.read_parquet(folder / "replications.parquet")
    assert table[["seed", "dispatcher"]].values.tolist() == [
        [seed, label] for seed in (7, 8) for label in labels
    ]
    assert (table["status"] == "completed").all() and table["date"].isna().all()
    assert pd.read_csv(folder / "replications.csv")["seed"].tolist() == table["seed"].tolist()
    # the sweep's layout: one folder per replication (its run id) and dispatcher
    for record in table.to_dict("records"):
        run = folder / record["folder"]
        assert run.parent.name == record["run_id"] and (run / "summary.json").is_file()
        assert (
            yaml.safe_load((run / "scenario.yaml").read_text())["simulation"]["seed"]
            == (record["seed"])
        )
    # every interval is over the two seeds, every difference over two pairs
    csv = pd.read_csv(folder / "comparison.csv")
    idle = csv[csv["metric"] == "idle_km"].set_index(["table", "dispatcher"])
    assert (idle["n"] == 2).all() and len(idle) == 2 * len(labels) - 1
    for label in labels:
        values = table.loc[table["dispatcher"] == label, "idle_km"]
        assert idle.loc[("interval", label), "mean"] == pytest.approx(values.mean())
        half = 12.706204736174694 * abs(values.iloc[0] - values.iloc[1]) / 2
        assert idle.loc[("interval", label), "half_width"] == pytest.approx(half)
    text = (folder / "comparison.md").read_text(encoding="utf-8")
    assert f"Paired differences against {labels[0]}" in text and "(2) |" in text
    assert "Paired differences against" in result.stdout and f"results: {folder}" in result.stdout
    for name in ("idle_per_hour.png", "supply_demand_ratio.png", "mismatch_since_plan.png"):
        assert (folder / name).is_file() or f"{name} not drawn" in text
    print(f"two replications of the grid, 600 s each: {wall_s:.1f} s of wall time")
