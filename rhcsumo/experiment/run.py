"""One run: one dispatcher of a scenario, SUMO in the loop, written to its own folder.

Files of a run folder: ``scenario.yaml`` (resolved), ``manifest.json``, ``steps.parquet`` (a row
per matching tick), ``slots.parquet`` (a row per dispatch slot and region), ``requests.parquet``
(a row per request), ``taxis.parquet`` (a row per taxi), for RHC ``rhc_steps.parquet`` (a row
per RHC step), ``summary.json``, ``run.log``, and SUMO's own ``sumo.log`` and ``tripinfo.xml``.
These are the same for the same scenario and seed; the wall-clock records are kept apart:
``resources.parquet`` (memory and wall time every ``simulation.progress_interval_s``), for RHC
``rhc_timings.parquet`` (each solve's wall time), and the summary's keys in
:data:`rhcsumo.output.summary.WALL_CLOCK_KEYS`.

The run reads as its stages: inputs (:mod:`~rhcsumo.experiment.inputs`), the dispatcher
(:mod:`~rhcsumo.control.registry`), SUMO's files (:mod:`~rhcsumo.sim.files`), the loop
(:mod:`~rhcsumo.control.loop`) with its recorder (:mod:`~rhcsumo.output.recorder`), and the
run folder (:mod:`~rhcsumo.output.rundir`).
"""

from __future__ import annotations

import logging
import math
import resource
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.scenario import Scenario
from rhcsumo.control.clock import Clock
from rhcsumo.control.dispatcher import Dispatcher
from rhcsumo.control.fleet import FleetSchedule, schedule_summary
from rhcsumo.control.guarded import guarded_call
from rhcsumo.control.loop import Controller
from rhcsumo.control.registry import make_dispatcher
from rhcsumo.errors import DispatcherError, RhcsumoError, TracesMissingError
from rhcsumo.experiment.inputs import RunInputs, for_dispatcher, prepare_inputs
from rhcsumo.files import write_json, write_parquet
from rhcsumo.network.road import load_network
from rhcsumo.output.manifest import build_manifest
from rhcsumo.output.recorder import Recorder
from rhcsumo.output.rundir import RunLog, redirect_console, write_tables
from rhcsumo.sim.adapter import SumoAdapter
from rhcsumo.sim.files import sumo_command, teleport_counts, write_fleet_routes

log = logging.getLogger("rhcsumo")


class _Run:
    """What a run has built so far, for the summary written on every exit path."""

    def __init__(self, dispatch_period_s: float) -> None:
        self.dispatch_period_s = dispatch_period_s
        self.stage = "inputs"  # then "simulation": where a failure happened (failed_in)
        self.command: list[str] = []  # the SUMO command, once it is known
        self.inputs: RunInputs | None = None
        self.dispatcher: Dispatcher | None = None
        self.recorder: Recorder | None = None
        self.sim: SumoAdapter | None = None
        self.schedule: FleetSchedule | None = None


