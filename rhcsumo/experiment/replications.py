"""``run`` with replications: every dispatcher on each (date, seed) of the scenario's
``replications`` section, compared with intervals and paired differences.

The replications are a sweep over ``demand.date`` and ``simulation.seed`` (the product, expanded
by :func:`rhcsumo.experiment.sweep_spec.expand`, so each is a :class:`Run` with its run id) and
run by :func:`rhcsumo.experiment.sweep.run_sweep` into the invocation folder: one subfolder per
replication (its run id) and dispatcher, ``results.parquet`` beside them. ``historical`` does not
depend on the seed and runs once per date. Then ``replications.parquet`` / ``.csv`` (one row per
date, seed and dispatcher) and the comparison (:mod:`rhcsumo.report.replications`). One date and
one seed is a single run (:func:`single_replication`), as without the section.
"""

from __future__ import annotations

import datetime
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.loading import validate_scenario
from rhcsumo.config.scenario import Scenario
from rhcsumo.errors import RhcsumoError
from rhcsumo.experiment.batch import BatchInterrupted, new_invocation_folder
from rhcsumo.experiment.executors import LocalExecutor
from rhcsumo.experiment.sweep import SweepInterrupted, run_sweep
from rhcsumo.experiment.sweep_spec import Run, expand
from rhcsumo.experiment.trace_extras import runnable_dispatchers
from rhcsumo.files import write_parquet
from rhcsumo.report.intervals import SEEDLESS_KINDS
from rhcsumo.report.replications import METRICS, write_replication_comparison

TABLE = "replications.parquet"
COLUMNS = (
    "date",
    "seed",
    "dispatcher",
    "kind",
    "status",
    "run_id",
    "folder",
    "begin_s",
    "end_s",
    "failed_in",
    "reason",
)
FINISHED = ("completed", "skipped")  # skipped: needs the traces, which are missing


@dataclass(frozen=True)
class ReplicationResult:
    folder: Path
    table: pd.DataFrame  # replications.parquet
    baseline: str | None
    markdown: str  # the comparison, as printed

    @property
    def all_completed(self) -> bool:
        """Every run completed, or was skipped because it needs the traces, which are missing."""
        return bool(self.table["status"].isin(FINISHED).all())


def replication_overrides(
    replications: str | None, dates: str | None, baseline: str | None
) -> list[str]:
    """``run``'s ``--replications K``, ``--dates D1,D2`` and ``--baseline LABEL`` as overrides
    of the replications section (validated with the scenario); a malformed number or date is
    a one-line RhcsumoError."""
    overrides = []
    if replications is not None:
        text = replications.strip()
        if not (text.isascii() and text.isdigit()) or int(text) < 1:
            raise RhcsumoError(
                f"--replications must be a whole number >= 1, the seeds per date "
                f"(got {replications!r})"
            )
        overrides.append(f"replications.seeds={int(text)}")
    if dates is not None:
        days = [d.strip() for d in dates.split(",")]
        for text in days:
            try:
                if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", text):  # not 20080520 or 2008-W21-2
                    raise ValueError(text)
                datetime.date.fromisoformat(text)
            except ValueError:
                raise RhcsumoError(
                    f"--dates: {text!r} is not a date YYYY-MM-DD; give them comma-separated, "
                    "e.g. --dates 2008-05-20,2008-05-21"
                ) from None
        overrides.append(f"replications.dates={json.dumps(days)}")
    if baseline is not None:
        overrides.append(f"replications.baseline={json.dumps(baseline)}")
    return overrides


def _plain(scenario: Scenario) -> dict:
    """The resolved scenario without its replications section (each run is one replication)."""
    data = scenario.resolved()
    data.pop("replications", None)
    return data


def single_replication(scenario: Scenario) -> Scenario | None:
    """The scenario of its only replication (its date applied, the section dropped), or None
    when it has more than one."""
    reps = scenario.replications
    if reps is None:
        return scenario
    if reps.count > 1:
        return None
    data = _plain(scenario)
    if reps.dates:
        data["demand"]["date"] = reps.dates[0]
    return validate_scenario(data, f"scenario {scenario.name}", Path("."))


