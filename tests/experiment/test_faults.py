"""Faults: the solver failing in each way, SUMO failing mid-run, teleports, interruption, and
reproducibility (the same scenario and seed give the same tables). Each run is a real, small
SUMO run on the generated grid, in a process of its own."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from rhcsumo.output.summary import WALL_CLOCK_KEYS
from tests.conftest import (
    GRID_RHC,
    in_fresh_process,
    run_cli,
    start_cli,
    wait_for,
    write_scenario,
)

pytestmark = pytest.mark.slow  # every test here runs SUMO or a whole scenario


def _run(tmp_path: Path, text: str, *args: str) -> tuple[subprocess.CompletedProcess, Path]:
    scenario = write_scenario(tmp_path, text + f"output: {{folder: {tmp_path / 'out'}}}\n")
    done = run_cli("run", str(scenario), "--no-progress", *args)
    return done, next((tmp_path / "out").glob("*/*"))


# ----------------------------------------------------------------------------- the solver


def test_an_alpha_too_short_for_any_move_keeps_every_taxi_and_the_run_completes(tmp_path: Path):
    # alpha of 1 m: a taxi can reach no other region's station (unless one lies within 1 m of
    # it, at a border); staying costs nothing (its station in its own region is where it is),
    # so the LP is feasible; its relaxed X^1 keeps every taxi within alpha (the paper's rounding
    # may still send one farther: a mix of stations on opposite sides is 0 m from the taxi)
    done, folder = _run(tmp_path, GRID_RHC.replace("alpha_m: 3000", "alpha_m: 1"))
    assert done.returncode == 0, done.stderr
    log = (folder / "rhc" / "run.log").read_text()
    assert "shorter than any move between region stations" in log
    s = json.loads((folder / "rhc" / "summary.json").read_text())
    assert s["status"] == "completed" and s["rhc_steps"] >= 4
    assert s["rhc_failed"] == 0 and s["rhc_solved"] == s["rhc_steps"] - s["rhc_skipped"]
    assert s["rhc_moved_total"] <= 2 and s["repositions_ordered"] == s["rhc_moved_total"]
    assert s["vacant_km"] < 1.0 and s["requests_served"] > 0  # matching went on
    steps = pd.read_parquet(folder / "rhc" / "rhc_steps.parquet")
    solved = steps[steps["status"] == "solved"]
    assert (solved["J_D1_km"] <= solved["N"] * 0.001 + 1e-6).all()  # relaxed: each <= alpha


def test_a_numerical_failure_falls_back_and_is_counted(tmp_path: Path):
    from tests.sumo_checks import numerical_failure_experiment

    scenario = write_scenario(tmp_path, GRID_RHC)
    s = in_fresh_process(numerical_failure_experiment, scenario, tmp_path / "run")
    assert s["status"] == "completed" and s["rhc_steps"] >= 4
    assert s["rhc_failed_numerical"] == s["rhc_failed"] == s["rhc_steps"] >= 4
    assert s["rhc_failed_infeasible"] == 0 and s["requests_served"] > 0


def test_a_solve_over_its_time_budget_is_stopped_counted_and_ignored(tmp_path: Path):
    slow = GRID_RHC.replace("beta_per_km: 0.001", "beta_per_km: 0.001, time_budget_s: 1.0e-6")
    done, folder = _run(tmp_path, slow)
    assert done.returncode == 0, done.stderr
    s = json.loads((folder / "rhc" / "summary.json").read_text())
    assert s["status"] == "completed"
    assert s["rhc_slow"] == s["rhc_steps"] >= 4 and s["rhc_solved"] == s["rhc_failed"] == 0
    assert s["vacant_km"] < 1.0
    timings = pd.read_parquet(folder / "rhc" / "rhc_timings.parquet")
    assert len(timings) == s["rhc_steps"] and (timings["solve_s"] > 0).all()


def test_a_time_budget_longer_than_t2_is_refused(tmp_path: Path):
    from rhcsumo.cli import main

    scenario = write_scenario(
        tmp_path, GRID_RHC.replace("beta_per_km: 0.001", "beta_per_km: 0.001, time_budget_s: 301")
    )
    assert main(["validate", str(scenario)]) == 2


# ----------------------------------------------------------------------------- SUMO


def test_a_sumo_error_mid_run_fails_the_run_and_keeps_every_record(tmp_path: Path):
    from tests.sumo_checks import sumo_error_experiment

    scenario = write_scenario(tmp_path, GRID_RHC)
    s = in_fresh_process(sumo_error_experiment, scenario, tmp_path / "run", 620.0)
    assert s["status"] == "failed" and s["failed_in"] == "simulation"
    assert "SUMO failed at t=620: forced" in s["reason"]
    run = tmp_path / "run"
    steps = pd.read_parquet(run / "steps.parquet")
    assert len(steps) == 20 and steps["time_s"].max() == 600  # every 30 s up to the failure
    assert len(pd.read_parquet(run / "rhc_steps.parquet")) == 3  # at 0, 300 and 600 s
    assert (run / "requests.parquet").is_file() and (run / "manifest.json").is_file()
    assert s["requests_total"] > 0 and "idle_km" in s  # the metrics of what was recorded


def test_teleports_are_counted_by_reason(tmp_path: Path):
    jam = GRID_RHC.replace(
        "simulation: {end_s: 1200, seed: 3}",
        'simulation: {end_s: 600, seed: 3, sumo_options: ["--time-to-teleport", "2"]}',
    ).replace("size: 12, placement: per-region, per_region: [0, 0, 0, 12]", "size: 40")
    jam = jam.replace("[30, 0, 0, 0], destination: same-region", "200")
    jam = jam.replace("[{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]", "[{kind: nearest}]")
    done, folder = _run(tmp_path, jam)
    assert done.returncode == 0, done.stderr
    s = json.loads((folder / "nearest" / "summary.json").read_text())
    reasons = ["teleports_jam", "teleports_yield", "teleports_wrong_lane", "teleports_other"]
    assert s["teleports"] > 0 and sum(s[k] for k in reasons) == s["teleports"]
    assert s["teleports_jam"] > 0
    assert "stuck in a jam (gridlock)" in done.stdout  # in the comparison


FAILING = """
from rhcsumo.control.dispatcher import BaseDispatcher


