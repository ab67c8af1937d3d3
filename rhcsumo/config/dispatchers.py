"""The dispatcher sections of a scenario (``dispatchers:``), one model per kind."""

from __future__ import annotations

import importlib
import importlib.util
import logging
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, ValidationInfo, field_validator

from rhcsumo.config.base import _Strict

log = logging.getLogger(__name__)

_NAME = r"^[A-Za-z0-9_.-]*[A-Za-z0-9_-][A-Za-z0-9_.-]*$"  # a folder name: not . or ..

# Kinds that were renamed: the old name is still accepted, with a warning, as the new one.
RENAMED_KINDS = {"none": "nearest"}


class NearestDispatcherConfig(_Strict):
    """``nearest``: central matching without rebalancing. Every matching period each open
    request, oldest first, gets the nearest vacant taxi (straight line); vacant taxis park where
    they dropped off. ``none`` is its old name: accepted, with a warning, as ``nearest``."""

    kind: Literal["nearest", "none"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)

    @field_validator("kind")
    @classmethod
    def _renamed(cls, value: str) -> str:
        if value in RENAMED_KINDS:
            new = RENAMED_KINDS[value]
            log.warning(
                "dispatcher kind %r was renamed %r (nearest vacant taxi, no rebalancing); it "
                "runs as kind %s, named %s unless it has a name: write kind: %s",
                value,
                new,
                new,
                new,
                new,
            )
            return new
        return value


class CruiseDispatcherConfig(_Strict):
    """``cruise``: street hails, no central dispatch. Vacant taxis cruise the streets (SUMO's
    ``randomCircling`` idle algorithm) and nothing is repositioned; every matching period each
    open request, oldest first, gets the nearest vacant taxi within ``hail_radius_m`` (straight
    line), else it keeps waiting."""

    kind: Literal["cruise"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)
    hail_radius_m: float = Field(200.0, gt=0, le=100_000)


class TraceCruiseDispatcherConfig(_Strict):
    """``trace-cruise``: street hails, no central dispatch, vacant taxis that move as the traced
    cabs moved when vacant. From the traces' vacant records (days of the run's day type, without
    its own date under ``history.model: leave-day-out``) it learns where a vacant cab was
    ``move_horizon_s`` later, or where it picked up a passenger if that came sooner
    (``until_pickup``; false learns only from cabs vacant all along, which leaves out the moves
    that end in a hail), per local hour and origin cell of ``cell_m`` (the region, then the
    hour, where a cell has fewer than ``min_samples``). Every matching period each vacant taxi
    not under way draws one: shorter than ``dwell_m``, it stays parked for as long as it lasted;
    else it drives to the taxi-usable edge nearest its position plus the displacement and draws
    again when it gets there. Hails as ``cruise``, within ``hail_radius_m``, also of taxis under
    way. It needs the traces (``demand.kind: trace``)."""

    kind: Literal["trace-cruise"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)
    hail_radius_m: float = Field(200.0, gt=0, le=100_000)
    move_horizon_s: float = Field(1200.0, gt=0, le=3600)
    cell_m: float = Field(800.0, gt=0, le=100_000)
    min_samples: int = Field(30, ge=1, le=1_000_000)
    dwell_m: float = Field(50.0, ge=0, le=100_000)
    until_pickup: bool = True


class SumoGreedyDispatcherConfig(_Strict):
    """SUMO's own ``device.taxi`` dispatch, measured in the same harness."""

    kind: Literal["sumo-greedy"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)
    algorithm: Literal["greedy", "greedyClosest", "greedyShared", "routeExtension"] = "greedy"
    routing_algorithm: Literal["dijkstra", "astar", "CH", "CHWrapper"] = "dijkstra"


RHC_KINDS = ("rhc", "rhc-no-realtime", "rhc-oracle", "rhc-robust")
# the dispatchers that plan every t2 on the forecast (t2 must divide its slot t1)
PLANNING_KINDS = (*RHC_KINDS, "mcf")
# the dispatchers that send idle taxis anywhere (SUMO's meso model cannot)
REPOSITIONING_KINDS = (*PLANNING_KINDS, "trace-cruise")


class RhcDispatcherConfig(_Strict):
    """The paper's receding-horizon dispatch (Algorithm 1) every ``dispatch.period_s`` (t2).

    - ``rhc``: positions read from SUMO (real-time GPS) every t2;
    - ``rhc-no-realtime``: positions predicted from the previous plan and C_hat instead;
    - ``rhc-oracle``: the day's true mobility matrices from the traces instead of C_hat;
    - ``rhc-robust``: demand as the bootstrap interval r_hat +- sqrt(V_hat) (Theorem 1).

    ``horizon_steps`` is T, ``alpha_m`` the distance a taxi may be sent per step, and
    ``beta_per_km`` the weight of idle distance against the mismatch J_E. ``time_budget_s``
    (default and at most t2) is the wall time a step's solve may take: a solve that needs
    longer is stopped, counted (``rhc_slow``) and its step keeps the previous orders.
    ``alpha_deg`` and ``beta_per_deg`` are their counterparts in degrees of longitude and
    latitude, the paper's unit, for the trace replay only (defaults 0.05 and 1; a road run
    refuses them).

    ``method`` is how each step is solved: ``exact``, the paper's LP with its rounding (the
    reference, with ``solver``), or ``scalable``, integral orders from a min-cost flow for step 1
    and a region-level LP for the later steps (:mod:`rhcsumo.control.rhc.scalable`; for
    thousands of taxis; ``solver`` is then unused).
    """

    kind: Literal["rhc", "rhc-no-realtime", "rhc-oracle", "rhc-robust"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)
    horizon_steps: int = Field(2, ge=1, le=24)
    alpha_m: float = Field(3000.0, gt=0, le=1_000_000)
    beta_per_km: float = Field(0.005, ge=0, le=1e6)
    solver: Literal["clarabel", "highs"] = "clarabel"
    method: Literal["exact", "scalable"] = "exact"
    match_across_regions: bool = True
    time_budget_s: float | None = Field(None, gt=0, le=86_400)
    # the trace replay's knobs (it plans in degrees of longitude and latitude, as the paper);
    # a SUMO run refuses them
    alpha_deg: float | None = Field(None, gt=0, le=10, exclude_if=lambda v: v is None)
    beta_per_deg: float | None = Field(None, ge=0, le=1e8, exclude_if=lambda v: v is None)


