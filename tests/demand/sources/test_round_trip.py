"""San Francisco's trace requests exported as trip records and read back: the same requests,
exactly (times, edges, positions, regions, the drop-offs outside the network), through CSV and
through Parquet. Needs the cabspotting traces (skipped without them)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rhcsumo.config.loading import load_scenario
from rhcsumo.config.sections import DEFAULT_TRACES
from rhcsumo.demand import history
from rhcsumo.demand.sources.export import trip_records_of
from rhcsumo.demand.synthetic import REQUEST_COLUMNS
from rhcsumo.demand.traces import load_traces
from rhcsumo.experiment.inputs import prepare_inputs
from tests.conftest import ROOT, write_scenario

pytestmark = pytest.mark.skipif(
    not DEFAULT_TRACES.is_dir(), reason="no cabspotting traces: the round trip needs them"
)

SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
MODEL = ROOT / "models" / "sf-north-4x4-demand.npz"
DATE = "2008-05-20"


def _scenario(folder: Path, demand: str, name: str) -> Path:
    return write_scenario(
        folder,
        f"""
name: {name}
simulation: {{begin_s: 61200, end_s: 64800, seed: 7}}
network: {{path: {SF_NET}}}
regions: {{grid: [4, 4]}}
fleet: {{size: 50}}
demand: {demand}
history: {{traces: {DEFAULT_TRACES}, model: {MODEL}}}
dispatchers: [{{kind: nearest}}]
output: {{folder: {folder}}}
""",
        f"{name}.yaml",
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, pd.DataFrame]:
    folder = tmp_path_factory.mktemp("round-trip")
    trips = history.trips(load_traces(DEFAULT_TRACES).records, history.DEFAULT_GAP_S)
    day = history.local_day(trips["pickup_time"].to_numpy())
    chosen = trips[[history.day_label(int(d)) == DATE for d in day]]
    table = trip_records_of(chosen, history.TIME_ZONE)
    table.to_csv(folder / "trips.csv", index=False)
    table.to_parquet(folder / "trips.parquet")
    trace = _scenario(
        folder, f"{{kind: trace, date: {DATE}, max_snap_m: 150, fallback: error}}", "trace"
    )
    requests = prepare_inputs(load_scenario(trace), SF_NET).requests
    return folder, requests


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_trace_requests_round_trip_through_trip_records(exported, suffix):
    folder, trace_requests = exported
    source = (
        f"{{format: trip-records, path: {folder / f'trips.{suffix}'}, "
        "time_zone: America/Los_Angeles}"
    )
    path = _scenario(
        folder, f"{{kind: records, date: {DATE}, max_snap_m: 150, source: {source}}}", suffix
    )
    inputs = prepare_inputs(load_scenario(path), SF_NET)
    columns = [*REQUEST_COLUMNS, "dropoff_outside"]
    assert len(trace_requests) > 500  # an evening hour of sf-north
    pd.testing.assert_frame_equal(
        inputs.requests[columns], trace_requests[columns], check_exact=True
    )
    assert inputs.demand_source == "records"
    assert inputs.counts["source_rows_not_used"] == 0


def test_trace_requests_round_trip_through_sumo_persons(exported):
    from rhcsumo.demand.sources.export import write_sumo_persons

    folder, trace_requests = exported
    routes = folder / "trace-persons.rou.xml"
    write_sumo_persons(trace_requests, routes)
    source = f"{{format: sumo-routes, path: {routes}, date: {DATE}}}"
    path = _scenario(folder, f"{{kind: records, date: {DATE}, source: {source}}}", "persons")
    inputs = prepare_inputs(load_scenario(path), SF_NET)
    columns = REQUEST_COLUMNS  # a route file has edges: no drop-off is outside the network
    pd.testing.assert_frame_equal(
        inputs.requests[columns], trace_requests[columns], check_exact=True
    )
