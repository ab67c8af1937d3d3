"""``python -m rhcsumo validate FILE``: a scenario, a sweep file, a trace replay scenario (or a
sweep over one), a learn-demand scenario or a calibration file, checked as the command that
runs it would check it before its first run, without simulating (the sumo binary checks the
options for one step; docs/errors.md, "Where errors are found")."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from rhcsumo.errors import RhcsumoError


def validate_command(args: argparse.Namespace) -> int:
    import tempfile

    from rhcsumo.config.dispatchers import dispatcher_label
    from rhcsumo.config.limits import road_estimates, summary
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.experiment.batch import network_file_for
    from rhcsumo.experiment.preflight import check_scenario
    from rhcsumo.experiment.trace_extras import runnable_dispatchers
    from rhcsumo.files import cache_folder, output_folder

    kind = _file_kind(Path(args.scenario))
    if kind in ("replay", "replay-sweep"):
        return _validate_replay(args)
    if kind == "sweep":
        return _validate_sweep(args)
    if kind == "history":
        return _validate_history(args)
    if kind == "calibration":
        return _validate_calibration(args)
    scenario = load_scenario(args.scenario, args.overrides)
    output_folder(scenario.output.folder, "output.folder", create=False)
    cache_folder(scenario, create=False)
    scenario, skipped = runnable_dispatchers(scenario)
    for label, reason in skipped.items():
        print(f"warning: {label} would be skipped: {reason}", file=sys.stderr)
    # the inputs as a run prepares them before SUMO starts: network, regions, demand, fleet,
    # and each dispatcher's setup (the RHC's forecast and stations)
    with tempfile.TemporaryDirectory(prefix="rhcsumo-validate-") as tmp, _ModelChoice() as model:
        inputs = check_scenario(scenario, network_file_for(scenario, Path(tmp)))
    sim = scenario.simulation
    labels = ", ".join(dispatcher_label(d) for d in scenario.dispatchers)
    network = scenario.network.path or f"generated {scenario.network.generator.kind}"
    empty = sum(edges.size == 0 for edges in inputs.region_edges)
    print(
        f"{args.scenario}: valid scenario {scenario.name!r}: {sim.duration_s:g} s simulated, "
        f"{scenario.fleet.size} taxis, {scenario.regions.n} regions, network {network}, "
        f"dispatchers: {labels}"
    )
    print(
        f"inputs: {len(inputs.requests)} requests (from {inputs.demand_source}), "
        f"{len(inputs.taxi_ids)} taxis, {inputs.partition.n} regions"
        + (f" ({empty} without a taxi-usable edge)" if empty else "")
        + f", {inputs.network.n_edges} taxi-usable edges"
    )
    if inputs.demand_source == "records":
        from rhcsumo.demand.sources.placement import counts_line

        print(counts_line(inputs.counts, inputs.samples))
    for line in model.lines[:1]:
        print(line)
    print(f"estimated: {summary(road_estimates(scenario))}")
    reps = scenario.replications
    if reps is not None and reps.count > 1:
        from rhcsumo.experiment.preflight import check_runs
        from rhcsumo.experiment.replications import replication_runs

        check_runs(  # every replication's inputs, as run checks them
            (
                (f"{args.scenario} (replication {params_text(run.params)})", run.scenario)
                for run in replication_runs(scenario)
            ),
            show_progress=False,
        )
        dates = ", ".join(reps.dates) if reps.dates else "demand.date"
        print(
            f"replications: {reps.count} per dispatcher (dates {dates}; {reps.seeds} seed(s) "
            f"each from {sim.seed}); paired differences against {scenario.baseline}"
        )
    return 0


def _file_kind(path: Path) -> str:
    """``sweep``, ``replay-sweep`` (a sweep whose base has a replay section), ``replay``,
    ``history`` (a learn-demand scenario: history and none of the sections a run needs) or
    ``road``, from one reading of the file (and of a sweep's base)."""
    from rhcsumo.config.loading import RUN_SECTIONS, read_yaml

    data = read_yaml(path)
    if "levers" in data and "fit_dates" in data:
        return "calibration"

    def replay(data: dict) -> bool:
        return "replay" in data and "simulation" not in data

    if "base" in data and "axes" in data:
        if not isinstance(data["base"], str):
            return "sweep"  # load_sweep names what is wrong with base
        try:
            base = read_yaml((path.resolve().parent / data["base"]).resolve())
        except RhcsumoError:
            return "sweep"
        return "replay-sweep" if replay(base) else "sweep"
    if replay(data):
        return "replay"
    has_run = any(key in data for key in RUN_SECTIONS)
    return "history" if "history" in data and not has_run else "road"


def _validate_calibration(args: argparse.Namespace) -> int:
    """A calibration file: every scenario it will run that is known before it starts."""
    from rhcsumo.experiment.calibration import planned_scenarios

    if args.overrides:
        raise RhcsumoError(f"{args.scenario}: --set is not for a calibration file; edit its set")
    plans = planned_scenarios(args.scenario)
    print(f"{args.scenario}: valid calibration: {len(plans)} runs known before it starts")
    return 0


def _validate_history(args: argparse.Namespace) -> int:
    from rhcsumo.config.limits import check_sizes, model_estimates, summary
    from rhcsumo.config.loading import load_history_scenario
    from rhcsumo.files import cache_folder, output_folder

    scenario = load_history_scenario(args.scenario, args.overrides)
    estimates = model_estimates(scenario, scenario.regions.n)
    check_sizes(estimates)
    output_folder(scenario.history_folder, "output.folder", create=False)
    cache_folder(scenario, create=False)
    print(
        f"{args.scenario}: valid learn-demand scenario {scenario.name!r}: {scenario.regions.n} "
        f"regions, t1 {scenario.history.slot_s} s, traces {scenario.history.traces}; the model "
        f"goes to {scenario.model_path}"
    )
    print(f"estimated: {summary(estimates)}")
    return 0


def _validate_sweep(args: argparse.Namespace) -> int:
    """``validate`` of a sweep file: every run validated and its inputs checked, as ``sweep``
    does before its first run."""
    from rhcsumo.experiment.preflight import check_runs
    from rhcsumo.experiment.sweep_spec import load_sweep
    from rhcsumo.files import output_folder

    if args.overrides:
        raise RhcsumoError("validate: --set is for scenario files; put a sweep's values in set:")
    runs = load_sweep(args.scenario)
    output_folder(runs[0].scenario.output.folder, "output.folder", create=False)
    prepared = check_runs(
        (f"{args.scenario} (run {run.run_id}: {params_text(run.params)})", run.scenario)
        for run in runs
    )
    tasks = sum(len(run.scenario.dispatchers) for run in runs)
    print(
        f"{args.scenario}: valid sweep of {len(runs)} runs ({tasks} dispatcher runs); "
        f"{prepared} distinct input(s) prepared and checked"
    )
    return 0


def _validate_replay(args: argparse.Namespace) -> int:
    """``validate`` of a replay scenario or a sweep over one: every variant as ``replay``
    validates it, and what it will build (``replay`` checks the days against the traces,
    which it reads)."""
    from rhcsumo.config.limits import replay_estimates, summary
    from rhcsumo.files import cache_folder, output_folder
    from rhcsumo.replay.batch import load_replay

    variants = load_replay(args.scenario, args.overrides)
    first = variants[0][1]
    output_folder(first.output.folder, "output.folder", create=False)
    cache_folder(first, create=False)
    methods = ", ".join(d.name or d.kind for d in first.dispatchers)
    dates = first.replay.dates
    every = {"weekdays": "every weekday", "weekend": "every weekend day"}
    days = ", ".join(dates) if isinstance(dates, list) else f"{every[dates]} of the traces"
    print(
        f"{args.scenario}: valid replay scenario {first.name!r}: {len(variants)} variant(s), "
        f"{first.regions.n} regions, methods: {methods}; days: {days}"
    )
    print(f"estimated: {summary(replay_estimates(first))}")
    return 0


def params_text(params: dict) -> str:
    from rhcsumo.errors import clip

    return ", ".join(f"{k}={clip(v, 40, quote=False)}" for k, v in params.items())


def not_completed(table, shown: int = 5) -> str:
    """The runs that did not complete, with why, on one line (the first ``shown``)."""
    from rhcsumo.errors import clip

    parts = []
    for row in table.head(shown).itertuples():
        where = f" in {row.failed_in}" if isinstance(getattr(row, "failed_in", None), str) else ""
        reason = clip(getattr(row, "reason", "") or "", 160, quote=False)
        parts.append(f"{row.folder} {row.status}{where}: {reason}")
    more = f"; and {len(table) - shown} more (results.csv)" if len(table) > shown else ""
    return "; ".join(parts) + more


class _ModelChoice(logging.Handler):
    """Collects the line that :func:`rhcsumo.demand.learning.model_file_for_run` logs when it
    chooses a run's demand model (the file and its days), for ``validate`` to print."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.lines: list[str] = []
        self._logger = logging.getLogger("rhcsumo.demand.learning")
        self._level = self._logger.level

    def __enter__(self) -> _ModelChoice:
        self._logger.addHandler(self)
        self._logger.setLevel(logging.INFO)
        return self

    def __exit__(self, *exc: object) -> None:
        self._logger.removeHandler(self)
        self._logger.setLevel(self._level)

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno == logging.INFO and record.getMessage().startswith("demand model: "):
            self.lines.append(record.getMessage())
