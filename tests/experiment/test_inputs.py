"""A run's inputs: which dispatchers can run without the traces, one dispatcher's inputs apart
from another's."""

from __future__ import annotations

from pathlib import Path

import pytest

from rhcsumo.config.loading import load_scenario
from rhcsumo.errors import TracesMissingError
from rhcsumo.experiment.inputs import for_dispatcher, prepare_inputs
from rhcsumo.experiment.trace_extras import runnable_dispatchers, traces_missing
from tests.conftest import ROOT, SMOKE, run_cli

SF = ROOT / "scenarios" / "sf-north.yaml"
SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"


def test_without_the_traces_only_what_needs_them_is_left_out(tmp_path: Path):
    hidden = [f"history.traces={tmp_path / 'no-traces'}"]
    scenario = load_scenario(SF, hidden)
    assert "trace folder not found" in traces_missing(scenario)
    kept, skipped = runnable_dispatchers(scenario)
    assert sorted(skipped) == ["historical", "rhc-oracle"]
    assert all("needs the traces" in why and "CRAWDAD" in why for why in skipped.values())
    assert [d.kind for d in kept.dispatchers] == [
        d.kind for d in scenario.dispatchers if d.kind not in ("historical", "rhc-oracle")
    ]
    # a scenario that replays no traces needs none
    assert traces_missing(load_scenario(SMOKE)) is None
    assert runnable_dispatchers(load_scenario(SMOKE))[1] == {}


def test_one_dispatchers_missing_input_does_not_fail_anothers(tmp_path: Path):
    scenario = load_scenario(SF, [f"history.traces={tmp_path / 'no-traces'}"])
    with pytest.raises(TracesMissingError, match="rhc-oracle needs the traces"):
        prepare_inputs(scenario, SF_NET)  # all at once: the oracle's input fails everyone's
    with pytest.raises(TracesMissingError, match="rhc-oracle needs the traces"):
        prepare_inputs(for_dispatcher(scenario, "rhc-oracle"), SF_NET)
    one = for_dispatcher(scenario, "nearest")
    assert [d.kind for d in one.dispatchers] == ["nearest"]
    inputs = prepare_inputs(one, SF_NET)
    assert inputs.demand_source == "model" and len(inputs.requests) > 150  # in 20 minutes


def test_validate_without_the_traces_names_what_would_be_skipped(tmp_path: Path):
    done = run_cli("validate", str(SF), "--set", f"history.traces={tmp_path / 'none'}")
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if "would be skipped" in line]
    assert len(warnings) == 2 and "historical" in warnings[0] and "rhc-oracle" in warnings[1]
    assert "(from model)" in done.stdout
