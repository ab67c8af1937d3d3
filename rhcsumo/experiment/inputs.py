"""The inputs of a run, assembled before SUMO starts and identical for every dispatcher of a
scenario: the network, its regions, the requests, the fleet's placement and, for RHC
dispatchers, the forecast. Pure: everything is drawn from the scenario's seed.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.config.dispatchers import PLANNING_KINDS, RHC_KINDS, dispatcher_label
from rhcsumo.config.limits import MAX_REQUESTS
from rhcsumo.config.scenario import Scenario
from rhcsumo.demand.forecast import model_forecast, poisson_forecast, true_mobility
from rhcsumo.demand.synthetic import initial_taxi_edges, poisson_requests
from rhcsumo.errors import (
    ConfigError,
    NetworkError,
    RhcsumoError,
    TraceError,
    TracesMissingError,
    TraceWindowError,
)
from rhcsumo.network.geo import PlainNetwork, has_projection
from rhcsumo.network.regions import Partition
from rhcsumo.network.road import RoadNetwork, edges_by_region, load_network

log = logging.getLogger("rhcsumo")

# Named seed streams so that demand and fleet placement never share random numbers.
SEED_STREAM_DEMAND = 1
SEED_STREAM_FLEET = 2
SEED_STREAM_SCALE = 3  # which trips demand.scale copies


@dataclass(frozen=True)
class RunInputs:
    """Everything a run needs before SUMO starts; identical for every dispatcher of a scenario."""

    network: RoadNetwork
    partition: Partition  # regions of network x-y points
    requests: pd.DataFrame
    taxi_ids: list[str]
    start_edges: list[str]
    depart_s: list[float]
    demand_source: str = "poisson"
    counts: dict[str, int] = field(default_factory=dict)
    forecast: Any = None  # demand.forecast.Forecast when an RHC dispatcher runs
    true_C: np.ndarray | None = None  # the day's mobility matrices (rhc-oracle)
    region_edges: list[np.ndarray] = field(default_factory=list)
    trace_fleet: Any = None  # demand.fleet.TraceFleet: the fleet follows the traces
    samples: dict[str, list[str]] = field(default_factory=dict)  # of counts, a source's rows
    # from the traces (experiment/trace_extras.py): trace-cruise's vacant motion by name, the
    # cabs' output.plant.MovingSpeed, (edge ids, weights) of background.routes traced
    vacant_motion: dict[str, Any] = field(default_factory=dict)
    traced_moving: Any = None
    background_weights: tuple[list[str], np.ndarray] | None = None


def for_dispatcher(scenario: Scenario, label: str) -> Scenario:
    """The scenario with only one dispatcher: its inputs are the same requests and fleet (drawn
    from the seed), and only what that dispatcher needs besides (one dispatcher's missing input
    never fails another's run)."""
    kept = [d for d in scenario.dispatchers if dispatcher_label(d) == label]
    return scenario.model_copy(update={"dispatchers": kept})


def prepare_inputs(scenario: Scenario, network_file: Path) -> RunInputs:
    """Network, regions, requests and fleet placement, drawn from the scenario's seed (pure)."""
    try:
        network = load_network(network_file)
    except NetworkError as exc:
        if scenario.network.generator is None:
            raise
        # the generated file is a temporary one: name the key that made it
        text = str(exc).replace(str(network_file), "the network of network.generator")
        raise NetworkError(text) from None
    if scenario.demand.kind == "records" and not has_projection(network):
        return _plain_records_inputs(scenario, network)
    if scenario.demand.kind != "poisson":
        return _geo_inputs(scenario, network)
    if scenario.regions.kind != "grid":
        raise ConfigError(
            f"regions.{scenario.regions.kind} needs a geo-referenced network and demand.kind "
            "trace or model; Poisson demand splits the network with regions.grid"
        )
    partition = network.partition(scenario.regions.rows, scenario.regions.cols)
    region_edges = edges_by_region(network, partition)
    _warn_empty(region_edges)
    seed = scenario.simulation.seed
    demand = scenario.demand
    requests = poisson_requests(
        np.random.default_rng([seed, SEED_STREAM_DEMAND]),
        region_edges,
        network.edge_ids,
        network.edge_mid_xy,
        network.edge_length_m,
        demand.rates(partition.n),
        scenario.simulation.begin_s,
        scenario.simulation.end_s,
        demand.destination,
        demand.min_trip_distance_m,
    )
    inputs = _with_placed_fleet(scenario, network, partition, region_edges, requests, "poisson", {})
    forecast = poisson_forecast(
        demand.rates(partition.n), region_edges, demand.destination, int(scenario.dispatch.period_s)
    )
    return dataclasses.replace(inputs, forecast=forecast)


def _plain_records_inputs(scenario: Scenario, network: RoadNetwork) -> RunInputs:
    """A SUMO route file's requests on a network without a geo-projection, in x-y grid regions
    (as Poisson demand); zones, coordinates and a forecast over lon/lat regions are refused."""
    from rhcsumo.demand.sources.placement import source_requests

    demand, sim = scenario.demand, scenario.simulation
    fix = "use a network built from OpenStreetMap with build-network"
    if demand.source.format != "sumo-routes":
        raise ConfigError(
            f"demand.source format {demand.source.format} places requests by lon/lat or zone, "
            f"and network {network.path.name} has no geo-projection; {fix}, or a SUMO route file"
        )
    if scenario.regions.kind != "grid":
        raise ConfigError(
            f"regions.{scenario.regions.kind} is in lon/lat, and network {network.path.name} "
            f"has no geo-projection; split it with regions.grid, or {fix}"
        )
    planning = [d.kind for d in scenario.dispatchers if d.kind in PLANNING_KINDS]
    if planning:
        raise ConfigError(
            f"{', '.join(planning)} forecasts with a model learned over lon/lat regions, and "
            f"network {network.path.name} has no geo-projection; {fix}"
        )
    partition = network.partition(scenario.regions.rows, scenario.regions.cols)
    edge_region = partition.region_of(network.edge_mid_xy)  # as edges_by_region places them
    region_edges = [np.flatnonzero(edge_region == j) for j in range(partition.n)]
    _warn_empty(region_edges)
    window = source_requests(
        demand,
        np.random.default_rng([sim.seed, SEED_STREAM_DEMAND]),
        PlainNetwork(network),
        edge_region,
        sim.begin_s,
        sim.end_s,
    )
    window = _scaled(window, demand.scale, sim.seed)
    inputs = _with_placed_fleet(
        scenario, network, partition, region_edges, window.requests, "records", window.counts
    )
    return dataclasses.replace(inputs, samples=window.samples)


def load_checked_model(regions_scenario: Scenario, lonlat: Any) -> Any:
    from rhcsumo.demand.learning import model_file_for_run
    from rhcsumo.demand.model import DemandModel

    model_file = model_file_for_run(regions_scenario)
    model = DemandModel.load(model_file)
    check_model_regions(model, lonlat, model_file)
    return model


def measuring_forecast(load_model: Any, date: Any, period_s: float, scale: float = 1.0) -> Any:
    """The forecast a dispatcher without one is measured against (the plan's mismatch, the
    RHC's r^1), or None, with one log line, when the model cannot be had: a run never fails
    for a measurement."""
    try:
        forecast = model_forecast(load_model(), date, scale)
        forecast.check_period(period_s)
    except (RhcsumoError, ValueError, OSError) as exc:
        log.info("no forecast r^1 for the plan's mismatch: %s", exc)
        return None
    return forecast


def _rhc_kinds(scenario: Scenario) -> set[str]:
    return {d.kind for d in scenario.dispatchers if d.kind in RHC_KINDS}


def _warn_empty(region_edges: list[np.ndarray]) -> None:
    empty = [j for j, edges in enumerate(region_edges) if edges.size == 0]
    if empty:
        log.warning(
            "regions without any taxi-usable edge (no taxi or request will be there): %s",
            ", ".join(map(str, empty)),
        )


def _with_placed_fleet(
    scenario: Scenario,
    network: RoadNetwork,
    partition: Partition,
    region_edges: list[np.ndarray],
    requests: pd.DataFrame,
    source: str,
    counts: dict[str, int],
) -> RunInputs:
    """A fleet of ``fleet.size`` taxis placed uniformly or per region, all departing at begin."""
    fleet = scenario.fleet
    placement = "uniform" if fleet.placement == "trace" else fleet.placement
    start = initial_taxi_edges(
        np.random.default_rng([scenario.simulation.seed, SEED_STREAM_FLEET]),
        region_edges,
        fleet.size,
        placement,
        fleet.per_region,
    )
    return RunInputs(
        network=network,
        partition=partition,
        requests=requests,
        taxi_ids=[f"taxi{i:04d}" for i in range(fleet.size)],
        start_edges=[network.edge_ids[e] for e in start],
        depart_s=[float(scenario.simulation.begin_s)] * fleet.size,
        demand_source=source,
        counts=counts,
        region_edges=region_edges,
    )


def check_model_regions(model: Any, partition: Any, path: Path) -> None:
    """A learned model is only valid on the partition it was learned on."""
    if model.partition != partition.to_dict():
        raise ConfigError(
            f"{path}: the demand model was learned on other regions ({model.partition}) than "
            f"this run's ({partition.to_dict()}); learn it again with python -m rhcsumo "
            "learn-demand on this scenario"
        )


def with_network_box(scenario: Scenario, geo: Any) -> Scenario:
    """The scenario with ``regions.bbox`` filled in: the network's area unless it gives a box
    (learn-demand on a scenario with a network uses the same default)."""
    bbox = list(scenario.regions.bbox or geo.lonlat_bbox)
    return scenario.model_copy(
        update={"regions": scenario.regions.model_copy(update={"bbox": bbox})}
    )


def _scaled(window: Any, scale: float, seed: int) -> Any:
    """The window's requests times ``demand.scale`` (:func:`scale_requests`), within the limit."""
    if scale == 1.0:
        return window
    from rhcsumo.demand.replay import scale_requests

    scaled = scale_requests(
        window.requests, scale, np.random.default_rng([seed, SEED_STREAM_SCALE])
    )
    if len(scaled) > MAX_REQUESTS:
        raise ConfigError(
            f"demand.scale {scale:g} makes {len(scaled):,} requests of the window's "
            f"{len(window.requests):,}, more than the limit of {MAX_REQUESTS:,}; lower "
            "demand.scale or shorten the window"
        )
    return dataclasses.replace(
        window, requests=scaled, counts={**window.counts, "requests_scaled": len(scaled)}
    )


def _geo_inputs(scenario: Scenario, network: RoadNetwork) -> RunInputs:
    """Trace-driven (or learned-model) requests and fleet on a geo-referenced network."""
    from rhcsumo.demand import history
    from rhcsumo.demand.fleet import trace_fleet
    from rhcsumo.demand.learning import build_partition, model_file_for_run
    from rhcsumo.demand.model import DemandModel
    from rhcsumo.demand.replay import (
        check_window_covered,
        clock_text,
        model_requests,
        trace_requests,
    )
    from rhcsumo.demand.traces import load_traces
    from rhcsumo.experiment.trace_extras import trace_extras
    from rhcsumo.network.geo import GeoNetwork, XYRegions

    demand, cfg, sim = scenario.demand, scenario.history, scenario.simulation
    geo = GeoNetwork(network)
    traces = None
    trips = None
    if demand.kind == "trace":
        try:
            traces = load_traces(
                cfg.traces, taxis=cfg.taxis, area=tuple(cfg.area), cache_dir=cfg.cache_dir
            )
            trips = history.trips(traces.records, cfg.gap_s)
            # a window outside the traces falls back like missing traces do
            check_window_covered(trips, demand.date, sim.begin_s, sim.end_s)
        except (TracesMissingError, TraceWindowError) as exc:
            # missing, or nothing for the window: fall back; traces that cannot be read are an
            # error (a corrupt file is not missing traces)
            traces = None
            if demand.fallback == "error":
                raise
            log.warning(
                "traces unavailable (%s); drawing requests from the learned model %s instead "
                "(demand.fallback: model)",
                exc,
                scenario.model_path,
            )
    regions_scenario = with_network_box(scenario, geo)
    if traces is not None:
        records = traces.records
        events = history.events(records)
        pickups = events[events["kind"] == "pickup"]
        lonlat = build_partition(regions_scenario, pickups)
        edge_region = geo.edge_regions(lonlat)
        window = trace_requests(
            trips, geo, edge_region, demand.date, sim.begin_s, sim.end_s, demand.max_snap_m
        )
        window = _scaled(window, demand.scale, sim.seed)
        source = "trace"
    elif demand.kind == "records":
        from rhcsumo.demand.sources.placement import source_requests

        lonlat = build_partition(regions_scenario, pickups=None)
        edge_region = geo.edge_regions(lonlat)
        window = source_requests(
            demand,
            np.random.default_rng([sim.seed, SEED_STREAM_DEMAND]),
            geo,
            edge_region,
            sim.begin_s,
            sim.end_s,
        )
        window = _scaled(window, demand.scale, sim.seed)
        source = "records"
    else:
        model_file = model_file_for_run(regions_scenario)
        model = DemandModel.load(model_file)
        lonlat = model.regions()
        if scenario.regions.kind != "kmeans":  # k-means centres come with the model
            check_model_regions(model, build_partition(regions_scenario, pickups=None), model_file)
        edge_region = geo.edge_regions(lonlat)
        window = model_requests(
            np.random.default_rng([sim.seed, SEED_STREAM_DEMAND]),
            model,
            geo,
            edge_region,
            demand.date,
            sim.begin_s,
            sim.end_s,
            demand.scale,
        )
        source = "model"
    forecast, true_C = None, None
    kinds = _rhc_kinds(scenario)
    if kinds:
        if source != "model":  # else the model was loaded for the requests above
            model = load_checked_model(regions_scenario, lonlat)
        forecast = model_forecast(model, demand.date, demand.scale)
        if "rhc-oracle" in kinds:
            if traces is None:
                raise TracesMissingError(
                    f"rhc-oracle needs the traces for the day's true mobility, and "
                    f"history.traces {scenario.history.traces} has none; get the cabspotting "
                    "traces (CRAWDAD epfl/mobility) and point history.traces at them"
                )
            # the day's replayed trips, by the run's own request builder over the whole day
            day = trace_requests(trips, geo, edge_region, demand.date, 0, 86_400, demand.max_snap_m)
            true_C = true_mobility(day.requests, lonlat.n, scenario.dispatch.period_s)
    else:  # the forecast r^1 of the plan's mismatch, if the model is at hand
        forecast = measuring_forecast(
            lambda: model if source == "model" else load_checked_model(regions_scenario, lonlat),
            demand.date,
            scenario.dispatch.period_s,
            demand.scale,
        )
    requests, samples = window.requests, window.samples
    outside = (requests["origin_region"] < 0).to_numpy()
    counts = {**window.counts, "requests_outside_regions": int(outside.sum())}
    requests = requests[~outside].reset_index(drop=True)
    requests["request_id"] = [f"r{i:06d}" for i in range(len(requests))]
    partition = XYRegions(geo, lonlat)
    extras = trace_extras(scenario, traces, geo, partition)
    region_edges = [np.flatnonzero(edge_region == j) for j in range(lonlat.n)]
    _warn_empty(region_edges)
    if traces is None or scenario.fleet.placement != "trace":
        if scenario.fleet.placement == "trace":
            log.warning("no traces for the fleet: %d taxis placed uniformly", scenario.fleet.size)
        inputs = _with_placed_fleet(
            scenario, network, partition, region_edges, requests, source, counts
        )
        extra = {"forecast": forecast, "true_C": true_C, "samples": samples, **extras}
        return dataclasses.replace(inputs, **extra, region_edges=region_edges)
    fleet = trace_fleet(
        traces.records,
        geo,
        demand.date,
        sim.begin_s,
        sim.end_s,
        cfg.gap_s,
        demand.max_snap_m,
    )
    if fleet.taxis.empty:
        raise TraceError(
            f"no taxi of the traces is in service in the network's area on {demand.date} "
            f"between {clock_text(sim.begin_s)} and {clock_text(sim.end_s)}; use "
            "fleet.placement: uniform, or another window"
        )
    counts.update(fleet.counts)
    taxis = fleet.taxis
    return RunInputs(
        network=network,
        partition=partition,
        requests=requests,
        taxi_ids=[f"taxi{i:04d}" for i in range(len(taxis))],
        start_edges=[network.edge_ids[e] for e in taxis["edge"]],
        depart_s=taxis["depart_s"].astype(float).tolist(),
        demand_source=source,
        counts=counts,
        forecast=forecast,
        true_C=true_C,
        region_edges=region_edges,
        trace_fleet=fleet,
        samples=samples,
        **extras,
    )
