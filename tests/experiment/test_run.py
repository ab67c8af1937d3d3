"""Whole runs through the command line: the smoke scenario, determinism, failures, outputs."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from rhcsumo.experiment.batch import new_invocation_folder
from rhcsumo.output.summary import WALL_CLOCK_KEYS
from rhcsumo.sim.files import parse_tripinfo
from tests.conftest import MINIMAL, SMOKE, run_cli, write_scenario

pytestmark = pytest.mark.slow  # every test here runs SUMO or a whole scenario

METRICS = [
    "idle_km",
    "vacant_km",
    "to_pickup_km",
    "occupied_km",
    "idle_km_per_taxi",
    "requests_total",
    "requests_served",
    "requests_unserved",
    "requests_abandoned",
    "wait_mean_s",
    "wait_median_s",
    "wait_p95_s",
    "mismatch_mean",
    "mean_speed_mps",
    "time_loss_total_h",
    "teleports",
    "wall_time_s",
    "real_time_factor",
]
RUN_FILES = [
    "scenario.yaml",
    "manifest.json",
    "steps.parquet",
    "slots.parquet",
    "requests.parquet",
    "taxis.parquet",
    "summary.json",
    "run.log",
]


def run_minimal(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    """Run the minimal scenario into ``tmp_path`` with the given ``--set`` overrides."""
    path = write_scenario(tmp_path, MINIMAL)
    sets = [arg for value in (f"output.folder={tmp_path}", *overrides) for arg in ("--set", value)]
    return run_cli("run", str(path), "--no-progress", *sets)


def _folder_from(stdout: str) -> Path:
    line = next(x for x in stdout.splitlines() if x.startswith("results: "))
    return Path(line.removeprefix("results: "))


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("smoke")
    done = run_cli("run", str(SMOKE), "--no-progress", "--set", f"output.folder={out}")
    assert done.returncode == 0, done.stderr + done.stdout
    assert "| idle km (empty) |" in done.stdout
    return _folder_from(done.stdout)


def test_smoke_scenario_writes_every_metric_for_both_dispatchers(smoke_run: Path) -> None:
    for label in ("nearest", "sumo-greedy"):
        run = smoke_run / label
        for name in RUN_FILES:
            assert (run / name).is_file(), name
        summary = json.loads((run / "summary.json").read_text())
        assert summary["status"] == "completed"
        for key in METRICS:
            assert summary[key] is not None, key
        assert summary["requests_total"] > 500
        assert summary["requests_served"] > 0.7 * summary["requests_total"]
        assert 0 <= summary["mismatch_mean"] <= 2
        assert summary["idle_km"] > 0 and summary["occupied_km"] > 0
        assert summary["mean_speed_mps"] > 1
    assert (smoke_run / "comparison.md").is_file() and (smoke_run / "comparison.csv").is_file()
    png = (smoke_run / "comparison.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20_000


def test_both_dispatchers_see_identical_demand(smoke_run: Path) -> None:
    cols = ["request_id", "time_s", "origin_edge", "destination_edge"]
    a = pd.read_parquet(smoke_run / "nearest" / "requests.parquet")[cols]
    b = pd.read_parquet(smoke_run / "sumo-greedy" / "requests.parquet")[cols]
    pd.testing.assert_frame_equal(a, b)
    start_a = pd.read_parquet(smoke_run / "nearest" / "taxis.parquet")["start_edge"]
    start_b = pd.read_parquet(smoke_run / "sumo-greedy" / "taxis.parquet")["start_edge"]
    pd.testing.assert_series_equal(start_a, start_b)


def test_run_invariants(smoke_run: Path) -> None:
    for label in ("nearest", "sumo-greedy"):
        run = smoke_run / label
        summary = json.loads((run / "summary.json").read_text())
        requests = pd.read_parquet(run / "requests.parquet")
        taxis = pd.read_parquet(run / "taxis.parquet")
        # every request is served or counted as unserved
        assert summary["requests_served"] + summary["requests_unserved"] == len(requests)
        served = requests[requests["outcome"].isin(["onboard", "delivered"])]
        assert (served["wait_s"] >= 0).all()
        assert (
            requests.loc[requests["outcome"] == "delivered", "dropoff_s"]
            > requests.loc[requests["outcome"] == "delivered", "pickup_s"]
        ).all()
        # distances add up, and the occupied part matches SUMO's taxi device statistics
        assert taxis["idle_km"].sum() == pytest.approx(summary["idle_km"])
        assert summary["occupied_km"] == pytest.approx(summary["occupied_km_sumo"], rel=1e-3)
        # waits agree with SUMO's own: SUMO also counts the boarding time (pickup_duration_s 10 s)
        rides = parse_tripinfo(run / "tripinfo.xml")["rides"]
        sumo_wait = served["request_id"].map({k: v["waiting_time_s"] for k, v in rides.items()})
        assert (sumo_wait - served["wait_s"]).median() == pytest.approx(9.0, abs=1.5)
        # the steps table is monotone in its running totals
        steps = pd.read_parquet(run / "steps.parquet")
        assert steps["served_total"].is_monotonic_increasing
        assert steps["idle_km_total"].is_monotonic_increasing
        assert (steps[["vacant", "to_pickup", "occupied", "not_inserted"]].sum(axis=1) == 30).all()


def test_same_scenario_and_seed_give_identical_outputs(tmp_path: Path) -> None:
    args = ["--no-progress", "--set", "simulation.end_s=900", "--set", f"output.folder={tmp_path}"]
    first = run_cli("run", str(SMOKE), *args)
    second = run_cli("run", str(SMOKE), *args)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    a, b = _folder_from(first.stdout), _folder_from(second.stdout)
    assert a != b  # a second invocation never overwrites the first
    for label in ("nearest", "sumo-greedy"):
        for table in ("steps", "slots", "requests", "taxis"):
            pa, pb = a / label / f"{table}.parquet", b / label / f"{table}.parquet"
            pd.testing.assert_frame_equal(pd.read_parquet(pa), pd.read_parquet(pb))
            assert pa.read_bytes() == pb.read_bytes()
        sa = json.loads((a / label / "summary.json").read_text())
        sb = json.loads((b / label / "summary.json").read_text())
        for key in WALL_CLOCK_KEYS:
            sa.pop(key, None), sb.pop(key, None)
        assert sa == sb


def test_different_seed_gives_different_demand(tmp_path: Path) -> None:
    args = [
        "--no-progress",
        "--set",
        "simulation.end_s=300",
        "--set",
        f"output.folder={tmp_path}",
        "--set",
        "dispatchers=[{kind: nearest}]",
    ]
    a = _folder_from(run_cli("run", str(SMOKE), *args).stdout)
    b = _folder_from(run_cli("run", str(SMOKE), *args, "--set", "simulation.seed=8").stdout)
    ra = pd.read_parquet(a / "nearest" / "requests.parquet")
    rb = pd.read_parquet(b / "nearest" / "requests.parquet")
    assert not ra["time_s"].equals(rb["time_s"])


def test_validate_command(tmp_path: Path) -> None:
    done = run_cli("validate", str(SMOKE))
    assert done.returncode == 0
    assert "valid scenario 'grid-smoke'" in done.stdout
    bad = write_scenario(tmp_path, MINIMAL + "colour: red\n")
    done = run_cli("validate", str(bad))
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert "colour: unknown key" in done.stderr
    assert "Traceback" not in done.stderr


def test_an_option_sumo_refuses_is_an_input_error_before_any_run(tmp_path: Path) -> None:
    done = run_minimal(tmp_path, "simulation.sumo_options=['--no-such-option']")
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("error: ") and "simulation.sumo_options" in line
    assert "'no-such-option'" in line
    assert not list(tmp_path.glob("**/summary.json"))  # no run started


def test_generated_network_runs(tmp_path: Path) -> None:
    text = MINIMAL.replace(
        "network: {path: " + str(SMOKE.parents[1] / "networks/grid/grid.net.xml.gz") + "}",
        "network: {generator: {junctions_x: 3, junctions_y: 3, block_length_m: 150}}",
    )
    path = write_scenario(tmp_path, text + f"output: {{folder: {tmp_path}}}\n")
    done = run_cli("run", str(path), "--no-progress", "--set", "simulation.end_s=300")
    assert done.returncode == 0, done.stderr
    folder = _folder_from(done.stdout)
    assert (folder / "network.net.xml.gz").is_file()
    summary = json.loads((folder / "nearest" / "summary.json").read_text())
    assert summary["status"] == "completed"


def test_invocation_folders_are_never_reused(tmp_path: Path) -> None:
    from datetime import UTC, datetime

    now = datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)
    first = new_invocation_folder(tmp_path, "s", now)
    (first / "keep.txt").write_text("x")
    second = new_invocation_folder(tmp_path, "s", now)
    assert first.name == "20260102T030405Z" and second.name == "20260102T030405Z-2"
    assert (first / "keep.txt").read_text() == "x"


def test_a_scenario_without_requests_runs_and_reports_undefined_metrics_as_null(
    tmp_path: Path,
) -> None:
    done = run_minimal(tmp_path, "demand.rate_per_region_per_hour=0", "simulation.end_s=120")
    assert done.returncode == 0, done.stderr
    summary = json.loads((_folder_from(done.stdout) / "nearest" / "summary.json").read_text())
    assert summary["requests_total"] == 0
    assert summary["wait_mean_s"] is None and summary["mismatch_mean"] is None
    assert summary["idle_km"] >= 0
