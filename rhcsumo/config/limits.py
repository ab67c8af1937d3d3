"""What a scenario is about to build, estimated before any work starts, and the limits it may
not pass.

Every number of the scenario model has a range of its own; these limits bound what the numbers
make together (a window times a fleet, regions squared times slots). Each estimate is a pure
function of the validated scenario, so ``validate``, ``run``, ``sweep``, ``replay`` and
``learn-demand`` refuse the same scenario with the same one line, naming the keys, the value and
the limit, before they read a trace or start SUMO. ``validate`` prints the estimates.

The limits are far above every scenario this project ships (sf-north: 3,600 s, 160 taxis,
16 regions; the scale scenarios of the roadmap: 10,000 taxis, 100 regions, an hour) and well
below what exhausts this machine's memory or a day of wall time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rhcsumo.config.dispatchers import RHC_KINDS

if TYPE_CHECKING:
    from rhcsumo.config.replay import ReplayScenario
    from rhcsumo.config.scenario import HistoryScenario, Scenario

DAY_S = 86_400
MAX_SIMULATED_S = 31 * DAY_S  # a month of simulated time
MAX_STEPS = 3_000_000  # SUMO steps of one run (a month at 1 s)
# A run's harness costs about 17 microseconds per taxi and simulated second (issue 19's
# measurement): 5e9 taxi-seconds is about a day of wall time.
MAX_TAXI_SECONDS = 5e9
# expected requests of one run: a day of a large city (drawing them takes about two minutes)
MAX_REQUESTS = 1_000_000
MAX_BACKGROUND_VEHICLES = 1_000_000  # background cars of one run (randomTrips makes them)
# The paper's LP has N x n x T order variables (N vacant taxis, at most fleet.size); 128,000
# took 0.5 GB and 33 s a solve on this machine.
MAX_LP_VARIABLES = 2_000_000
# ... and over a run: variables times steps (a day of 1,000 taxis, 16 regions, T = 4 at t2 = 10
# minutes is 9.2e6; at the limit a run spends days in the solver)
MAX_LP_VARIABLE_STEPS = 1_000_000_000
# method: scalable: a taxi-to-region arc per vacant taxi and region in step 1's min-cost flow
# (10,000 taxis x 100 regions is 1e6 arcs, 0.1 s), and a region LP of n x n flows per later step
MAX_FLOW_ARCS = 20_000_000
MAX_REGION_LP_VARIABLES = 2_000_000
MAX_RUNS = 10_000  # dispatcher runs of one command (a sweep, replications, replay days)
# A learned model holds C per t2 slot and day type (S2 x n x n each) and learning holds the
# trip counts of every day: 5e7 values a day is 400 MB.
MAX_MOBILITY_VALUES_PER_DAY = 50_000_000
MAX_BOOTSTRAP_VALUES = 200_000_000  # bootstrap x t1 slots x regions (1.6 GB)


@dataclass(frozen=True)
class Estimate:
    """One size a command is about to build: what, from which keys, how much, and the limit."""

    what: str
    keys: str
    value: float
    limit: float
    how: str  # how the value is made, e.g. "160 taxis x 16 regions x 2 steps"
    fix: str

    @property
    def exceeded(self) -> bool:
        return self.value > self.limit

    def message(self) -> str:
        return (
            f"{self.keys}: {self.how} = {_number(self.value)} {self.what}, more than the "
            f"limit of {_number(self.limit)}; {self.fix}"
        )

    def short(self) -> str:
        return f"{_number(self.value)} {self.what}"


def _number(value: float) -> str:
    if value >= 1e9:
        return f"{value:.3g}"
    return f"{value:,.0f}" if value >= 10 or value == int(value) else f"{value:.3g}"


def check(estimates: list[Estimate]) -> None:
    """ValueError with the first estimate past its limit (the scenario model turns it into the
    one-line ConfigError)."""
    for estimate in estimates:
        if estimate.exceeded:
            raise ValueError(estimate.message())


def check_sizes(estimates: list[Estimate]) -> None:
    """:func:`check` for a command outside the scenario model: a one-line ConfigError."""
    from rhcsumo.errors import ConfigError

    try:
        check(estimates)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def summary(estimates: list[Estimate]) -> str:
    """The estimates on one line, for ``validate`` (the largest of each kind)."""
    largest: dict[str, Estimate] = {}
    for e in estimates:
        if e.what not in largest or e.value > largest[e.what].value:
            largest[e.what] = e
    return ", ".join(e.short() for e in largest.values())


# ----------------------------------------------------------------------------- the estimates


def model_estimates(scenario: HistoryScenario, n: int) -> list[Estimate]:
    """The arrays of the learned model over n regions: C per t2 slot, and the bootstrap."""
    t2 = scenario.history.mobility_slot_s or scenario.dispatch.period_s
    s2 = max(1, round(DAY_S / t2))
    s1 = DAY_S // scenario.history.slot_s
    boot = scenario.history.bootstrap
    return [
        Estimate(
            "mobility values a day",
            "regions, history.mobility_slot_s (t2)",
            float(s2) * n * n,
            MAX_MOBILITY_VALUES_PER_DAY,
            f"{s2:,} t2 slots x {n:,} x {n:,} regions",
            "use fewer regions or a longer t2",
        ),
        Estimate(
            "bootstrap values",
            "history.bootstrap, history.slot_s, regions",
            float(boot) * s1 * n,
            MAX_BOOTSTRAP_VALUES,
            f"{boot:,} resamples x {s1:,} t1 slots x {n:,} regions",
            "use fewer resamples (history.bootstrap) or regions",
        ),
    ]


def road_estimates(scenario: Scenario) -> list[Estimate]:
    """What a SUMO run of the scenario builds: steps, taxi-seconds, requests, background cars,
    each RHC's LP, the runs, and the model's arrays when it reads one."""
    sim = scenario.simulation
    duration = sim.duration_s
    n = scenario.regions.n
    fleet = scenario.fleet.size
    out = [
        Estimate(
            "s simulated",
            "simulation.begin_s, simulation.end_s",
            duration,
            MAX_SIMULATED_S,
            f"{_number(sim.end_s)} - {_number(sim.begin_s)} s",
            "shorten the window (31 days at most)",
        ),
        Estimate(
            "SUMO steps",
            "simulation.end_s, simulation.step_length_s",
            duration / sim.step_length_s,
            MAX_STEPS,
            f"{_number(duration)} s / {sim.step_length_s:g} s",
            "shorten the window or lengthen the step",
        ),
        Estimate(
            "taxi-seconds",
            "fleet.size, simulation.end_s",
            float(fleet) * duration,
            MAX_TAXI_SECONDS,
            f"{fleet:,} taxis x {_number(duration)} s",
            "use fewer taxis or a shorter window (about a day of wall time at the limit)",
        ),
    ]
    demand = scenario.demand
    if demand.kind == "poisson":
        rates = demand.rates(n)
        out.append(
            Estimate(
                "requests expected",
                "demand.rate_per_region_per_hour, simulation.end_s",
                sum(rates) * duration / 3600,
                MAX_REQUESTS,
                f"{_number(sum(rates))} per hour over {n:,} regions x {duration / 3600:.3g} h",
                "lower the rates or shorten the window",
            )
        )
    background = scenario.background
    if background.scale > 0:
        profile = background.profile or [1.0]
        peak = max(profile)
        out.append(
            Estimate(
                "background cars at most",
                "background.scale, background.vehicles_per_hour, simulation.end_s",
                background.scale * background.vehicles_per_hour * peak * duration / 3600,
                MAX_BACKGROUND_VEHICLES,
                f"{background.scale:g} x {_number(background.vehicles_per_hour)} per hour x "
                f"profile peak {peak:g} x {duration / 3600:.3g} h",
                "lower background.scale or vehicles_per_hour",
            )
        )
    for d in scenario.dispatchers:
        if d.kind in RHC_KINDS and d.method == "scalable":
            out.extend(_scalable_estimates(d, fleet, n))
        elif d.kind in RHC_KINDS:
            T = d.horizon_steps
            out.append(
                Estimate(
                    "LP variables at most",
                    f"dispatchers.{d.name or d.kind}: fleet.size, regions, horizon_steps",
                    float(fleet) * n * T,
                    MAX_LP_VARIABLES,
                    f"{fleet:,} taxis x {n:,} regions x {T} steps",
                    "use fewer taxis, regions or horizon steps, or method: scalable",
                )
            )
            steps = max(1, math.ceil(duration / scenario.dispatch.period_s))
            out.append(
                Estimate(
                    "LP variable-steps at most",
                    f"dispatchers.{d.name or d.kind}: the LP's size, simulation.end_s, "
                    "dispatch.period_s",
                    float(fleet) * n * T * steps,
                    MAX_LP_VARIABLE_STEPS,
                    f"{_number(float(fleet) * n * T)} variables x {steps:,} steps",
                    "use a smaller LP, a shorter window or a longer t2",
                )
            )
    reps = scenario.replications.count if scenario.replications is not None else 1
    out.append(_runs(len(scenario.dispatchers) * reps, "dispatchers, replications"))
    if any(d.kind in RHC_KINDS for d in scenario.dispatchers) or demand.kind != "poisson":
        out.extend(model_estimates(scenario, n))
    return out


def replay_estimates(scenario: ReplayScenario) -> list[Estimate]:
    """What a trace replay builds per day (the traces bound the fleet and the requests)."""
    replay = scenario.replay
    days = len(replay.dates) if isinstance(replay.dates, list) else 31
    out = [_runs(len(scenario.dispatchers) * days, "replay.dates, dispatchers")]
    if any(d.kind in RHC_KINDS for d in scenario.dispatchers):
        out.extend(model_estimates(scenario, scenario.regions.n))
    return out


def _runs(count: int, keys: str) -> Estimate:
    return Estimate(
        "runs", keys, float(count), MAX_RUNS, f"{count:,} runs", "split the work into parts"
    )


def sweep_runs(count: int, source: str) -> Estimate:
    """The runs of a sweep's axes (checked before the runs are made)."""
    return Estimate(
        "runs",
        f"{source}: axes",
        float(count),
        MAX_RUNS,
        "the product of the axes' lengths",
        "split the sweep into parts",
    )


def _scalable_estimates(d: Any, fleet: int, n: int) -> list[Estimate]:
    """The sizes of ``method: scalable``: step 1's flow arcs and the later steps' region LP."""
    label = f"dispatchers.{d.name or d.kind}"
    later = max(d.horizon_steps - 1, 0)
    return [
        Estimate(
            "min-cost flow arcs at most",
            f"{label}: fleet.size, regions",
            float(fleet) * n,
            MAX_FLOW_ARCS,
            f"{fleet:,} taxis x {n:,} regions",
            "use fewer taxis or regions",
        ),
        Estimate(
            "region LP variables at most",
            f"{label}: regions, horizon_steps",
            float(n) * n * later,
            MAX_REGION_LP_VARIABLES,
            f"{n:,} x {n:,} region pairs x {later} later steps",
            "use fewer regions or horizon steps",
        ),
    ]
