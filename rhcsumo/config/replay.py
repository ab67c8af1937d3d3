"""The scenario of the paper's own evaluation: a trace-driven replay without SUMO
(``python -m rhcsumo replay``, :mod:`rhcsumo.replay`).

It has the sections ``learn-demand`` reads (regions over ``regions.bbox``, the whole city box
by default; t2; the history and its model) and its own: ``replay`` (the days, the window, the
replay's clock and the taxis' speed) and ``dispatchers`` (``historical``, the traces' own record;
``nearest``, no rebalancing in the replay; the four RHC kinds, with ``alpha_deg`` and
``beta_per_deg`` in degrees of longitude and latitude as the paper's alpha and beta).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from rhcsumo.config.base import LocalDate, _Strict
from rhcsumo.config.dispatchers import (
    RHC_KINDS,
    DispatcherConfig,
    RhcDispatcherConfig,
    check_unique_labels,
    dispatcher_label,
)
from rhcsumo.config.limits import MAX_RUNS, check, replay_estimates
from rhcsumo.config.scenario import HistoryScenario

REPLAY_KINDS = ("historical", "nearest", *RHC_KINDS)
# Defaults of the RHC in degrees when a replay scenario does not give them: alpha 0.05 degree
# (about 5 km, what a taxi drives in a 10-minute t2 at the replay's 20 km/h plus margin) and
# beta 1 per degree (between the paper's beta table's 0 and 2, where its method comparison's
# -45 % mismatch and -52 % idle distance lie).
DEFAULT_ALPHA_DEG = 0.05
DEFAULT_BETA_PER_DEG = 1.0


class ReplaySection(_Strict):
    """The replay: ``dates`` (a list of days, or ``weekdays`` / ``weekend``: every complete
    day of that type in the traces), the window ``begin_s``-``end_s`` (seconds since local
    midnight; the whole day by default), the replay's step ``step_s`` (taxis are matched and
    move every step; it divides t2), the taxis' speed ``speed_kmh`` (Manhattan km per hour on
    the ground; 20 is the median speed of the traces' vacant taxis between records while
    moving), ``max_wait_s`` (a request no taxi has taken by then is unserved),
    ``return_home_beyond_km`` (a taxi vacant outside the regions drives back to the nearest point
    of the box, or from farther than this, such as the airport, to where its last trip began)
    and ``seed`` (the RHC's stations, one uniform point per taxi and region, are drawn from it).
    """

    dates: list[LocalDate] | Literal["weekdays", "weekend"] = "weekdays"
    begin_s: float = Field(0.0, ge=0, le=86_400)
    end_s: float = Field(86_400.0, gt=0, le=86_400)
    step_s: float = Field(60.0, ge=1, le=3600)
    speed_kmh: float = Field(20.0, gt=0, le=200)
    max_wait_s: float = Field(900.0, gt=0, le=86_400)
    return_home_beyond_km: float = Field(3.0, ge=0, le=1000)
    seed: int = Field(0, ge=0, lt=2**31)

    @model_validator(mode="after")
    def _window(self) -> ReplaySection:
        if self.end_s <= self.begin_s:
            raise ValueError(
                f"replay.end_s ({self.end_s:g}) must be after replay.begin_s ({self.begin_s:g})"
            )
        if isinstance(self.dates, list) and not self.dates:
            raise ValueError("replay.dates is empty; give days, weekdays or weekend")
        if isinstance(self.dates, list) and len(set(self.dates)) != len(self.dates):
            raise ValueError("replay.dates repeats a day")
        if isinstance(self.dates, list) and len(self.dates) > MAX_RUNS:
            raise ValueError(f"replay.dates lists {len(self.dates):,} days; at most {MAX_RUNS:,}")
        return self


class ReplayScenario(HistoryScenario):
    replay: ReplaySection = Field(default_factory=ReplaySection)
    dispatchers: list[DispatcherConfig] = Field(min_length=1)

    @model_validator(mode="after")
    def _replay_checks(self) -> ReplayScenario:
        check_unique_labels(self.dispatchers)
        t2 = self.dispatch.period_s
        for d in self.dispatchers:
            label = dispatcher_label(d)
            if d.kind not in REPLAY_KINDS:
                raise ValueError(
                    f"dispatcher {label}: the trace replay has no {d.kind!r}; choose one of "
                    f"{', '.join(REPLAY_KINDS)}"
                )
            if isinstance(d, RhcDispatcherConfig):
                metres = sorted({"alpha_m", "beta_per_km"} & d.model_fields_set)
                if metres:
                    raise ValueError(
                        f"dispatcher {label}: the replay plans in degrees as the paper does; "
                        f"give alpha_deg and beta_per_deg instead of {', '.join(metres)}"
                    )
                if d.time_budget_s is not None and d.time_budget_s > t2:
                    raise ValueError(
                        f"dispatcher {label}: time_budget_s ({d.time_budget_s:g} s) must be at "
                        f"most dispatch.period_s ({t2:g} s)"
                    )
        step = self.replay.step_s
        if step >= self.history.gap_s:
            raise ValueError(
                f"replay.step_s ({step:g} s) must be shorter than history.gap_s "
                f"({self.history.gap_s:g} s), the outage that ends a shift"
            )
        begin = self.replay.begin_s / step
        if abs(begin - round(begin)) > 1e-9:
            raise ValueError(
                f"replay.begin_s ({self.replay.begin_s:g}) must be a whole number of "
                f"replay.step_s ({step:g} s), so that the steps meet the t2 ticks"
            )
        ratio = t2 / step
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1 - 1e-9:
            raise ValueError(
                f"dispatch.period_s ({t2:g} s, t2) must be a whole number of replay.step_s "
                f"({step:g} s)"
            )
        if any(d.kind in RHC_KINDS for d in self.dispatchers):
            t1 = self.history.slot_s
            if t2 != int(t2) or t1 % int(t2):
                raise ValueError(
                    f"dispatch.period_s ({t2:g} s, t2) must divide history.slot_s ({t1} s, t1) "
                    "for the RHC"
                )
        check(replay_estimates(self))
        return self

    def rhc_units(self, d: RhcDispatcherConfig) -> tuple[float, float]:
        """(alpha in degrees, beta per degree) of an RHC dispatcher, defaults filled in."""
        alpha = DEFAULT_ALPHA_DEG if d.alpha_deg is None else d.alpha_deg
        beta = DEFAULT_BETA_PER_DEG if d.beta_per_deg is None else d.beta_per_deg
        return alpha, beta

    def resolved(self) -> dict:
        return self.model_dump(mode="json", by_alias=True)
