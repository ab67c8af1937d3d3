"""The demand source in a scenario: one-line errors for what a format needs, and a records
scenario on sf-north end to end (a zone-hour table's run)."""

from __future__ import annotations

import json

import pytest

from rhcsumo.config.loading import load_scenario
from rhcsumo.errors import ConfigError
from tests.conftest import ROOT, run_cli, write_scenario

ZONES = ROOT / "examples" / "sf-north-demand" / "zones.geojson"
TABLE = ROOT / "examples" / "sf-north-demand" / "zone-hours.csv"
SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
SCENARIO = ROOT / "scenarios" / "sf-north-zones.yaml"


def _scenario(tmp_path, source: str, regions: str = "{grid: [2, 2]}"):
    text = f"""
name: t
simulation: {{begin_s: 61200, end_s: 61800}}
network: {{path: {SF_NET}}}
regions: {regions}
fleet: {{size: 10}}
demand: {{kind: records, date: 2008-05-20, source: {source}}}
dispatchers: [{{kind: nearest}}]
"""
    return load_scenario(write_scenario(tmp_path, text))


@pytest.mark.parametrize(
    ("source", "message"),
    [
        (f"{{format: zone-hours, path: {TABLE}, zone_file: {ZONES}}}", "needs time_zone"),
        (
            f"{{format: zone-hours, path: {TABLE}, zone_file: {ZONES}, time_zone: Mars/Base}}",
            "'Mars/Base' is not an IANA time zone",
        ),
        (f"{{format: od-matrix, path: {TABLE}, time_zone: UTC}}", "needs zone_file"),
        (f"{{format: sumo-routes, path: {TABLE}}}", "needs date"),
        (f"{{format: trips, path: {TABLE}, time_zone: UTC}}", "format"),
        (
            f"{{format: trip-records, path: {TABLE}, time_zone: UTC, zone_id_field: id}}",
            "zone_id_field needs zone_file",
        ),
        (
            f"{{format: zone-hours, path: {TABLE}, time_zone: UTC, zone_file: {ZONES}, "
            "slot_s: 7000}",
            "slot_s must divide a day",
        ),
    ],
)
def test_what_each_format_needs(tmp_path, source, message):
    with pytest.raises(ConfigError, match=message):
        _scenario(tmp_path, source)


def test_kmeans_regions_are_refused_with_records(tmp_path):
    source = f"{{format: zone-hours, path: {TABLE}, time_zone: UTC, zone_file: {ZONES}}}"
    with pytest.raises(ConfigError, match=r"regions.kmeans places its centres"):
        _scenario(tmp_path, source, regions="{kmeans: 4}")


@pytest.mark.slow
def test_a_run_whose_demand_is_a_zone_hour_table(tmp_path):
    out = tmp_path / "out"
    proc = run_cli(
        "run",
        str(SCENARIO),
        "--no-progress",
        "--set",
        "simulation.end_s=61800",
        "--set",
        "replications=null",
        "--set",
        f"output.folder={out}",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    summaries = {p.parent.name: json.loads(p.read_text()) for p in out.rglob("summary.json")}
    assert set(summaries) == {"nearest", "rhc"}
    pickups = 0
    for line in TABLE.read_text().splitlines()[1:]:
        date, hour, _, count, _ = line.split(",")
        pickups += int(count) * (date == "2008-05-20" and hour == "17")
    for s in summaries.values():
        assert s["demand_source"] == "records"
        # 17:00-17:10 holds about a sixth of the hour's counted pickups
        assert abs(s["inputs_source_requests_in_window"] - pickups / 6) < 4 * (pickups / 6) ** 0.5
        assert s["inputs_requests"] == s["inputs_source_requests_in_window"] - s.get(
            "inputs_same_edge_dropped", 0
        )
        # 150 taxis placed at random at 17:00 on the calibrated plant (25 mph, drivers at 0.79
        # of it): in ten minutes about half the requests are picked up (53 of 107 on 2008-05-20)
        assert s["requests_served"] > 0.4 * s["inputs_requests"]
    assert summaries["rhc"]["rhc_solved"] >= 1 and summaries["rhc"]["rhc_moved_total"] > 0