def run_dispatcher(
    scenario: Scenario,
    label: str,
    network_file: Path,
    run_dir: Path,
    progress: Callable[[float], None] | None = None,
    capture_console: bool = False,
) -> dict[str, Any]:
    """Run one dispatcher of a scenario into ``run_dir`` (which must not exist); return the summary.

    With ``capture_console`` (for a run process of its own) SUMO's console messages, which
    libsumo writes straight to the process's stdout and stderr, go to ``console.log`` instead.

    A failure inside the run does not raise: the summary says ``status: failed`` and why, and
    every table recorded up to the failure is written; a dispatcher that needs the traces when
    they are missing is ``status: skipped``, with what is missing and how to get it. Ctrl-C
    writes what was recorded with ``status: interrupted`` and re-raises.
    """
    run_dir = run_dir.resolve()
    network_file = Path(network_file).resolve()
    run_dir.mkdir(parents=True, exist_ok=False)
    if capture_console:
        redirect_console(run_dir / "console.log")
    cfg = next(d for d in scenario.dispatchers if dispatcher_label(d) == label)
    started_at = datetime.now(UTC)
    wall_start = time.perf_counter()
    (run_dir / "scenario.yaml").write_text(
        yaml.safe_dump(scenario.resolved(), sort_keys=False), encoding="utf-8"
    )
    # at once, so that a run process killed outright leaves it (the end rewrites it with the
    # SUMO command)
    write_json(run_dir / "manifest.json", build_manifest(scenario, network_file, [], started_at))
    summary: dict[str, Any] = {
        "dispatcher": label,
        "kind": cfg.kind,
        "scenario": scenario.name,
        "seed": scenario.simulation.seed,
    }
    run = _Run(scenario.dispatch.period_s)
    status, reason = "completed", ""
    with RunLog(run_dir / "run.log"):
        try:
            log.info("run %s of scenario %s in %s", label, scenario.name, run_dir)
            if cfg.kind == "historical":
                summary.update(_historical_run(scenario, network_file, run_dir))
                raise _NoSimulation
            _simulate(scenario, cfg, network_file, run_dir, run, summary, progress)
        except _NoSimulation:
            pass
        except KeyboardInterrupt:
            status, reason = "interrupted", "interrupted by the user"
            log.warning("run interrupted")
        except TracesMissingError as exc:  # this dispatcher needs the traces, which are missing
            status, reason = "skipped", str(exc)
            log.warning("run skipped: %s", exc)
        except RhcsumoError as exc:
            status, reason = "failed", str(exc)
            # a dispatcher's own code: its traceback, for its author
            log.error("run failed: %s", exc, exc_info=isinstance(exc, DispatcherError))
        except Exception as exc:
            status, reason = "failed", f"{type(exc).__name__}: {exc}"
            log.exception("run failed with an unexpected error")
        finally:
            if status == "failed":
                summary["failed_in"] = run.stage
            summary.update(_finish(run_dir, run, status, reason))
            wall = time.perf_counter() - wall_start
            summary.update(
                {
                    "wall_time_s": wall,
                    "real_time_factor": scenario.simulation.duration_s / wall if wall else math.nan,
                    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                    "started_at": started_at.isoformat(timespec="seconds"),
                    "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
                }
            )
            write_json(
                run_dir / "manifest.json",
                build_manifest(scenario, network_file, run.command, started_at),
            )
            write_json(run_dir / "summary.json", summary)
            log.info("run %s %s in %.1f s", label, status, wall)
    if status == "interrupted":
        raise KeyboardInterrupt
    return summary


class _NoSimulation(Exception):
    """A run that is computed without SUMO (``historical``) ends its try block with this."""


def _simulate(
    scenario: Scenario,
    cfg: Any,
    network_file: Path,
    run_dir: Path,
    run: _Run,
    summary: dict[str, Any],
    progress: Callable[[float], None] | None,
) -> None:
    """Inputs, dispatcher, SUMO's files, then the loop."""
    scenario = for_dispatcher(scenario, dispatcher_label(cfg))
    network_file = _plant_network(scenario, network_file, run_dir)
    inputs = prepare_inputs(scenario, network_file)
    run.inputs = inputs
    log.info(
        "%d requests, %d taxis, %d regions, %d taxi-usable edges",
        len(inputs.requests),
        len(inputs.taxi_ids),
        inputs.partition.n,
        inputs.network.n_edges,
    )
    dispatcher = make_dispatcher(cfg, scenario, inputs)
    run.dispatcher = dispatcher
    run.stage = "simulation"
    sim_cfg, fleet = scenario.simulation, scenario.fleet
    fleet_file = run_dir / "fleet.rou.xml"
    write_fleet_routes(
        fleet_file,
        inputs.taxi_ids,
        inputs.start_edges,
        inputs.depart_s,
        fleet.person_capacity,
        fleet.pickup_duration_s,
        fleet.dropoff_duration_s,
        getattr(dispatcher, "idle_algorithm", "stop"),
        scenario.vehicle_types.taxi.sumo_attributes(),
    )
    background = _background_routes(scenario, network_file, run_dir, inputs.background_weights)
    summary["background_vehicles_planned"] = background.vehicles if background else 0
    summary["background_trips_dropped"] = background.dropped if background else 0
    run.command = sumo_command(
        network_file,
        [fleet_file, *([background.path] if background else [])],
        sim_cfg.seed,
        sim_cfg.begin_s,
        sim_cfg.end_s,
        sim_cfg.step_length_s,
        run_dir,
        [
            *guarded_call(dispatcher, "sumo_options()", getattr(dispatcher, "sumo_options", list)),
            *sim_cfg.sumo_options,
        ],
        gui=sim_cfg.gui,
        model=sim_cfg.model,
    )
    with SumoAdapter(run.command, inputs.taxi_ids) as sim:
        run.sim = sim
        run.recorder = Recorder(inputs.requests, inputs.taxi_ids, inputs.start_edges)
        run.schedule = _schedule(inputs, sim_cfg.step_length_s)
        controller = Controller(
            clock_of(scenario),
            inputs.requests,
            inputs.partition,
            scenario.demand.max_wait_s,
            dispatcher,
            sim,
            run.recorder,
            run.schedule,
            forecast=inputs.forecast,
            intercept_repositioning=scenario.dispatch.intercept_repositioning,
            edge_xy=dict(zip(inputs.network.edge_ids, inputs.network.edge_mid_xy, strict=True)),
            edge_length_m=dict(
                zip(inputs.network.edge_ids, inputs.network.edge_length_m.tolist(), strict=True)
            ),
        )
        controller.run(progress)


