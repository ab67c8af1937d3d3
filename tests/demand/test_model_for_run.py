"""learn-demand for a scenario with a network (the replayable requests), and the model file a
run reads (rhcsumo.demand.learning.model_file_for_run): a file, auto and leave-day-out, cached;
with the traces missing, the fallback model or an error that says what is missing. On
hand-made traces over the sf-north network (tests/demand/test_replayable.py)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from rhcsumo.config.loading import load_history_scenario, load_scenario
from rhcsumo.demand.learning import learn_demand, model_file_for_run
from rhcsumo.demand.learning_report import summary_lines, write_outputs
from rhcsumo.demand.model import DemandModel
from rhcsumo.demand.replay import trace_requests
from rhcsumo.demand.replayable import sha256_of
from rhcsumo.errors import ConfigError, TracesMissingError
from rhcsumo.network.regions import GridPartition
from tests.conftest import run_cli, write_scenario
from tests.demand.test_replayable import (
    COIT_TOWER,
    MONDAY,
    PALACE,
    SF_NET,
    TUESDAY,
    UNION_SQUARE,
    write_sf_traces,
)

RUN = """
name: n
simulation: {{begin_s: 61200, end_s: 62100}}
network: {{path: {net}}}
regions: {{grid: [2, 2]}}
fleet: {{size: 5}}
demand: {{kind: trace, date: {date}, max_snap_m: 150}}
dispatch: {{period_s: 600}}
history:
  traces: {traces}
  cache_dir: {cache}
  bootstrap: 20
  cross_validate: false
  model: {model}
