"""A clone without the traces: the scenarios that default to history.model: leave-day-out (the
comparison of make run and the studies) prepare their inputs on the committed fallback model,
and the study runs that it does not fit fail with an error that names the missing traces."""

from __future__ import annotations

from pathlib import Path

import pytest

from rhcsumo.config.loading import load_scenario
from rhcsumo.demand.learning import model_file_for_run
from rhcsumo.errors import TracesMissingError

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
MODEL = ROOT / "models" / "sf-north-4x4-demand.npz"
NOWHERE = "/nonexistent/cabspotting"


@pytest.mark.parametrize("name", ["sf-north", "sf-north-study", "sf-north-event"])
def test_leave_day_out_scenarios_run_on_the_committed_model_without_traces(name: str, caplog):
    from rhcsumo.experiment.inputs import prepare_inputs

    scenario = load_scenario(
        SCENARIOS / f"{name}.yaml",
        [f"history.traces={NOWHERE}", "dispatchers=[{kind: nearest}, {kind: rhc}]"],
    )
    assert scenario.history.model == "leave-day-out"
    assert scenario.history.fallback_model == MODEL
    inputs = prepare_inputs(scenario, scenario.network.path)
    assert inputs.demand_source == "model" and len(inputs.requests) > 100
    assert inputs.forecast is not None and inputs.partition.n == 16
    assert f"using history.fallback_model {MODEL}" in caplog.text


def test_study_runs_without_traces_use_the_fallback_where_it_fits():
    from rhcsumo.experiment.inputs import with_network_box
    from rhcsumo.experiment.sweep_spec import load_sweep
    from rhcsumo.network.geo import GeoNetwork
    from rhcsumo.network.road import load_network

    geo = None
    outcome: dict[str, set[str]] = {"fallback": set(), "missing": set()}
    for sweep in sorted(SCENARIOS.glob("study-*.yaml")):
        for run in load_sweep(sweep):
            scenario = run.scenario
            assert scenario.history.model == "leave-day-out", sweep.name
            history = scenario.history.model_copy(update={"traces": Path(NOWHERE)})
            scenario = scenario.model_copy(update={"history": history})
            geo = geo or GeoNetwork(load_network(scenario.network.path))
            label = f"{sweep.stem} {scenario.regions.rows}x{scenario.regions.cols} "
            label += f"t2={scenario.dispatch.period_s:g}"
            try:
                assert model_file_for_run(with_network_box(scenario, geo)) == MODEL
                outcome["fallback"].add(label)
            except TracesMissingError as exc:
                assert "history.fallback_model" in str(exc) and "does not fit" in str(exc)
                outcome["missing"].add(label)
    assert outcome["missing"] == {
        "study-period 4x4 t2=60",
        "study-period 4x4 t2=1800",
        "study-period 4x4 t2=3600",
        "study-regions 2x2 t2=600",
        "study-regions 6x6 t2=600",
        "study-regions 8x8 t2=600",
    }
    studies = (
        "alpha",
        "beta",
        "compare",
        "horizon",
        "intercept",
        "paper-road",
        "period",
        "regions",
        "robust",
    )
    assert {label.split()[0] for label in outcome["fallback"]} == {f"study-{n}" for n in studies}