class Failing(BaseDispatcher):
    def __init__(self, context, fail="no"):
        super().__init__(context)
        self.fail = fail

    def plan(self, *args, **kwargs):
        if self.fail == "raise":
            raise RuntimeError("this dispatcher fails on purpose")
        if self.fail == "exit":
            import sys

            sys.exit(0)
        return super().plan(*args, **kwargs)
"""


def test_a_failed_run_does_not_stop_the_other_runs_of_a_sweep(tmp_path: Path):
    (tmp_path / "failing.py").write_text(FAILING)
    base = GRID_RHC.replace(
        "[{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
        "[{kind: custom, name: f, class: failing.py:Failing}]",
    )
    write_scenario(tmp_path, base + f"output: {{folder: {tmp_path / 'out'}}}\n", "base.yaml")
    sweep = write_scenario(
        tmp_path,
        "base: base.yaml\naxes:\n  dispatchers.f.options.fail: [raise, exit, 'no']\n",
        "s.yaml",
    )
    done = run_cli("sweep", str(sweep), "--no-progress")
    assert done.returncode == 1
    assert "2 not completed" in done.stdout
    last = done.stdout.strip().splitlines()[-1]
    assert last.startswith("not completed: ") and "/f failed in simulation" in last
    table = pd.read_parquet(tmp_path / "out" / "s" / "results.parquet")
    assert table["status"].tolist() == ["failed", "failed", "completed"]
    assert table["failed_in"].iloc[0] == "simulation" and table["reason"].iloc[0]
    # each reason names the dispatcher, its call, what it raised and where
    raised, exited = table["reason"].iloc[0], table["reason"].iloc[1]
    assert raised.startswith("dispatcher f: plan at 30 s raised RuntimeError: this dispatcher")
    assert exited.startswith("dispatcher f: plan at 30 s raised SystemExit(0)")
    assert all(f"{tmp_path / 'failing.py'} line" in r for r in (raised, exited))
    markers = sorted(p.parent.name for p in (tmp_path / "out" / "s").glob("*/complete.json"))
    assert markers == [table["run_id"].iloc[2]]


def test_validate_names_a_dispatcher_module_that_exits_when_imported(tmp_path: Path):
    (tmp_path / "exits.py").write_text("import sys\nsys.exit(0)\n")
    base = GRID_RHC.replace(
        "[{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
        "[{kind: custom, name: f, class: exits.py:Exits}]",
    )
    scenario = write_scenario(tmp_path, base, "s.yaml")
    done = run_cli("validate", str(scenario))
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "exits.py failed: it called sys.exit(0)" in lines[0]


def test_a_sweep_checks_every_run_before_the_first_starts(tmp_path: Path):
    base = GRID_RHC.replace("[{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]", "[{kind: nearest}]")
    write_scenario(tmp_path, base + f"output: {{folder: {tmp_path / 'out'}}}\n", "base.yaml")
    cases = {
        # SUMO refuses an option of the second run
        'axes:\n  simulation.sumo_options: [[], ["--no-such-option"]]\n': "No option with the name",
        # the second run's grid leaves regions with demand but no edge
        "set:\n  demand.rate_per_region_per_hour: 30\n  fleet: {size: 12}\n"
        "axes:\n  regions.grid: [[2, 2], [20, 20]]\n": "has no taxi-usable edge",
    }
    for body, message in cases.items():
        sweep = write_scenario(tmp_path, f"base: base.yaml\n{body}", "s.yaml")
        started = time.monotonic()
        done = run_cli("sweep", str(sweep), "--no-progress")
        assert done.returncode == 2, done.stderr
        (line,) = done.stderr.strip().splitlines()
        assert line.startswith(f"error: {sweep} (run ") and message in line, line
        assert time.monotonic() - started < 60
        assert not list((tmp_path / "out").glob("s/*/*/summary.json"))  # no run started


# ----------------------------------------------------------------------------- interruption


def test_sigterm_during_a_run_writes_what_was_recorded_as_interrupted(tmp_path: Path):
    # ten simulated hours, interrupted a second after SUMO starts
    longer = GRID_RHC.replace("end_s: 1200", "end_s: 36000")
    scenario = write_scenario(tmp_path, longer + f"output: {{folder: {tmp_path / 'out'}}}\n")
    proc = start_cli("run", str(scenario), "--no-progress")
    # SUMO writes tripinfo.xml when it starts: from then on the loop records a row every 30 s
    assert wait_for(tmp_path, "out/*/*/rhc/tripinfo.xml")
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    run = next(tmp_path.glob("out/*/*/rhc"))
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "interrupted"
    steps = pd.read_parquet(run / "steps.parquet")
    assert 0 < len(steps) and steps["time_s"].max() < 36000


# ----------------------------------------------------------------------------- killed, unwritable

TWO_RUNS = GRID_RHC.replace("end_s: 1200", "end_s: 36000").replace(
    "[{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
    "[{kind: nearest, name: a}, {kind: nearest, name: b}]",
)


def _worker_of(parent: int, run_dir: Path) -> int:
    """The pid of the run process (a child of ``parent``) that writes ``run_dir``."""
    children = subprocess.run(
        ["pgrep", "-P", str(parent)], capture_output=True, text=True, check=False
    ).stdout.split()
    for pid in children:
        fds = Path(f"/proc/{pid}/fd")
        with contextlib.suppress(OSError):
            if any(str(run_dir) in os.readlink(fd) for fd in fds.iterdir()):
                return int(pid)
    raise AssertionError(f"no run process of {parent} writes {run_dir}")


def test_a_run_process_killed_outright_leaves_its_scenario_manifest_and_why(tmp_path: Path):
    scenario = write_scenario(tmp_path, TWO_RUNS + f"output: {{folder: {tmp_path / 'out'}}}\n")
    proc = start_cli("run", str(scenario), "--no-progress", "--jobs", "2")
    assert wait_for(tmp_path, "out/*/*/a/tripinfo.xml")
    run = next(tmp_path.glob("out/*/*/a"))
    os.kill(_worker_of(proc.pid, run), signal.SIGKILL)
    time.sleep(1.0)
    for other in tmp_path.glob("out/*/*/b"):  # end the other run too, gracefully
        os.kill(_worker_of(proc.pid, other), signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, (out, err)
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "failed" and s["failed_in"] == "process" and s["signal"] == "SIGKILL"
    assert s["reason"].startswith("run process killed by SIGKILL")
    assert (run / "scenario.yaml").is_file() and (run / "manifest.json").is_file()
    assert json.loads((run / "manifest.json").read_text())["scenario"] == "grid-rhc"
    assert (run.parent / "comparison.md").is_file()


def test_a_run_folder_that_becomes_a_file_fails_that_run_only(tmp_path: Path):
    short = TWO_RUNS.replace("end_s: 36000", "end_s: 1800")
    scenario = write_scenario(tmp_path, short + f"output: {{folder: {tmp_path / 'out'}}}\n")
    proc = start_cli("run", str(scenario), "--no-progress", "--jobs", "1")
    assert wait_for(tmp_path, "out/*/*/a/tripinfo.xml")
    run = next(tmp_path.glob("out/*/*/a"))
    shutil.rmtree(run)
    run.write_text("in the way")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, (out, err)
    assert "Traceback" not in err
    comparison = (run.parent / "comparison.md").read_text()
    header, _, status = comparison.splitlines()[:3]
    assert header == "| metric | a | b |" and status == "| status | failed | completed |"
    b = json.loads((run.parent / "b" / "summary.json").read_text())
    assert b["status"] == "completed"
    assert "a:" in out and "could not be written" in out


# ----------------------------------------------------------------------------- reproducibility

DETERMINISTIC = ("steps", "slots", "requests", "taxis", "rhc_steps")


def test_the_same_scenario_and_seed_give_identical_tables_and_summaries(tmp_path: Path):
    two = GRID_RHC.replace(
        "dispatchers: [{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
        "dispatchers: [{kind: nearest}, {kind: rhc, alpha_m: 3000, beta_per_km: 0.001}]",
    )
    scenario = write_scenario(tmp_path, two + f"output: {{folder: {tmp_path / 'out'}}}\n")
    for _ in range(2):
        done = run_cli("run", str(scenario), "--no-progress", "-j", "2")
        assert done.returncode == 0, done.stderr
    first, second = sorted((tmp_path / "out" / "grid-rhc").iterdir())
    for label in ("nearest", "rhc"):
        a, b = first / label, second / label
        for name in DETERMINISTIC:
            if (a / f"{name}.parquet").is_file():
                same = (a / f"{name}.parquet").read_bytes() == (b / f"{name}.parquet").read_bytes()
                assert same, f"{label}/{name}.parquet differs"
        sa, sb = (json.loads((x / "summary.json").read_text()) for x in (a, b))
        for key in WALL_CLOCK_KEYS:
            sa.pop(key, None), sb.pop(key, None)
        assert sa == sb
        ma, mb = (json.loads((x / "manifest.json").read_text()) for x in (a, b))
        assert ma["scenario_sha256"] == mb["scenario_sha256"] and ma["seed"] == 3
        assert ma["inputs"]["network"]["sha256"] == mb["inputs"]["network"]["sha256"]
        routes = [(r["sha256"], r["bytes"]) for r in ma["inputs"]["routes"]]
        assert routes == [(r["sha256"], r["bytes"]) for r in mb["inputs"]["routes"]]
        assert ma["packages"]["eclipse-sumo"] == "1.28.0" and ma["sumo_command"]
    assert (first / "rhc" / "resources.parquet").is_file()


def test_another_seed_gives_other_tables(tmp_path: Path):
    requests = []
    for seed in (3, 4):
        (tmp_path / str(seed)).mkdir()
        done, folder = _run(tmp_path / str(seed), GRID_RHC.replace("seed: 3", f"seed: {seed}"))
        assert done.returncode == 0, done.stderr
        requests.append((folder / "rhc" / "requests.parquet").read_bytes())
    assert requests[0] != requests[1]


def test_a_swallowed_interrupt_stops_the_run_at_the_next_progress_report(monkeypatch):
    import io

    from rhcsumo.experiment import worker

    monkeypatch.setattr(worker, "_interrupted", False)
    stream = io.StringIO()
    progress = worker._progress_writer(stream)
    progress(60.0)
    assert stream.getvalue() == "60\n"
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        # a finalizer that swallows what the signal raised where it arrived
        with contextlib.suppress(KeyboardInterrupt):
            worker._interrupt(signal.SIGINT, None)
        with pytest.raises(KeyboardInterrupt):
            progress(120.0)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    assert stream.getvalue() == "60\n"


def test_an_interrupt_swallowed_in_the_command_still_stops_its_runs(tmp_path, monkeypatch):
    """The command's signal handler also sets a flag; the executor's loop raises on it, and
    interrupts the run in flight (which records what it had)."""
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.experiment.executors import SIGNALLED, LocalExecutor, Task
    from tests.conftest import GRID_NET, MINIMAL

    longer = MINIMAL.replace("end_s: 600", "end_s: 86400")
    scenario = load_scenario(write_scenario(tmp_path, longer))
    task = Task("t/nearest", scenario.resolved(), "nearest", str(GRID_NET), tmp_path / "run")
    done: list[dict] = []
    progress: list[float] = []

    def on_progress(key: str, elapsed: float) -> None:
        progress.append(elapsed)
        if elapsed >= 120:  # the run is simulating: a signal arrives and is swallowed
            SIGNALLED.set()

    try:
        with pytest.raises(KeyboardInterrupt):
            LocalExecutor(1).run([task], on_progress, lambda t, s: done.append(s))
    finally:
        SIGNALLED.clear()
    assert [s["status"] for s in done] == ["interrupted"]
    assert max(progress) < 86400
