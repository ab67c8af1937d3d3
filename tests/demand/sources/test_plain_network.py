"""A SUMO route file's persons on a network without a geo-projection (the generated grid):
requests on its edges in x-y grid regions, and a real SUMO run of them; what needs lon/lat is
refused with one line."""

from __future__ import annotations

import json

import pytest

from rhcsumo.config.loading import load_scenario
from rhcsumo.errors import ConfigError
from rhcsumo.experiment.inputs import prepare_inputs
from tests.conftest import GRID_NET, ROOT, run_cli, write_scenario

ZONES = ROOT / "examples" / "sf-north-demand" / "zones.geojson"
PERSONS = """<routes>
    <person id="p0" depart="60" departPos="10"><ride from="A0A1" to="C2C3" lines="taxi"/></person>
    <person id="p1" depart="0:02:00"><personTrip from="B1B2" to="A1A0" modes="taxi"/></person>
    <person id="p2" depart="180"><ride from="A0A1" to="nowhere" lines="taxi"/></person>
    <person id="p3" depart="200">
        <personTrip fromLonLat="-122.4,37.8" to="A1A0" modes="taxi"/>
    </person>
    <person id="p4" depart="240"><walk from="A0A1" to="A1A2"/></person>
    <personFlow id="f" begin="300" end="540" period="60">
        <ride from="D3D2" to="A0B0" lines="taxi"/>
    </personFlow>
</routes>
"""


def _scenario(tmp_path, extra: str = "", source: str | None = None, regions: str | None = "[2, 2]"):
    routes = tmp_path / "persons.rou.xml"
    routes.write_text(PERSONS)
    source = source or f"{{format: sumo-routes, path: {routes}, date: 2024-01-09}}"
    text = f"""
name: plain
simulation: {{end_s: 900, seed: 5}}
network: {{path: {GRID_NET}}}
regions: {f"{{grid: {regions}}}" if regions else f"{{zones: {ZONES}, zone_id_field: zone_id}}"}
fleet: {{size: 4}}
demand: {{kind: records, date: 2024-01-09, source: {source}}}
dispatchers: [{{kind: nearest}}{extra}]
output: {{folder: {tmp_path / "out"}}}
"""
    return write_scenario(tmp_path, text)


def test_persons_on_a_grid_without_projection(tmp_path):
    inputs = prepare_inputs(load_scenario(_scenario(tmp_path)), GRID_NET)
    r = inputs.requests
    assert list(r["origin_edge"]) == ["A0A1", "B1B2"] + ["D3D2"] * 4
    assert list(r["time_s"]) == [60.0, 120.0, 300.0, 360.0, 420.0, 480.0]
    assert r["origin_pos_m"].iloc[0] == 10.0
    assert (r["origin_region"] >= 0).all() and inputs.partition.n == 4
    c = inputs.counts
    assert c["destination_edge_not_in_network"] == 1
    assert c["origin_lonlat_without_projection"] == 1
    assert c["source_not_a_taxi_trip"] == 1 and c["source_rows"] == 9


@pytest.mark.parametrize(
    ("extra", "source", "regions", "message"),
    [
        (", {kind: rhc}", None, "[2, 2]", "rhc forecasts with a model learned over lon/lat"),
        (
            "",
            f"{{format: trip-records, path: {ZONES}, time_zone: UTC}}",
            "[2, 2]",
            "format trip-records places requests by lon/lat or zone",
        ),
        ("", None, None, "regions.zones is in lon/lat"),
    ],
)
def test_what_needs_lonlat_is_refused(tmp_path, extra, source, regions, message):
    scenario = load_scenario(_scenario(tmp_path, extra, source, regions))
    with pytest.raises(ConfigError, match=message):
        prepare_inputs(scenario, GRID_NET)


@pytest.mark.slow
def test_a_sumo_run_of_route_file_persons(tmp_path):
    proc = run_cli("run", str(_scenario(tmp_path)), "--no-progress")
    assert proc.returncode == 0, proc.stderr[-2000:]
    (summary,) = [json.loads(p.read_text()) for p in (tmp_path / "out").rglob("summary.json")]
    assert summary["demand_source"] == "records" and summary["inputs_requests"] == 6
    assert summary["requests_served"] == 6