def replication_runs(scenario: Scenario) -> list[Run]:
    """One run per (date, seed), ordered by date then seed; a seedless dispatcher
    (``historical``) only in the runs of the first seed."""
    reps = scenario.replications
    base = _plain(scenario)
    seeds = [scenario.simulation.seed + k for k in range(reps.seeds if reps else 1)]
    axes: dict[str, list] = {"demand.date": list(reps.dates)} if reps and reps.dates else {}
    source = f"{scenario.name}: replications"
    runs = expand(base, {**axes, "simulation.seed": seeds[:1]}, source=source)
    seeded = [d for d in base["dispatchers"] if d["kind"] not in SEEDLESS_KINDS]
    if len(seeds) > 1 and seeded:
        rest = {**base, "dispatchers": seeded}
        runs += expand(rest, {**axes, "simulation.seed": seeds[1:]}, source=source)
    return sorted(runs, key=lambda r: (str(_date(r.scenario)), r.scenario.simulation.seed))


def _date(scenario: Scenario) -> str | None:
    return getattr(scenario.demand, "date", None)


def replications_table(
    results: pd.DataFrame, runs: list[Run], skipped: dict[str, str], kinds: dict[str, str]
) -> pd.DataFrame:
    """One row per (date, seed, dispatcher): the sweep's results rows (:data:`COLUMNS` and the
    comparison's metrics) and a ``skipped`` row per replication for each dispatcher left out
    because the traces are missing."""
    rows = results.to_dict("records") if not results.empty else []
    first_seed = min((r.scenario.simulation.seed for r in runs), default=None)
    for run in runs:
        for label, reason in skipped.items():
            if kinds.get(label) in SEEDLESS_KINDS and run.scenario.simulation.seed != first_seed:
                continue
            rows.append(
                {
                    "date": _date(run.scenario),
                    "seed": run.scenario.simulation.seed,
                    "dispatcher": label,
                    "kind": kinds.get(label),
                    "status": "skipped",
                    "run_id": run.run_id,
                    "reason": reason,
                }
            )
    table = pd.DataFrame(rows)
    for column in (*COLUMNS, "demand_source", *METRICS):
        if column not in table:
            table[column] = None
    order = {label: k for k, label in enumerate(kinds)}
    table = table.assign(_order=table["dispatcher"].map(order))
    table = table.sort_values(["date", "seed", "_order"], kind="stable", na_position="first")
    return table[[*COLUMNS, "demand_source", *METRICS]].reset_index(drop=True)


def _write_table(folder: Path, table: pd.DataFrame) -> None:
    write_parquet(folder / TABLE, table)
    tmp = folder / "replications.csv.tmp"
    table.to_csv(tmp, index=False)
    tmp.replace(folder / "replications.csv")


def _results(folder: Path) -> pd.DataFrame:
    path = folder / "results.parquet"
    return pd.read_parquet(path) if path.is_file() else pd.DataFrame()


def run_replications(
    scenario: Scenario, jobs: int | None = None, show_progress: bool = True
) -> ReplicationResult:
    """Every dispatcher on every replication, one process each (``jobs`` at once, default the
    CPUs, at most the runs), into a new invocation folder; then the table and the comparison.
    Ctrl-C keeps what finished (and its comparison) and raises BatchInterrupted."""
    folder = new_invocation_folder(scenario.output.folder, scenario.name)
    kinds = {dispatcher_label(d): d.kind for d in scenario.dispatchers}
    runnable, skipped = runnable_dispatchers(scenario)
    # when nothing can run, the replications only name the rows of the skipped dispatchers
    runs = replication_runs(runnable if runnable.dispatchers else scenario)
    tasks = sum(len(r.scenario.dispatchers) for r in runs) if runnable.dispatchers else 0
    baseline = scenario.baseline
    interrupted = False
    if tasks:
        executor = LocalExecutor(max(1, min(tasks, jobs or os.cpu_count() or 1)))
        try:
            run_sweep(runs, folder, executor, show_progress=show_progress)
        except SweepInterrupted:
            interrupted = True
    table = replications_table(_results(folder) if tasks else pd.DataFrame(), runs, skipped, kinds)
    _write_table(folder, table)
    markdown = write_replication_comparison(folder, table, baseline)
    if interrupted:
        raise BatchInterrupted(folder)
    return ReplicationResult(folder, table, baseline, markdown)
