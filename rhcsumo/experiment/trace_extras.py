"""What a run takes from the traces beyond its requests and fleet: which dispatchers cannot
run without them, trace-cruise's vacant motion, the traced cabs' moving speeds (the plant
check's reference) and the weights of background cars that drive where the cabs drove
(``background.routes: traced``)."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.errors import TracesMissingError

log = logging.getLogger(__name__)

NEEDS_TRACES = ("historical", "rhc-oracle", "trace-cruise")


def traces_missing(scenario: Any) -> str | None:
    """Why the scenario's traces cannot be read (missing folder, no trace file), or None when
    they are there or the scenario does not replay them."""
    if scenario.demand.kind != "trace":
        return None
    from rhcsumo.demand.traces import find_trace_files

    try:
        find_trace_files(scenario.history.traces, scenario.history.taxis)
    except TracesMissingError as exc:
        return str(exc)
    return None


def runnable_dispatchers(scenario: Any) -> tuple[Any, dict[str, str]]:
    """The scenario less the dispatchers of NEEDS_TRACES if the traces are missing, and why."""
    missing = traces_missing(scenario)
    if missing is None:
        return scenario, {}
    skipped = {
        dispatcher_label(d): f"{d.kind} needs the traces: {missing}"
        for d in scenario.dispatchers
        if d.kind in NEEDS_TRACES
    }
    kept = [d for d in scenario.dispatchers if dispatcher_label(d) not in skipped]
    return scenario.model_copy(update={"dispatchers": kept}), skipped


def trace_extras(scenario: Any, traces: Any, geo: Any, partition: Any) -> dict[str, Any]:
    """The :class:`~rhcsumo.experiment.inputs.RunInputs` fields that come from the traces
    (``traces`` None: the defaults, with a warning where the scenario asked for them)."""
    background = scenario.background
    traced_background = background.routes == "traced" and background.scale > 0
    if traces is None:
        if traced_background:
            log.warning("no traces for background.routes traced: the background cars are uniform")
        return {}
    from rhcsumo.demand.vacant_motion import motions_for_run

    records = traces.records
    return {
        "vacant_motion": motions_for_run(scenario, records, geo, partition),
        "traced_moving": traced_moving(scenario, records, geo),
        "background_weights": background_weights(scenario, records, geo)
        if traced_background
        else None,
    }


def background_weights(scenario: Any, records: Any, geo: Any) -> tuple[list[str], np.ndarray]:
    """Edge ids and weights of background trips where the traced cabs drove."""
    from rhcsumo.demand.background_weights import edge_weights, traced_points

    sim, net = scenario.simulation, geo.network
    points = traced_points(
        records, geo.to_xy, geo.lonlat_bbox, scenario.demand.date, sim.begin_s, sim.end_s
    )
    log.info("background: trips weighted by %d traced cab records", len(points))
    return list(net.edge_ids), edge_weights(net.edge_mid_xy, net.edge_length_m, points)


def traced_moving(scenario: Any, records: Any, geo: Any) -> Any:
    """The traced cabs' moving speeds in the run's window inside the network's box
    (:func:`rhcsumo.output.plant.traced_moving_speed`)."""
    from rhcsumo.demand.replay import local_midnight
    from rhcsumo.output.plant import traced_moving_speed

    sim = scenario.simulation
    midnight = local_midnight(scenario.demand.date)
    time = records["time"].to_numpy()
    window = records[(time >= midnight + sim.begin_s) & (time <= midnight + sim.end_s)]
    inside = geo.in_boundary(np.column_stack([window["lon"], window["lat"]]))
    return traced_moving_speed(
        window, midnight, sim.begin_s, sim.end_s, inside, scenario.history.gap_s
    )