class McfDispatcherConfig(_Strict):
    """``mcf``: min-cost-flow rebalancing toward the forecast demand (Pavone et al. 2012; MATSim
    DRT's MinCostFlowRebalancing). Every ``dispatch.period_s`` the vacant taxis are split over
    the regions in proportion to the forecast requests of the coming period (the RHC's r^1) and
    an integral min-cost flow moves the surplus to the deficits at the least distance, on region
    pairs at most ``max_move_m`` apart (default: any). Matching as ``rhc``
    (:mod:`rhcsumo.control.rebalancing`)."""

    kind: Literal["mcf"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)
    max_move_m: float | None = Field(None, gt=0, le=1_000_000)
    match_across_regions: bool = True


class HistoricalDispatcherConfig(_Strict):
    """``historical``: no simulation; what the traces themselves show for the run's window and
    fleet (the paper's "no dispatch" reference): their idle km and supply-demand mismatch."""

    kind: Literal["historical"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)


def check_unique_labels(dispatchers: list[Any]) -> None:
    """ValueError naming the dispatcher labels (``name``, else ``kind``) that repeat."""
    labels = [dispatcher_label(d) for d in dispatchers]
    repeated = sorted({x for x in labels if labels.count(x) > 1})
    if repeated:
        raise ValueError(
            f"dispatcher names must be unique (repeated: {', '.join(repeated)}); "
            "give each a distinct 'name'"
        )


def _raised(exc: BaseException) -> str:
    if isinstance(exc, SystemExit):
        return f"it called sys.exit({exc.code!r})"
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"  # one line


def import_class(spec: str) -> type:
    """The class named by ``package.module:ClassName`` or ``/path/to/file.py:ClassName``;
    ValueError with what is wrong otherwise."""
    where, sep, name = spec.rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise ValueError(
            f"class must be 'package.module:ClassName' or 'path/to/file.py:ClassName' (got "
            f"{spec[:100]!r})"
        )
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise ValueError(f"class {spec!r}: no file {path}")
        module_name = f"rhcsumo_custom_{path.stem}_{abs(hash(str(path))):x}"
        module = sys.modules.get(module_name)
        if module is None:
            loader_spec = importlib.util.spec_from_file_location(module_name, path)
            if loader_spec is None or loader_spec.loader is None:
                raise ValueError(f"class {spec!r}: {path} is not a Python module")
            module = importlib.util.module_from_spec(loader_spec)
            sys.modules[module_name] = module
            try:
                loader_spec.loader.exec_module(module)
            except (Exception, SystemExit) as exc:  # a module that exits is a failed import
                del sys.modules[module_name]
                raise ValueError(
                    f"class {spec!r}: importing {path} failed: {_raised(exc)}"
                ) from None
    else:
        try:
            module = importlib.import_module(where)
        except (Exception, SystemExit) as exc:
            raise ValueError(
                f"class {spec!r}: cannot import module {where!r}: {_raised(exc)}"
            ) from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise ValueError(f"class {spec!r}: module {where!r} has no class {name!r}")
    missing = [m for m in ("plan", "match") if not callable(getattr(cls, m, None))]
    if missing:
        raise ValueError(
            f"class {spec!r} is not a dispatcher: it has no {' or '.join(missing)} method "
            "(subclass rhcsumo.control.dispatcher.BaseDispatcher)"
        )
    return cls


class CustomDispatcherConfig(_Strict):
    """``custom``: a dispatcher of your own, run without editing rhcsumo. ``class`` names it as
    ``package.module:ClassName`` (importable from where the run starts) or
    ``path/to/file.py:ClassName`` (relative to the scenario file); it is built as
    ``ClassName(context, **options)`` with the run's
    :class:`~rhcsumo.control.dispatcher.DispatchContext` (see ``docs/dispatchers.md``)."""

    model_config = ConfigDict(populate_by_name=True)

    kind: Literal["custom"]
    name: str | None = Field(None, pattern=_NAME, max_length=100)
    class_path: str = Field(alias="class", min_length=3, max_length=1000)
    options: dict[str, Any] = Field(default_factory=dict)

    @field_validator("class_path")
    @classmethod
    def _importable(cls, value: str, info: ValidationInfo) -> str:
        where, sep, name = value.rpartition(":")
        if sep and where.endswith(".py") and not Path(where).is_absolute():
            base = (info.context or {}).get("base_dir")
            if base is not None:
                value = f"{(Path(base) / where).resolve()}:{name}"
        import_class(value)
        return value


AnyDispatcherConfig = (
    NearestDispatcherConfig
    | CruiseDispatcherConfig
    | SumoGreedyDispatcherConfig
    | TraceCruiseDispatcherConfig
    | RhcDispatcherConfig
    | McfDispatcherConfig
    | HistoricalDispatcherConfig
    | CustomDispatcherConfig
)
DispatcherConfig = Annotated[AnyDispatcherConfig, Field(discriminator="kind")]


def dispatcher_label(cfg: AnyDispatcherConfig) -> str:
    """A dispatcher's name in a scenario: its ``name``, else its ``kind``."""
    return cfg.name or cfg.kind
