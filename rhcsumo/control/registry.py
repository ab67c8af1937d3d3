"""Which class runs each dispatcher kind, and how it is built for a run.

Built-in kinds map to classes with ``from_config(cfg, context)``; ``kind: custom`` names a
user's class, built as ``ClassName(context, **options)``. ``historical`` is no dispatcher in
the loop: it is computed from the traces without SUMO (:mod:`rhcsumo.experiment.run`).
"""

from __future__ import annotations

import importlib
from typing import Any

from rhcsumo.config.dispatchers import (
    AnyDispatcherConfig,
    CustomDispatcherConfig,
    dispatcher_label,
    import_class,
)
from rhcsumo.config.scenario import Scenario
from rhcsumo.control.dispatcher import DispatchContext, Dispatcher
from rhcsumo.control.guarded import describe, source_file, where_raised
from rhcsumo.errors import ConfigError, DispatcherError, RhcsumoError
from rhcsumo.sim.files import IDLE_ALGORITHMS

_RHC = "rhcsumo.control.rhc.dispatcher:RhcDispatcher"
BUILTIN: dict[str, str] = {
    "nearest": "rhcsumo.control.baselines:NearestVacantDispatcher",
    "cruise": "rhcsumo.control.baselines:CruiseDispatcher",
    "trace-cruise": "rhcsumo.control.trace_cruise:TraceCruiseDispatcher",
    "sumo-greedy": "rhcsumo.control.baselines:SumoGreedyDispatcher",
    "rhc": _RHC,
    "rhc-no-realtime": _RHC,
    "rhc-oracle": _RHC,
    "rhc-robust": _RHC,
    "mcf": "rhcsumo.control.rebalancing:McfDispatcher",
}
WITHOUT_SIMULATION = ("historical",)


def _builtin(kind: str) -> Any:
    module, _, name = BUILTIN[kind].partition(":")
    return getattr(importlib.import_module(module), name)


def dispatch_context(cfg: AnyDispatcherConfig, scenario: Scenario, inputs: Any) -> DispatchContext:
    """The context of a dispatcher for a run's prepared inputs (:class:`RunInputs`)."""
    net = inputs.network
    return DispatchContext(
        label=dispatcher_label(cfg),
        seed=scenario.simulation.seed,
        begin_s=scenario.simulation.begin_s,
        dispatch_period_s=scenario.dispatch.period_s,
        matching_period_s=scenario.dispatch.matching_period_s,
        partition=inputs.partition,
        region_edges=inputs.region_edges,
        edge_ids=tuple(net.edge_ids),
        edge_xy=net.edge_mid_xy,
        edge_length_m=net.edge_length_m,
        taxi_ids=tuple(inputs.taxi_ids),
        start_edges=tuple(inputs.start_edges),
        forecast=inputs.forecast,
        true_C=inputs.true_C,
        vacant_motion=getattr(inputs, "vacant_motion", {}).get(dispatcher_label(cfg)),
        options=dict(getattr(cfg, "options", {}) or {}),
    )


def make_dispatcher(cfg: AnyDispatcherConfig, scenario: Scenario, inputs: Any) -> Dispatcher:
    """The dispatcher of a config for a run; a config it cannot be built from is a ConfigError
    that names the dispatcher."""
    label = dispatcher_label(cfg)
    context = dispatch_context(cfg, scenario, inputs)
    try:
        dispatcher = _build(cfg, context)
        idle = getattr(dispatcher, "idle_algorithm", "stop")  # what SUMO does with its vacant taxis
        if idle not in IDLE_ALGORITHMS:
            raise ValueError(
                f"idle_algorithm must be one of {', '.join(IDLE_ALGORITHMS)} (got {idle!r})"
            )
        return dispatcher
    except ValueError as exc:
        raise ConfigError(f"dispatcher {label}: {exc}") from None


def _build(cfg: AnyDispatcherConfig, context: DispatchContext) -> Dispatcher:
    if isinstance(cfg, CustomDispatcherConfig):
        cls = import_class(cfg.class_path)
        try:
            return cls(context, **cfg.options)
        except TypeError as exc:
            raise ValueError(
                f"{cfg.class_path} could not be built with options {sorted(cfg.options)}: {exc}"
            ) from None
        except (ValueError, KeyboardInterrupt, RhcsumoError):
            raise
        except (Exception, SystemExit) as exc:  # a user's constructor: name it, never exit
            raise DispatcherError(
                f"dispatcher {context.label}: building {cfg.class_path} raised {describe(exc)} "
                f"(at {where_raised(exc, source_file(cls))})"
            ) from exc
    if cfg.kind not in BUILTIN:
        raise ValueError(
            f"kind {cfg.kind!r} runs without the simulation; choose one of: "
            f"{', '.join(BUILTIN)}, custom"
        )
    return _builtin(cfg.kind).from_config(cfg, context)