def _plant_network(scenario: Scenario, network_file: Path, run_dir: Path) -> Path:
    """The network with the scenario's corrections (``network.speed_limits``,
    ``network.all_way_stops``, ``network.tls_cycle_s``), cached beside the learned models."""
    from rhcsumo.network.patched import patched_network

    net = scenario.network
    cache = scenario.history.cache_dir or run_dir
    return patched_network(
        network_file,
        net.speed_limits or "none",
        net.all_way_stops or "none",
        cache,
        net.tls_cycle_s,
    )


def _schedule(inputs: RunInputs, step_length_s: float) -> FleetSchedule | None:
    """The fleet's schedule when it follows the traces (None for a fleet placed at the start)."""
    if inputs.trace_fleet is None:
        return None
    requests = inputs.requests
    outside = (
        set(requests.loc[requests["dropoff_outside"].to_numpy(bool), "request_id"])
        if "dropoff_outside" in requests
        else set()
    )
    net = inputs.network
    return FleetSchedule(
        inputs.trace_fleet, inputs.taxi_ids, net.edge_ids, net.edge_length_m, outside, step_length_s
    )


def clock_of(scenario: Scenario) -> Clock:
    """The loop's clock for a scenario's simulation and dispatch sections."""
    sim, dispatch = scenario.simulation, scenario.dispatch
    return Clock(
        sim.begin_s,
        sim.end_s,
        sim.step_length_s,
        dispatch.matching_period_s,
        dispatch.period_s,
        sim.progress_interval_s,
    )


def _finish(run_dir: Path, run: _Run, status: str, reason: str) -> dict[str, Any]:
    """Write the tables recorded so far and compute the metrics that exist; a failure while
    doing so is logged and named in the summary, which is written all the same."""
    out: dict[str, Any] = {"status": status}
    if reason:
        out["reason"] = reason
    if run.recorder is None or run.inputs is None or run.sim is None:
        return out
    try:
        out.update(_results(run_dir, run))
    except Exception as exc:
        log.exception("writing the run's tables failed")
        out["tables_error"] = f"{type(exc).__name__}: {exc}"
    return out


def _dispatcher_extra(dispatcher: Any, name: str, out: dict[str, Any]) -> dict[str, Any]:
    """The dispatcher's own ``tables()`` or ``summary()`` (empty without one). If its code
    fails, the run's own tables and metrics are still written: the error goes to the log and
    to ``dispatcher_NAME_error`` in ``out``."""
    extra = getattr(dispatcher, name, None)
    if extra is None:
        return {}
    try:
        return dict(guarded_call(dispatcher, f"{name}()", extra))
    except DispatcherError as exc:
        log.error("%s", exc)
        out[f"dispatcher_{name}_error"] = str(exc)
        return {}


