"""Dispatchers behind one interface; the controller applies what they decide.

Every matching period the runner calls ``decide(now, fleet, open_requests)`` with the fleet
snapshot and the unassigned requests (oldest first) and applies the returned orders through the
simulator adapter. A dispatcher may also contribute SUMO options (SUMO's own greedy dispatch is
an option of the simulator, not Python code).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rhcsumo.config import (
    AnyDispatcherConfig,
    NoneDispatcherConfig,
    RhcDispatcherConfig,
    Scenario,
    SumoGreedyDispatcherConfig,
    dispatcher_label,
)
from rhcsumo.errors import ConfigError
from rhcsumo.matching import nearest_vacant
from rhcsumo.sim import FleetSnapshot
from rhcsumo.states import TaxiState


@dataclass(frozen=True)
class OpenRequest:
    """An unassigned request as the dispatcher sees it."""

    reservation_id: str
    request_id: str
    time_s: float
    xy: tuple[float, float]
    region: int


@dataclass
class Orders:
    """What a dispatcher wants done: reservation hand-overs and idle-taxi repositions."""

    assignments: list[tuple[str, str]] = field(default_factory=list)  # (taxi, reservation)
    repositions: list[tuple[str, str, float]] = field(default_factory=list)  # (taxi, edge, pos)


class Dispatcher(Protocol):
    label: str

    def sumo_options(self) -> list[str]: ...

    def decide(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest]
    ) -> Orders: ...


class NearestVacantDispatcher:
    """``none``: no rebalancing. Idle taxis wait where they dropped off; every matching period each
    open request, oldest first, gets the nearest vacant taxi by straight-line distance."""

    def __init__(self, label: str) -> None:
        self.label = label

    def sumo_options(self) -> list[str]:
        return []

    def decide(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest]
    ) -> Orders:
        vacant = np.flatnonzero(fleet.state == TaxiState.VACANT)
        if not open_requests or vacant.size == 0:
            return Orders()
        request_xy = np.array([r.xy for r in open_requests])
        pairs = nearest_vacant(request_xy, fleet.xy[vacant])
        return Orders(
            assignments=[(fleet.ids[vacant[t]], open_requests[r].reservation_id) for r, t in pairs]
        )


class SumoGreedyDispatcher:
    """``sumo-greedy``: SUMO's device.taxi dispatch algorithm, run by SUMO every matching period."""

    def __init__(self, label: str, algorithm: str, routing_algorithm: str, period_s: float) -> None:
        self.label = label
        self.algorithm = algorithm
        self.routing_algorithm = routing_algorithm
        self.period_s = period_s

    def sumo_options(self) -> list[str]:
        return [
            "--device.taxi.dispatch-algorithm",
            self.algorithm,
            "--device.taxi.dispatch-period",
            f"{self.period_s:g}",
            "--routing-algorithm",
            self.routing_algorithm,
        ]

    def decide(
        self, now_s: float, fleet: FleetSnapshot, open_requests: list[OpenRequest]
    ) -> Orders:
        return Orders()


def make_dispatcher(cfg: AnyDispatcherConfig, scenario: Scenario, inputs: Any) -> Dispatcher:
    """The dispatcher of a config, for a run's prepared inputs (:class:`runner.RunInputs`)."""
    label = dispatcher_label(cfg)
    dispatch = scenario.dispatch
    if isinstance(cfg, NoneDispatcherConfig):
        return NearestVacantDispatcher(label)
    if isinstance(cfg, SumoGreedyDispatcherConfig):
        return SumoGreedyDispatcher(
            label, cfg.algorithm, cfg.routing_algorithm, dispatch.matching_period_s
        )
    if isinstance(cfg, RhcDispatcherConfig):
        from rhcsumo.rhc_dispatch import FleetGeometry, RhcDispatcher

        net = inputs.network
        index = {edge: i for i, edge in enumerate(net.edge_ids)}
        geometry = FleetGeometry(
            partition=inputs.partition,
            region_edges=inputs.region_edges,
            edge_ids=net.edge_ids,
            edge_xy=net.edge_mid_xy,
            edge_length_m=net.edge_length_m,
            start_xy=net.edge_mid_xy[[index[e] for e in inputs.start_edges]],
        )
        try:
            return RhcDispatcher(
                label,
                cfg,
                dispatch.period_s,
                scenario.simulation.begin_s,
                inputs.forecast,
                geometry,
                scenario.simulation.seed,
                inputs.true_C,
            )
        except ValueError as exc:
            raise ConfigError(f"dispatcher {label}: {exc}") from None
    raise TypeError(f"no dispatcher for {type(cfg).__name__}")
