"""The whole scenario and the sections ``learn-demand`` reads, with the checks that span
sections."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pydantic import (
    Field,
    model_validator,
)

from rhcsumo.config.base import _Strict
from rhcsumo.config.dispatchers import (
    PLANNING_KINDS,
    REPOSITIONING_KINDS,
    DispatcherConfig,
    check_unique_labels,
    dispatcher_label,
)
from rhcsumo.config.limits import check, road_estimates
from rhcsumo.config.sections import (
    BackgroundConfig,
    DemandConfig,
    DispatchConfig,
    FleetConfig,
    HistoryConfig,
    NetworkConfig,
    OutputConfig,
    RegionsConfig,
    ReplicationsConfig,
    SimulationConfig,
    VehicleTypesConfig,
    _unset,
)
from rhcsumo.errors import ConfigError

BASELINE = "nearest"  # the default baseline of the paired differences, when a run has it


def default_baseline(dispatchers: Iterable[tuple[str, str]]) -> str | None:
    """The default baseline among (label, kind) pairs: ``nearest`` when a dispatcher is labelled
    so, else the first whose kind is not ``historical``; None when there is none."""
    pairs = list(dispatchers)
    if any(label == BASELINE for label, _ in pairs):
        return BASELINE
    return next((label for label, kind in pairs if kind != "historical"), None)


class HistoryScenario(_Strict):
    """The sections that ``learn-demand`` reads; a full :class:`Scenario` has them too."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]*[A-Za-z0-9_-][A-Za-z0-9_.-]*$", max_length=100)
    regions: RegionsConfig = Field(default_factory=RegionsConfig)
    dispatch: DispatchConfig = Field(default_factory=DispatchConfig)
    history: HistoryConfig = Field(default_factory=HistoryConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)

    @property
    def history_folder(self) -> Path:
        return self.output.folder / f"{self.name}-history"

    @property
    def model_path(self) -> Path:
        """The model file ``learn-demand`` writes: ``history.model`` when it is a file, else
        ``history.fallback_model`` when given, else ``<name>-history/demand-model.npz``. (A run
        reads :func:`rhcsumo.demand.learning.model_file_for_run`, which handles ``auto`` and
        ``leave-day-out``.)"""
        model = self.history.model
        if isinstance(model, Path):
            return model
        if self.history.fallback_model is not None:
            return self.history.fallback_model
        return self.history_folder / "demand-model.npz"

    def mobility_slot_s(self) -> int:
        """t2 of the mobility matrix: history.mobility_slot_s, else dispatch.period_s."""
        value = self.history.mobility_slot_s
        if value is None:
            period = self.dispatch.period_s
            if period != int(period) or 86_400 % int(period):
                raise ConfigError(
                    f"history.mobility_slot_s defaults to dispatch.period_s ({period:g} s), "
                    "which does not divide a day into whole slots; set history.mobility_slot_s"
                )
            value = int(period)
        if 86_400 % value:
            raise ConfigError(
                f"history.mobility_slot_s must divide a day into whole slots (got {value})"
            )
        return value