def _results(run_dir: Path, run: _Run) -> dict[str, Any]:
    """The run's tables, written, and the metrics computed from them."""
    out: dict[str, Any] = {}
    tables = run.recorder.tables(run.inputs.partition.n, run.dispatch_period_s)
    dispatcher = run.dispatcher
    tables.update(_dispatcher_extra(dispatcher, "tables", out))
    out.update(
        write_tables(
            run_dir,
            tables,
            len(run.inputs.taxi_ids),
            run.sim.teleports,
            run.recorder.refusals,
            "tripinfo" if "--mesosim" in (run.command or []) else "odometer",
            (run.recorder.moving.speed, run.inputs.traced_moving),
        )
    )
    out.update(_dispatcher_extra(dispatcher, "summary", out))
    out.update(schedule_summary(run.schedule))
    out.update(teleport_counts(run_dir / "sumo.log"))
    out["demand_source"] = run.inputs.demand_source
    out.update({f"inputs_{key}": value for key, value in run.inputs.counts.items()})
    return out


def _historical_run(scenario: Scenario, network_file: Path, run_dir: Path) -> dict[str, Any]:
    """The traces' own idle km and mismatch for the window and fleet (no SUMO); its tables go to
    ``slots.parquet`` and ``idle_by_hour.parquet``."""
    from rhcsumo.demand import history
    from rhcsumo.demand.learning import build_partition
    from rhcsumo.demand.traces import load_traces
    from rhcsumo.experiment.historical import historical_window
    from rhcsumo.experiment.inputs import load_checked_model, measuring_forecast, with_network_box
    from rhcsumo.network.geo import GeoNetwork

    cfg, demand, sim = scenario.history, scenario.demand, scenario.simulation
    geo = GeoNetwork(load_network(network_file))
    traces = load_traces(cfg.traces, taxis=cfg.taxis, area=tuple(cfg.area), cache_dir=cfg.cache_dir)
    records = traces.records
    events = history.events(records)
    regions_scenario = with_network_box(scenario, geo)
    lonlat = build_partition(regions_scenario, events[events["kind"] == "pickup"])
    forecast = measuring_forecast(
        lambda: load_checked_model(regions_scenario, lonlat),
        demand.date,
        scenario.dispatch.period_s,
    )
    window = historical_window(
        records,
        history.trips(records, cfg.gap_s),
        geo,
        lonlat,
        demand.date,
        sim.begin_s,
        sim.end_s,
        scenario.dispatch.period_s,
        cfg.gap_s,
        demand.max_snap_m,
        matching_period_s=scenario.dispatch.matching_period_s,
        forecast=forecast,
    )
    write_parquet(run_dir / "slots.parquet", window.slots)
    write_parquet(run_dir / "idle_by_hour.parquet", window.idle_by_hour)
    return {**window.summary, **{f"inputs_{k}": v for k, v in window.counts.items()}}


def _background_routes(
    scenario: Scenario, network_file: Path, run_dir: Path, weights: Any = None
) -> Any:
    """The run's background cars (None when ``background.scale`` is 0), from the seed; with
    ``weights`` (edge ids, weights) they start and end where the traced cabs drove."""
    from rhcsumo.demand.background import WEEKDAY_PROFILE, write_background_routes

    cfg, sim = scenario.background, scenario.simulation
    routes = write_background_routes(
        network_file,
        run_dir,
        sim.begin_s,
        sim.end_s,
        cfg.vehicles_per_hour,
        cfg.profile or WEEKDAY_PROFILE,
        cfg.scale,
        sim.seed,
        cfg.min_distance_m,
        scenario.vehicle_types.background.sumo_attributes(),
        weights,
    )
    if routes is not None:
        log.info(
            "background: %d cars (%d trips could not be routed) in %.1f s",
            routes.vehicles,
            routes.dropped,
            routes.elapsed_s,
        )
    return routes
