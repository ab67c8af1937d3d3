"""A run's requests written as a SUMO route file of taxi persons and read back as demand: the
same requests (edges, positions, times to the millisecond). Here the requests of the sf-north
zone-hour table, drawn at random points, so every position has all its digits."""

from __future__ import annotations

import pandas as pd

from rhcsumo.config.loading import load_scenario
from rhcsumo.demand.sources.export import write_sumo_persons
from rhcsumo.demand.synthetic import REQUEST_COLUMNS
from rhcsumo.experiment.inputs import prepare_inputs
from tests.conftest import ROOT, write_scenario

SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
SAMPLE = ROOT / "examples" / "sf-north-demand"


def _scenario(folder, source: str, name: str):
    text = f"""
name: {name}
simulation: {{begin_s: 61200, end_s: 63000, seed: 11}}
network: {{path: {SF_NET}}}
regions: {{grid: [3, 3]}}
fleet: {{size: 20}}
demand: {{kind: records, date: 2008-05-21, source: {source}}}
dispatchers: [{{kind: nearest}}]
output: {{folder: {folder}}}
"""
    return load_scenario(write_scenario(folder, text, f"{name}.yaml"))


def test_requests_round_trip_through_a_sumo_route_file(tmp_path):
    table = (
        f"{{format: zone-hours, path: {SAMPLE / 'zone-hours.csv'}, time_zone: "
        f"America/Los_Angeles, zone_file: {SAMPLE / 'zones.geojson'}, zone_id_field: zone_id}}"
    )
    drawn = prepare_inputs(_scenario(tmp_path, table, "zones"), SF_NET).requests
    assert len(drawn) > 200
    routes = tmp_path / "persons.rou.xml"
    write_sumo_persons(drawn, routes)
    source = f"{{format: sumo-routes, path: {routes}, date: 2008-05-21}}"
    inputs = prepare_inputs(_scenario(tmp_path, source, "routes"), SF_NET)
    assert inputs.counts["source_rows_not_used"] == 0
    columns = [*REQUEST_COLUMNS, "dropoff_outside"]
    pd.testing.assert_frame_equal(inputs.requests[columns], drawn[columns], check_exact=True)
