"""Command line: ``python -m rhcsumo COMMAND`` (run, validate, sweep, replay, report, learn-demand,
solve, build-network).

User errors print one line and exit with status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from rhcsumo.cli_plant import PLANT_HANDLERS, add_plant_commands
from rhcsumo.errors import RhcsumoError

if TYPE_CHECKING:
    from rhcsumo.config.scenario import Scenario


def _scenario_arguments(command: argparse.ArgumentParser) -> None:
    command.add_argument("scenario", help="scenario YAML file")
    command.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value, e.g. --set dispatch.period_s=300 (repeatable)",
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rhcsumo",
        description="Receding-horizon taxi dispatch co-simulated with SUMO.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="run every dispatcher of a scenario and compare them")
    _scenario_arguments(run)
    run.add_argument(
        "--jobs",
        "-j",
        type=int,
        default=None,
        help="runs at once, one process each (default: min(dispatchers, CPUs))",
    )
    run.add_argument("--no-progress", action="store_true", help="do not show progress bars")
    run.add_argument(
        "--replications",
        metavar="K",
        help="K seeds per date (simulation.seed, seed+1, ...); overrides replications.seeds",
    )
    run.add_argument(
        "--dates",
        metavar="DATE,DATE",
        help="days to replay, e.g. 2008-05-20,2008-05-21; overrides replications.dates",
    )
    run.add_argument(
        "--baseline",
        metavar="LABEL",
        help="the dispatcher of the paired differences; overrides replications.baseline",
    )

    validate = commands.add_parser(
        "validate",
        help="check a scenario and its inputs (network, regions, traces, model) without "
        "starting SUMO; it prepares the requests and the fleet as a run would, which takes "
        "seconds on sf-north (up to half a minute with its traces)",
    )
    _scenario_arguments(validate)

    sweep = commands.add_parser(
        "sweep", help="run a base scenario over axes of parameters; skips completed runs"
    )
    sweep.add_argument("sweep", help="sweep YAML file (base scenario, axes, mode)")
    sweep.add_argument(
        "--jobs", "-j", type=int, default=None, help="dispatcher runs at once (default: CPUs)"
    )
    sweep.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local: processes on this machine (default); dask: a dask.distributed cluster",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="the Dask scheduler, e.g. tcp://10.0.0.5:8786 (with --executor dask)",
    )
    sweep.add_argument("--no-progress", action="store_true", help="do not show progress bars")

    report = commands.add_parser(
        "report", help="report.md and figures of a sweep, or paper.md of replay folders"
    )
    report.add_argument(
        "results",
        metavar="RESULTS_DIR",
        nargs="+",
        help="a sweep's results folder (with results.parquet), or one or more replay folders",
    )
    report.add_argument("--road", metavar="DIR", help="replay folders: SUMO replications")

    replay = commands.add_parser(
        "replay",
        help="the paper's own evaluation: a trace-driven replay without SUMO",
    )
    _scenario_arguments(replay)  # a replay scenario, or a sweep over one
    replay.add_argument("--jobs", "-j", type=int, default=2, help="days replayed at once (2)")
    replay.add_argument("--no-progress", action="store_true", help="do not show progress bars")

    learn = commands.add_parser(
        "learn-demand",
        help="learn the demand and mobility model from historical traces (history section)",
    )
    _scenario_arguments(learn)
    learn.add_argument("--no-progress", action="store_true", help="do not show progress bars")

    solve = commands.add_parser(
        "solve",
        help="solve one dispatch LP instance (.npz, see docs/optimizer.md) and write the result",
    )
    solve.add_argument(
        "instance", help="instance file with P0, W, r, C, alpha, beta [R1 R2 Rtilde]"
    )
    solve.add_argument("--out", required=True, help="result file (.npz) to write")
    solve.add_argument(
        "--method",
        choices=("exact", "scalable"),
        default="exact",
        help="exact: the paper's LP, rounded (default); scalable: integral orders from a "
        "min-cost flow and a region LP (docs/optimizer.md)",
    )
    solve.add_argument(
        "--solver", choices=("clarabel", "highs"), default="clarabel", help="for --method exact"
    )
    solve.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop the solver after this",
    )
    add_plant_commands(commands)
    return parser


def _cmd_run(args: argparse.Namespace) -> int:
    import os

    from rhcsumo.config.loading import load_scenario
    from rhcsumo.experiment.batch import run_scenario
    from rhcsumo.experiment.preflight import check_runs
    from rhcsumo.experiment.replications import (
        replication_overrides,
        replication_runs,
        single_replication,
    )
    from rhcsumo.files import cache_folder, output_folder
    from rhcsumo.report.comparison import comparison_markdown

    if args.jobs is not None and args.jobs < 1:
        raise RhcsumoError(f"--jobs must be >= 1, the number of runs at once (got {args.jobs})")
    replications = replication_overrides(args.replications, args.dates, args.baseline)
    scenario = load_scenario(args.scenario, [*args.overrides, *replications])
    output_folder(scenario.output.folder, "output.folder")
    cache_folder(scenario)
    single = single_replication(scenario)
    # the inputs of every run, as validate checks them, before the first run starts
    if single is None:
        checks = [
            (f"{args.scenario} (replication {_params(run.params)})", run.scenario)
            for run in replication_runs(scenario)
        ]
    else:
        checks = [(str(args.scenario), single)]
    check_runs(checks, show_progress=not args.no_progress and len(checks) > 1)
    if single is None:
        return _run_replications(scenario, args)
    scenario = single
    jobs = args.jobs or min(len(scenario.dispatchers), os.cpu_count() or 1)
    result = run_scenario(scenario, jobs=jobs, show_progress=not args.no_progress)
    summaries = list(result.summaries.values())
    reasons = {s.get("reason") for s in summaries}
    if len(reasons) == 1 and all(
        s.get("status") == "failed" and s.get("failed_in") == "inputs" for s in summaries
    ):
        # every run stopped at one bad input before SUMO started: a user error, not a result
        raise RhcsumoError(reasons.pop())
    print()
    print(comparison_markdown(result.summaries))
    print(f"\nresults: {result.folder}")
    for label, summary in result.summaries.items():
        if summary.get("status") == "skipped":
            print(f"warning: {label} skipped: {summary.get('reason', '')}", file=sys.stderr)
    return 0 if result.all_completed else 1


def _run_replications(scenario: Scenario, args: argparse.Namespace) -> int:
    from rhcsumo.experiment.replications import run_replications

    result = run_replications(scenario, jobs=args.jobs, show_progress=not args.no_progress)
    table = result.table
    failed = table[(table["status"] == "failed") & (table["failed_in"] == "inputs")]
    if len(failed) == len(table) and failed["reason"].nunique() == 1:
        # every run stopped at one bad input before SUMO started: a user error, not a result
        raise RhcsumoError(str(failed["reason"].iloc[0]))
    print()
    print(result.markdown)
    print(f"\nresults: {result.folder} (replications.parquet, comparison.md)")
    skipped = result.table[result.table["status"] == "skipped"]
    for label, reason in dict(zip(skipped["dispatcher"], skipped["reason"], strict=True)).items():
        print(f"warning: {label} skipped: {reason}", file=sys.stderr)
    return 0 if result.all_completed else 1


def _cmd_sweep(args: argparse.Namespace) -> int:
    import os

    from rhcsumo.experiment.executors import DaskExecutor, LocalExecutor
    from rhcsumo.experiment.preflight import check_runs
    from rhcsumo.experiment.sweep import run_sweep
    from rhcsumo.experiment.sweep_spec import load_sweep
    from rhcsumo.files import cache_folder, output_folder

    if args.jobs is not None and args.jobs < 1:
        raise RhcsumoError(f"--jobs must be >= 1 (got {args.jobs})")
    if (args.executor == "dask") != (args.scheduler is not None):
        raise RhcsumoError("--executor dask needs --scheduler ADDRESS, and --scheduler needs it")
    if args.executor == "dask" and args.jobs is not None:
        raise RhcsumoError("--jobs is for the local executor; Dask workers set their --nthreads")
    runs = load_sweep(args.sweep)
    folder = runs[0].scenario.output.folder / Path(args.sweep).stem
    output_folder(folder, f"{args.sweep}: the base scenario's output.folder")
    for scenario in {str(run.scenario.history.cache_dir): run.scenario for run in runs}.values():
        cache_folder(scenario)
    check_runs(
        ((f"{args.sweep} (run {run.run_id}: {_params(run.params)})", run.scenario) for run in runs),
        show_progress=not args.no_progress,
    )
    executor = (
        DaskExecutor(args.scheduler)
        if args.executor == "dask"
        else LocalExecutor(args.jobs or os.cpu_count() or 1)
    )
    result = run_sweep(runs, folder, executor, show_progress=not args.no_progress)
    table = result.table
    bad = table[table["status"] != "completed"] if len(table) else table
    print(
        f"{len(runs)} runs: {result.ran} dispatcher run(s) done now, {result.reused} "
        f"already complete; {len(bad)} not completed"
    )
    print(f"results: {folder / 'results.parquet'} (and results.csv)")
    if len(bad):
        print(f"not completed: {_not_completed(bad)}")
    return 0 if len(bad) == 0 else 1


def _cmd_validate(args: argparse.Namespace) -> int:
    from rhcsumo.validate import validate_command

    return validate_command(args)


def _params(params: dict) -> str:
    from rhcsumo.validate import params_text

    return params_text(params)


def _not_completed(table, shown: int = 5) -> str:
    from rhcsumo.validate import not_completed

    return not_completed(table, shown)


def _cmd_replay(args: argparse.Namespace) -> int:
    from rhcsumo.replay.batch import replay_command

    return replay_command(args.scenario, args.overrides, args.jobs, not args.no_progress)


def _cmd_report(args: argparse.Namespace) -> int:
    from rhcsumo.replay.paper import is_replay_folder, report_replays
    from rhcsumo.report.sweep_report import write_report

    folders = [Path(f) for f in args.results]
    if any(is_replay_folder(f) for f in folders):
        path = report_replays(folders, Path(args.road) if args.road else None)
        print(path.read_text(encoding="utf-8"))
        print(f"report: {path}")
        return 0
    if len(folders) > 1 or args.road:
        raise RhcsumoError("report: one sweep results folder (several only for replay results)")
    report = write_report(folders[0])
    if report.replications is not None:
        print(report.replications + "\n")
    print(f"report: {report.path}")
    for figure in report.figures:
        print(f"figure: {figure}")
    return 0


def _cmd_learn_demand(args: argparse.Namespace) -> int:
    from rhcsumo.config.loading import load_history_scenario
    from rhcsumo.demand.learning import learn_demand
    from rhcsumo.demand.learning_report import summary_lines, write_outputs
    from rhcsumo.files import cache_folder, output_file, output_folder

    scenario = load_history_scenario(args.scenario, args.overrides)
    output_folder(scenario.history_folder, "output.folder")
    cache_folder(scenario)
    output_folder(scenario.model_path.parent, "history.model")
    output_file(scenario.model_path, "history.model")
    result = learn_demand(scenario, progress=not args.no_progress)
    paths = write_outputs(scenario, result)
    for line in summary_lines(result.summary):
        print(line)
    print(f"model: {paths['model']} ({paths['model'].stat().st_size / 1024:.0f} KiB)")
    print(f"tables and plots: {scenario.history_folder}")
    return 0


def _cmd_solve(args: argparse.Namespace) -> int:
    from rhcsumo.control.rhc.instance import load_instance
    from rhcsumo.control.rhc.lp import DispatchLP, save_solution
    from rhcsumo.control.rhc.scalable import solve_scalable
    from rhcsumo.files import output_file

    if args.time_limit is not None and not args.time_limit > 0:  # NaN too
        raise RhcsumoError(f"--time-limit must be > 0 (got {args.time_limit:g})")
    output_file(Path(args.out), "--out")
    instance = load_instance(args.instance)
    if args.method == "scalable":
        solution = solve_scalable(instance, time_limit_s=args.time_limit, label=args.instance)
    else:
        lp = DispatchLP(instance.N, instance.n, instance.T, solver=args.solver)
        solution = lp.solve(instance, label=args.instance, time_limit_s=args.time_limit)
    save_solution(args.out, solution)
    t = solution.telemetry
    print(
        f"{args.instance}: {t.status} ({instance.sizes}); objective {solution.objective:.8g} "
        f"(J_E {solution.J_E:.6g}, J_D {solution.J_D:.6g}); "
        f"rounded {solution.objective_rounded:.8g}, epsilon {solution.alpha_violation:.3g}; "
        f"{t.solver} {t.iterations} {'rounds' if args.method == 'scalable' else 'iterations'}, "
        f"compile {t.compile_time_s:.2f} s, solve {t.solve_time_s:.2f} s -> {args.out}"
    )
    return 0


class _Warnings(logging.Handler):
    """Collects the package's warnings; the CLI prints them once the command has succeeded
    (after an error only the error's one line is printed)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        message = " ".join(record.getMessage().split())
        if message not in self.messages:
            self.messages.append(message)

    def print(self) -> None:
        for message in self.messages:
            print(f"warning: {message}", file=sys.stderr)


def _one_line(exc: BaseException) -> str:
    return " ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handlers = {
        "run": _cmd_run,
        "validate": _cmd_validate,
        "learn-demand": _cmd_learn_demand,
        "sweep": _cmd_sweep,
        "report": _cmd_report,
        "replay": _cmd_replay,
        "solve": _cmd_solve,
        **PLANT_HANDLERS,
    }
    from rhcsumo.experiment.batch import BatchInterrupted
    from rhcsumo.experiment.executors import interrupt_handlers
    from rhcsumo.experiment.sweep import SweepInterrupted

    restore = interrupt_handlers()  # SIGTERM (`kill`, a batch system) stops as Ctrl-C does
    warnings = _Warnings()
    package_log = logging.getLogger("rhcsumo")
    package_log.addHandler(warnings)
    try:
        status = handlers[args.command](args)
        warnings.print()
        return status
    except (BatchInterrupted, SweepInterrupted) as exc:
        print(str(exc), file=sys.stderr)
        return 130
    except RhcsumoError as exc:
        if args.debug:
            raise
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the output went to a pipe that closed (| head): stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    finally:
        package_log.removeHandler(warnings)
        restore()


if __name__ == "__main__":
    sys.exit(main())
