"""Sweep expansion: axes, ranges, product and zip, validation before any run, stable run ids."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rhcsumo.errors import ConfigError
from rhcsumo.sweep import axis_values, combinations, expand, load_sweep, run_id
from tests.conftest import MINIMAL, write_scenario

BASE = yaml.safe_load(MINIMAL)


def test_axis_values_lists_and_ranges():
    assert axis_values("a", [0, 2, 10], "s") == [0, 2, 10]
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


def test_a_sweep_runs_resumes_and_never_deletes(tmp_path: Path):
    import json

    import pandas as pd

    from tests.conftest import run_cli

    write_scenario(tmp_path, TINY + f"output: {{folder: {tmp_path / 'out'}}}\n", "base.yaml")
    sweep = write_scenario(
        tmp_path, "base: base.yaml\naxes:\n  simulation.seed: [1, 2]\n", "seeds.yaml"
    )
    done = run_cli("sweep", str(sweep), "--no-progress")
    assert done.returncode == 0, done.stderr
    assert "2 runs: 2 ran, 0 already complete" in done.stdout
    folder = tmp_path / "out" / "seeds"
    table = pd.read_parquet(folder / "results.parquet")
    assert table["simulation.seed"].tolist() == [1, 2]
    assert (table["status"] == "completed").all() and (table["requests_total"] > 0).all()
    assert pd.read_csv(folder / "results.csv")["run_id"].tolist() == table["run_id"].tolist()
    ids = table["run_id"].tolist()
    # a rerun skips both
    again = run_cli("sweep", str(sweep), "--no-progress")
    assert "2 runs: 0 ran, 2 already complete" in again.stdout
    cols = ["run_id", "simulation.seed", "dispatcher", "status", "requests_total", "idle_km"]
    assert pd.read_parquet(folder / "results.parquet")[cols].equals(table[cols])
    # a run killed in flight has no marker: it is moved aside (not deleted) and done again
    (folder / ids[1] / "complete.json").unlink()
    third = run_cli("sweep", str(sweep), "--no-progress")
    assert "2 runs: 1 ran, 1 already complete" in third.stdout
    aside = list(folder.glob(f"{ids[1]}.incomplete-*"))
    assert len(aside) == 1 and (aside[0] / "comparison.md").is_file()
    marker = json.loads((folder / ids[1] / "complete.json").read_text())
    assert marker["params"] == {"simulation.seed": 2}