dispatchers: [{{kind: nearest}}]
output: {{folder: {out}}}
"""


def scenario_file(tmp_path: Path, model: str = "auto", date: str = TUESDAY) -> Path:
    if not (tmp_path / "traces").is_dir():
        write_sf_traces(tmp_path / "traces")
    text = RUN.format(
        net=SF_NET,
        date=date,
        traces=tmp_path / "traces",
        cache=tmp_path / "cache",
        model=model,
        out=tmp_path / "out",
    )
    return write_scenario(tmp_path, text, f"run-{date}.yaml")


@pytest.fixture(scope="module")
def grid():
    from rhcsumo.network.geo import GeoNetwork
    from rhcsumo.network.road import load_network

    geo = GeoNetwork(load_network(SF_NET))
    return geo, GridPartition(*geo.lonlat_bbox, rows=2, cols=2)


def test_the_model_of_a_network_counts_the_replayable_requests(tmp_path: Path, grid):
    geo, partition = grid
    union, coit, palace = partition.region_of(np.array([UNION_SQUARE, COIT_TOWER, PALACE]))
    assert (union, coit, palace) == (1, 3, 2)
    scenario = load_history_scenario(scenario_file(tmp_path, str(tmp_path / "m.npz")))
    result = learn_demand(scenario, progress=False)
    model = result.model
    assert model.partition == partition.to_dict()  # the network's box, as a run's regions
    assert model.dates == [MONDAY, TUESDAY]
    # every hour: p's pickup at Union Square and w's at the Palace; q's, 8 km south of the
    # network, and s's (one edge) are not requests of a run
    assert model.r_mean[0].tolist() == [[0.0, 1.0, 1.0, 0.0]] * 24
    # drop-offs: p's at Coit Tower; w's, in the Bay, is outside the network: no supply
    assert model.pd[0].tolist() == [[0.0, 0.0, 0.0, 1.0]] * 24
    assert model.C[0, ::6, 1].tolist() == [[0.0, 0.0, 0.0, 1.0]] * 24  # hh:01 is slot 6 h
    assert model.C_no_trips[0, ::6, 2].all()  # w's trips end outside
    assert model.learning == {
        "replayable": True,
        "network": SF_NET.name,
        "network_sha256": sha256_of(SF_NET),
        "network_lonlat_bbox": [round(v, 6) for v in geo.lonlat_bbox],
        "max_snap_m": 150.0,
        "exclude_dates": [],
        "held_out": None,
        "traces": model.learning["traces"],
    }
    assert model.learning["traces"]["files"] == 4
    replay = result.summary["replay"]
    assert {k: replay[k] for k in ("trace_pickups_in_window", "requests", "replayed")} == {
        "trace_pickups_in_window": 4 * 48,
        "requests": 2 * 48,
        "replayed": 2 * 48,
    }
    assert replay["pickups_outside_network"] == 48 and replay["same_edge_dropped"] == 48
    assert replay["replayed_dropoffs_outside_network"] == 48
    # the run's own request builder gives the same pickups per hour and region
    edge_region = geo.edge_regions(partition)
    trips = result.trips
    for date in model.dates:
        requests = trace_requests(trips, geo, edge_region, date, 0, 86400, 150.0).requests
        counts = np.zeros((24, 4))
        hours = (requests["time_s"].to_numpy() // 3600).astype(int)
        np.add.at(counts, (hours, requests["origin_region"].to_numpy()), 1)
        assert counts.tolist() == model.r_mean[0].tolist()
    check = result.summary["consistency"]["day_types"]["weekday"]
    assert check["worst_abs"]["gap"] == 0.0 and check["worst_se"] == 0.0
    lines = summary_lines(result.summary)
    assert any(
        line.startswith("replayable on sf-north.net.xml.gz (max_snap_m 150 m), 2 days: 96")
        for line in lines
    )
    assert any("weekdays (2 days) worst gap 0.00 requests/h" in line for line in lines)
    # the file records how it was learned
    paths = write_outputs(scenario, result)
    assert DemandModel.load(paths["model"]).learning == model.learning
    assert json.loads(paths["summary"].read_text())["model"]["learning"]["replayable"] is True


def test_without_a_network_the_pickups_in_the_regions_count(tmp_path: Path, grid):
    geo, _ = grid
    write_sf_traces(tmp_path / "traces")
    text = (
        f"name: h\nregions: {{grid: [2, 2], bbox: {list(geo.lonlat_bbox)}}}\n"
        f"history: {{traces: {tmp_path / 'traces'}, bootstrap: 20, cross_validate: false, "
        f"cache_dir: {tmp_path / 'cache'}}}\n"
    )
    model = learn_demand(load_history_scenario(write_scenario(tmp_path, text)), False).model
    # s's one-edge trips count; the Bay is in the box: w's drop-offs are supply in region 3
    assert model.r_mean[0].tolist() == [[0.0, 2.0, 1.0, 0.0]] * 24
    assert model.pd[0, 0].tolist() == pytest.approx([0.0, 0.5, 0.0, 0.5])  # q's, s's; p's, w's
    assert model.learning["replayable"] is False


@pytest.mark.slow
def test_learn_demand_prints_the_replay_and_the_consistency_check(tmp_path: Path):
    done = run_cli(
        "learn-demand",
        str(scenario_file(tmp_path, str(tmp_path / "m.npz"))),
        "--no-progress",
        "--set",
        "history.exclude_dates=[2008-05-19]",
    )
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "replayable on sf-north.net.xml.gz (max_snap_m 150 m), 1 day: 48 requests" in out
    assert "excluded 2008-05-19 (history.exclude_dates)" in out
    assert "consistency: r_hat against the replayable requests of the model's own days" in out
    assert DemandModel.load(tmp_path / "m.npz").learning["exclude_dates"] == [MONDAY]


# ----------------------------------------------------------------------------- model files


def test_leave_day_out_learns_without_the_runs_date_once(tmp_path: Path, caplog):
    tuesday = load_scenario(scenario_file(tmp_path, "leave-day-out"))
    with caplog.at_level(logging.INFO, logger="rhcsumo"):
        path = model_file_for_run(tuesday)
    assert path.parent == tmp_path / "cache" / "models"
    model = DemandModel.load(path)
    assert model.dates == [MONDAY] and model.learning["held_out"] == TUESDAY
    assert f"learned on 1 weekday and 0 weekend days from {MONDAY} to {MONDAY} without " in (
        caplog.text
    )
    stamp = path.stat().st_mtime_ns
    assert model_file_for_run(tuesday) == path and path.stat().st_mtime_ns == stamp
    monday = model_file_for_run(load_scenario(scenario_file(tmp_path, "leave-day-out", MONDAY)))
    assert monday != path and DemandModel.load(monday).dates == [TUESDAY]
    auto = model_file_for_run(load_scenario(scenario_file(tmp_path, "auto")))
    assert auto not in (path, monday) and DemandModel.load(auto).dates == [MONDAY, TUESDAY]
    # a held-out date and history.exclude_dates that leave no day
    none_left = load_scenario(
        scenario_file(tmp_path, "leave-day-out"), ["history.exclude_dates=[2008-05-19]"]
    )
    with pytest.raises(ConfigError, match="no day left to learn from"):
        model_file_for_run(none_left)


def test_a_run_refuses_an_in_sample_model_only_under_leave_day_out(
    tmp_path: Path, caplog, monkeypatch
):
    both = model_file_for_run(load_scenario(scenario_file(tmp_path, "auto")))
    explicit = load_scenario(scenario_file(tmp_path, str(both)))
    with caplog.at_level(logging.WARNING, logger="rhcsumo"):
        assert model_file_for_run(explicit) == both
    assert f"was learned on days that include demand.date {TUESDAY}" in caplog.text
    assert "history.model: leave-day-out learns one without it" in caplog.text
    # a leave-day-out model that holds the date (a stale or doctored cache entry) is refused
    monkeypatch.setattr("rhcsumo.demand.learning.cached_model", lambda s, held_out: both)
    with pytest.raises(ConfigError, match=r"is leave-day-out, but this model was learned on"):
        model_file_for_run(load_scenario(scenario_file(tmp_path, "leave-day-out")))


def test_without_the_traces_the_fallback_model_or_an_error_naming_what_is_missing(
    tmp_path: Path, caplog
):
    both = model_file_for_run(load_scenario(scenario_file(tmp_path, "auto")))
    missing = [f"history.traces={tmp_path / 'nowhere'}"]
    for kind in ("auto", "leave-day-out"):
        scenario = load_scenario(scenario_file(tmp_path, kind), missing)
        with pytest.raises(TracesMissingError, match=kind) as error:
            model_file_for_run(scenario)
        message = str(error.value)
        assert "which are missing (history.traces = " in message and "no such folder" in message
        assert "CRAWDAD epfl/mobility" in message and "history.fallback_model" in message
    (tmp_path / "empty").mkdir()
    empty = load_scenario(scenario_file(tmp_path, "auto"), [f"history.traces={tmp_path / 'empty'}"])
    with pytest.raises(TracesMissingError, match="no trace file in it"):
        model_file_for_run(empty)
    fallback = [*missing, f"history.fallback_model={both}"]
    scenario = load_scenario(scenario_file(tmp_path, "leave-day-out"), fallback)
    with caplog.at_level(logging.WARNING, logger="rhcsumo"):
        assert model_file_for_run(scenario) == both
    assert "history.model: leave-day-out needs the taxi traces, which are missing" in caplog.text
    assert f"({TUESDAY} is one of them)" in caplog.text
    other = load_scenario(
        scenario_file(tmp_path, "leave-day-out"), [*fallback, "regions.grid=[3, 3]"]
    )
    with pytest.raises(TracesMissingError, match="does not fit \\(it was learned on other regions"):
        model_file_for_run(other)


@pytest.mark.slow
def test_validate_says_which_model_and_which_days(tmp_path: Path):
    path = scenario_file(tmp_path, "leave-day-out")
    rhc = "dispatchers=[{kind: rhc}]"
    done = run_cli("validate", str(path), "--set", rhc)
    assert done.returncode == 0, done.stderr
    assert "demand model: " in done.stdout and "(history.model: leave-day-out), learned on 1 " in (
        done.stdout
    )
    assert f"from {MONDAY} to {MONDAY} without {TUESDAY}" in done.stdout
    both = model_file_for_run(load_scenario(scenario_file(tmp_path, "auto")))
    done = run_cli("validate", str(path), "--set", rhc, "--set", f"history.model={both}")
    assert done.returncode == 0, done.stderr
    assert f"({TUESDAY} is one of them)" in done.stdout
    assert "so this run is in sample" in done.stderr


# ----------------------------------------------------------------------------- any OSM network


def test_any_network_that_build_network_makes(tmp_path: Path):
    """The block of tests/network/test_osm.py moved to Berlin: the rule and the regions are the
    network's, nothing San Francisco's."""
    import gzip
    import re

    from rhcsumo.demand.replay import local_midnight
    from rhcsumo.network.osm import build_network
    from tests.network.test_osm import BLOCK_OSM

    def move(match: re.Match) -> str:
        key, value = match.group(1), float(match.group(2))
        return f'{key}="{value + (14.73 if key.endswith("lat") else 135.83):.5f}"'

    osm = tmp_path / "block.osm"
    osm.write_text(re.sub(r'(\w*lat|\w*lon)="([-0-9.]+)"', move, BLOCK_OSM), encoding="utf-8")
    net = Path(build_network(osm, tmp_path / "net").network_path)
    west, east = (13.41, 52.52075), (13.412, 52.52075)  # nodes 14 and 12: West and East Street
    away = (13.41, 52.54)  # 2 km north of the block
    traces = tmp_path / "traces"
    traces.mkdir()
    for cab, ((plon, plat), (dlon, dlat)) in {
        "p": (west, east),
        "q": (east, west),
        "z": (away, east),
    }.items():
        rows = []
        for date in (MONDAY, TUESDAY):
            for h in range(24):
                base = local_midnight(date) + h * 3600
                rows += [
                    (plat, plon, 0, base),
                    (plat, plon, 1, base + 60),
                    (dlat, dlon, 0, base + 300),
                    (plat, plon, 0, base + 3540),
                ]
        with gzip.open(traces / f"new_{cab}.txt.gz", "wt") as handle:
            handle.write("".join(f"{a} {b} {c} {d}\n" for a, b, c, d in rows))
    text = RUN.format(
        net=net,
        date=TUESDAY,
        traces=traces,
        cache=tmp_path / "cache",
        model="leave-day-out",
        out=tmp_path / "out",
    )
    text = text.replace("grid: [2, 2]", "grid: [1, 2]").replace(
        "cross_validate: false", "cross_validate: false\n  area: [13.0, 52.0, 14.0, 53.0]"
    )
    scenario = load_scenario(write_scenario(tmp_path, text))
    model = DemandModel.load(model_file_for_run(scenario))
    assert model.dates == [MONDAY] and model.learning["network"] == "block.net.xml.gz"
    assert model.r_mean[0].tolist() == [[1.0, 1.0]] * 24  # z's pickups are off the network
    assert model.pd[0].tolist() == [[0.5, 0.5]] * 24
    assert model.C[0, ::6].tolist() == [[[0.0, 1.0], [1.0, 0.0]]] * 24
