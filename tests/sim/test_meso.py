"""``simulation.model: meso``: the command, the dispatchers it refuses, a grid run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rhcsumo.sim.files import sumo_command
from tests.conftest import GRID_NET, MINIMAL, in_fresh_process, run_cli, write_scenario


def test_meso_adds_mesosim_to_the_command(tmp_path):
    micro = sumo_command(tmp_path / "n.net.xml", [], 1, 0, 10, 1, tmp_path, [])
    meso = sumo_command(tmp_path / "n.net.xml", [], 1, 0, 10, 1, tmp_path, [], model="meso")
    assert "--mesosim" not in micro
    assert meso[meso.index("--mesosim") + 1] == "true"


@pytest.mark.parametrize("kind", ["rhc", "mcf", "rhc-robust"])
def test_meso_refuses_the_dispatchers_that_reposition(tmp_path, kind):
    text = MINIMAL.replace(
        "simulation: {end_s: 600, seed: 3}", "simulation: {end_s: 600, seed: 3, model: meso}"
    )
    text = text.replace(
        "dispatchers: [{kind: nearest}]", f"dispatchers: [{{kind: nearest}}, {{kind: {kind}}}]"
    )
    done = run_cli("validate", str(write_scenario(tmp_path, text)))
    assert done.returncode == 2
    assert "simulation.model meso cannot reposition idle taxis" in done.stderr
    assert kind in done.stderr


def test_mesosim_in_sumo_options_names_the_key(tmp_path):
    text = MINIMAL.replace(
        "simulation: {end_s: 600, seed: 3}",
        'simulation: {end_s: 600, seed: 3, sumo_options: ["--mesosim", "true"]}',
    )
    done = run_cli("validate", str(write_scenario(tmp_path, text)))
    assert done.returncode == 2 and "simulation.model" in done.stderr


def test_a_reposition_under_meso_is_refused_and_sumo_goes_on(tmp_path: Path):
    from tests.sumo_checks import meso_reposition_experiment

    out = in_fresh_process(meso_reposition_experiment, GRID_NET, tmp_path)
    assert out == {"ok": False, "state": 0, "time": 105.0}


@pytest.mark.slow
def test_a_grid_run_completes_under_meso(tmp_path: Path):
    text = MINIMAL.replace(
        "simulation: {end_s: 600, seed: 3}", "simulation: {end_s: 1200, seed: 3, model: meso}"
    )
    text = text.replace(
        "dispatchers: [{kind: nearest}]", "dispatchers: [{kind: nearest}, {kind: sumo-greedy}]"
    )
    scenario = write_scenario(tmp_path, text + f"output: {{folder: {tmp_path}}}\n")
    done = run_cli("run", str(scenario), "--no-progress")
    assert done.returncode == 0, done.stderr
    for label in ("nearest", "sumo-greedy"):
        run = next(tmp_path.glob(f"t/*/{label}"))
        summary = json.loads((run / "summary.json").read_text())
        assert summary["status"] == "completed" and summary["requests_served"] > 10, label
        manifest = json.loads((run / "manifest.json").read_text())
        assert "--mesosim" in manifest["sumo_command"]
        # meso's odometer overcounts: the kilometres come from tripinfo, not split by state
        assert summary["occupied_km"] == pytest.approx(summary["occupied_km_sumo"])
        assert summary["idle_km"] > 0 and summary["vacant_km"] is None  # NaN: not measured


def test_meso_distances_come_from_tripinfo():
    import numpy as np
    import pandas as pd

    from rhcsumo.output.rundir import _tripinfo_distances

    tables = {
        "taxis": pd.DataFrame(
            {
                "taxi_id": ["a", "b"],
                "vacant_km": [9.0, 9.0],
                "to_pickup_km": [9.0, 9.0],
                "occupied_km": [9.0, 9.0],
                "idle_km": [18.0, 18.0],
            }
        ),
        "steps": pd.DataFrame({"idle_km_total": [1.0], "occupied_km_total": [2.0]}),
    }
    tripinfo = {
        "vehicles": {"a": {"route_length_m": 5000.0, "occupied_distance_m": 3000.0}},
        "rides": {},
    }
    out = _tripinfo_distances(tables, tripinfo)
    taxis = out["taxis"]
    assert taxis.loc[0, "occupied_km"] == 3.0 and taxis.loc[0, "idle_km"] == 2.0
    assert np.isnan(taxis.loc[1, "idle_km"])  # no tripinfo: not measured
    assert taxis["vacant_km"].isna().all() and taxis["to_pickup_km"].isna().all()
    assert out["steps"]["idle_km_total"].isna().all()
    assert tables["taxis"].loc[0, "occupied_km"] == 9.0  # the recorded table is not changed