class Scenario(HistoryScenario):
    simulation: SimulationConfig
    network: NetworkConfig
    fleet: FleetConfig
    demand: DemandConfig
    background: BackgroundConfig = Field(default_factory=BackgroundConfig)
    vehicle_types: VehicleTypesConfig = Field(
        default_factory=VehicleTypesConfig, exclude_if=lambda v: v == VehicleTypesConfig()
    )
    dispatchers: list[DispatcherConfig] = Field(min_length=1)
    replications: ReplicationsConfig | None = Field(None, exclude_if=_unset)

    @model_validator(mode="after")
    def _traced_background(self) -> Scenario:
        if self.background.routes == "traced" and self.demand.kind != "trace":
            raise ValueError(
                "background.routes traced weighs the cars by where the traced cabs drove and "
                f"needs demand.kind 'trace' (got {self.demand.kind!r}); use routes: uniform"
            )
        return self

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        n = self.regions.n
        rate = getattr(self.demand, "rate_per_region_per_hour", None)
        if isinstance(rate, list) and len(rate) != n:
            raise ValueError(
                f"demand.rate_per_region_per_hour has {len(rate)} values but there are {n} regions"
            )
        if self.fleet.per_region is not None and len(self.fleet.per_region) != n:
            raise ValueError(
                f"fleet.per_region has {len(self.fleet.per_region)} values but there are "
                f"{n} regions"
            )
        for kind in ("historical", "trace-cruise"):
            if any(d.kind == kind for d in self.dispatchers) and self.demand.kind != "trace":
                raise ValueError(f"the {kind} dispatcher needs demand.kind 'trace'")
        moving = [dispatcher_label(d) for d in self.dispatchers if d.kind in REPOSITIONING_KINDS]
        if self.simulation.model == "meso" and moving:
            raise ValueError(
                f"simulation.model meso cannot reposition idle taxis (SUMO 1.28 has no "
                f"vehicle.resume in its mesoscopic model), which {', '.join(moving)} do; use "
                "model micro for them, or meso with nearest, cruise or sumo-greedy"
            )
        if any(d.kind == "historical" for d in self.dispatchers) and self.demand.scale != 1.0:
            raise ValueError(
                f"the historical dispatcher shows the traces as they are; demand.scale must be 1 "
                f"with it (got {self.demand.scale:g})"
            )
        if self.demand.kind == "records" and self.regions.kind == "kmeans":
            raise ValueError(
                "regions.kmeans places its centres on the traces' pickups; with demand.kind "
                "records use regions grid, zones, geojson or h3"
            )
        if self.fleet.placement == "trace" and self.demand.kind != "trace":
            raise ValueError("fleet.placement 'trace' needs demand.kind 'trace'")
        check_unique_labels(self.dispatchers)
        self._check_clocks()
        for d in self.dispatchers:
            degrees = [k for k in ("alpha_deg", "beta_per_deg") if getattr(d, k, None) is not None]
            if degrees:
                raise ValueError(
                    f"dispatcher {dispatcher_label(d)}: {', '.join(degrees)} are the trace "
                    "replay's (python -m rhcsumo replay), which plans in degrees; a road run "
                    "plans in metres: use alpha_m and beta_per_km"
                )
            budget = getattr(d, "time_budget_s", None)
            if budget is not None and budget > self.dispatch.period_s:
                raise ValueError(
                    f"dispatcher {dispatcher_label(d)}: time_budget_s ({budget:g} s) must be at "
                    f"most dispatch.period_s ({self.dispatch.period_s:g} s), the time until the "
                    "next step"
                )
        self._check_rhc_period()
        self._check_replications()
        check(road_estimates(self))
        return self

    def _check_replications(self) -> None:
        reps = self.replications
        if reps is None:
            return
        if reps.dates is not None and self.demand.kind == "poisson":
            raise ValueError(
                "replications.dates are days to replay and need demand.kind trace, model or "
                "records; "
                "Poisson demand has no date (replicate it with replications.seeds)"
            )
        if self.simulation.seed + reps.seeds > 2**31:
            raise ValueError(
                f"replications.seeds ({reps.seeds}) from simulation.seed ({self.simulation.seed}) "
                "run past the largest seed, 2**31 - 1"
            )
        labels = [dispatcher_label(d) for d in self.dispatchers]
        if reps.baseline is not None and reps.baseline not in labels:
            raise ValueError(
                f"replications.baseline: unknown dispatcher {reps.baseline!r}; choose one of: "
                f"{', '.join(labels)}"
            )

    @property
    def baseline(self) -> str | None:
        """The dispatcher the paired differences are taken against (``replications.baseline``,
        else :func:`default_baseline`)."""
        if self.replications is not None and self.replications.baseline is not None:
            return self.replications.baseline
        return default_baseline((dispatcher_label(d), d.kind) for d in self.dispatchers)

    def _rhc_t1(self) -> tuple[int, str] | None:
        """t1 and its description when an RHC dispatcher runs (it splits t1 into whole t2)."""
        if not any(d.kind in PLANNING_KINDS for d in self.dispatchers):
            return None
        if self.demand.kind == "poisson":
            return 3600, "an hour (3600 s, t1 of Poisson demand)"
        return self.history.slot_s, f"history.slot_s ({self.history.slot_s} s, t1)"

    def _t2_choices(self, period: float) -> str:
        """The valid t2 nearest below and above ``period``: whole matching periods that, with
        an RHC dispatcher, also divide t1."""
        match = self.dispatch.matching_period_s
        rhc = self._rhc_t1()
        if rhc is None:
            count = math.floor(period / match + 1e-9)
            valid = [max(1, count) * match, (count + 1) * match]
        else:
            t1 = rhc[0]
            valid = [
                d
                for d in range(1, t1 + 1)
                if t1 % d == 0 and abs(d / match - round(d / match)) < 1e-9
            ]
        below = max((v for v in valid if v < period), default=None)
        above = min((v for v in valid if v > period), default=None)
        found = [f"{v:g}" for v in (below, above) if v is not None]
        return " or ".join(found) if found else "none: change dispatch.matching_period_s"

    def _check_clocks(self) -> None:
        """The loop's one clock (:mod:`rhcsumo.control.clock`): the matching period is a whole
        number of simulation steps and t2 a whole number of matching periods, so that every
        dispatch tick is a matching tick and no tick drifts."""
        step = self.simulation.step_length_s
        match = self.dispatch.matching_period_s
        t2 = self.dispatch.period_s
        if match > self.simulation.duration_s:
            raise ValueError(
                f"dispatch.matching_period_s ({match:g} s) is longer than the simulated window "
                f"({self.simulation.duration_s:g} s): no request would ever be matched"
            )
        count = match / step
        if count < 1 - 1e-9 or abs(count - round(count)) > 1e-9:
            below, above = max(1, math.floor(count)) * step, (math.floor(count) + 1) * step
            choices = f"{below:g} or {above:g}" if count >= 1 else f"{step:g}"
            raise ValueError(
                f"dispatch.matching_period_s ({match:g} s) must be a whole number of "
                f"simulation.step_length_s ({step:g} s); choose for example {choices}"
            )
        count = t2 / match
        if count < 1 - 1e-9 or abs(count - round(count)) > 1e-9:
            raise ValueError(
                f"dispatch.period_s ({t2:g} s, t2) must be a whole number of "
                f"dispatch.matching_period_s ({match:g} s); choose for example "
                f"{self._t2_choices(t2)}"
            )

    def _check_rhc_period(self) -> None:
        """The RHC splits each demand slot t1 into whole dispatch steps t2 (H = t1 / t2): t1 is
        an hour with Poisson demand (its rates are hourly) and history.slot_s otherwise."""
        rhc_t1 = self._rhc_t1()
        if rhc_t1 is None:
            return
        t1, what = rhc_t1
        period = self.dispatch.period_s
        if period == int(period) and t1 % int(period) == 0:
            return
        rhc = [dispatcher_label(d) for d in self.dispatchers if d.kind in PLANNING_KINDS]
        raise ValueError(
            f"dispatch.period_s ({period:g} s, t2) must divide {what} for the RHC "
            f"dispatcher(s) {', '.join(rhc)}; choose for example {self._t2_choices(period)}"
        )

    def resolved(self) -> dict[str, Any]:
        """The scenario as plain data with absolute paths: what a run folder records."""
        return self.model_dump(mode="json", by_alias=True)
