"""Running a sweep: every dispatcher run as a task, resumed per dispatcher run, and the results
table (the expansion is :mod:`rhcsumo.experiment.sweep_spec`).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.scenario import Scenario
from rhcsumo.errors import RhcsumoError
from rhcsumo.experiment.batch import RUN_BAR_FORMAT
from rhcsumo.experiment.executors import SUMMARY, DaskExecutor, LocalExecutor, Task
from rhcsumo.experiment.sweep_spec import Run
from rhcsumo.files import write_json, write_parquet
from rhcsumo.report.comparison import COMPARISON_ROWS, write_comparison

# ----------------------------------------------------------------------------- running

log = logging.getLogger("rhcsumo")
COMPLETE = "complete.json"
# Summary keys copied into the sweep's table beside the parameters.
TABLE_METRICS = (
    "status",
    "requests_total",
    "requests_served",
    "service_rate",
    "wait_mean_s",
    "wait_p95_s",
    "idle_km",
    "vacant_km",
    "to_pickup_km",
    "occupied_km",
    "mismatch_mean",
    "taxis",
    "mean_speed_mps",
    "taxi_mean_speed_mps",
    "background_mean_speed_mps",
    "time_loss_total_h",
    "teleports",
    "teleports_jam",
    "rhc_failed",
    "rhc_failed_infeasible",
    "rhc_failed_numerical",
    "rhc_slow",
    "wall_time_s",
    "peak_rss_mb",
    "failed_in",
    "reason",
)
# and every metric of the comparison (the replications' table and intervals read them)
TABLE_METRICS += tuple(k for k, _, _ in COMPARISON_ROWS if k and k not in TABLE_METRICS)


class SweepInterrupted(RhcsumoError):
    """Ctrl-C during a sweep: finished runs are kept, the ones in flight recorded what they had."""

    def __init__(self, folder: Path) -> None:
        super().__init__(
            f"interrupted; finished runs are kept in {folder}, and running the sweep again "
            "continues with the rest"
        )
        self.folder = folder


@dataclass(frozen=True)
class SweepResult:
    folder: Path
    table: pd.DataFrame
    ran: int  # dispatcher runs done by this call
    reused: int  # dispatcher runs found complete and not done again


def _cell(value: Any) -> Any:
    """Scalars as they are; lists and mappings as JSON text (one column type per parameter)."""
    return json.dumps(value) if isinstance(value, list | dict) else value


def context_columns(scenario: Scenario, label: str) -> dict[str, Any]:
    """What identifies a dispatcher run beyond the swept keys (the report groups by these)."""
    cfg = next(d for d in scenario.dispatchers if dispatcher_label(d) == label)
    regions = scenario.regions
    shape = {
        "grid": lambda: f"{regions.rows}x{regions.cols}",
        "kmeans": lambda: f"kmeans{regions.kmeans}",
        "geojson": lambda: f"geojson{regions.n}",
        "zones": lambda: f"zones{regions.n}",
        "h3": lambda: f"h3r{regions.h3}",
    }[regions.kind]()
    return {
        "kind": cfg.kind,
        "date": getattr(scenario.demand, "date", None),
        "seed": scenario.simulation.seed,
        "begin_s": scenario.simulation.begin_s,
        "end_s": scenario.simulation.end_s,
        "period_s": scenario.dispatch.period_s,
        "regions": shape,
        "n_regions": regions.n,
        "beta_per_km": getattr(cfg, "beta_per_km", math.nan),
        "alpha_m": getattr(cfg, "alpha_m", math.nan),
        "horizon_steps": getattr(cfg, "horizon_steps", math.nan),
    }


def completed_summary(run_dir: Path) -> dict[str, Any] | None:
    """The summary of a dispatcher run that completed, else None (missing, failed, half-written:
    ``summary.json`` is the last file a run writes, atomically)."""
    try:
        summary = json.loads((run_dir / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return summary if summary.get("status") == "completed" else None


def _marker_summaries(marker: Path) -> dict[str, dict[str, Any]] | None:
    """The summaries a run's ``complete.json`` records, or None when there is none or it is
    unreadable (then the run's dispatcher folders are looked at one by one)."""
    try:
        summaries = json.loads(marker.read_text(encoding="utf-8"))["summaries"]
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning(
            "%s is unreadable (%s); checking the run's dispatcher runs instead", marker, exc
        )
        return None
    return summaries if isinstance(summaries, dict) else None


def _stamp() -> str:
    return datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")


def _aside(run_dir: Path) -> Path:
    """A free name beside ``run_dir`` to move it to: ``<name>.incomplete-<UTC time>[-k]``."""
    base = run_dir.with_name(f"{run_dir.name}.incomplete-{_stamp()}")
    candidate, k = base, 1
    while candidate.exists():
        k += 1
        candidate = base.with_name(f"{base.name}-{k}")
    return candidate


def run_sweep(
    runs: list[Run],
    folder: Path,
    executor: LocalExecutor | DaskExecutor,
    show_progress: bool = True,
) -> SweepResult:
    """Run every dispatcher run of the sweep that is not complete yet; write the results table.

    Layout: ``<folder>/<run id>/<dispatcher>/`` per dispatcher run, with the run's comparison in
    ``<folder>/<run id>/`` and ``complete.json`` there once every dispatcher of the run
    completed. A dispatcher run counts as done when its ``summary.json`` says completed; any
    other folder of it (killed, failed, interrupted) is moved aside to
    ``<dispatcher>.incomplete-<UTC time>`` (never deleted) and the run is done again. A killed
    sweep therefore loses only the dispatcher runs in flight.
    """
    folder.mkdir(parents=True, exist_ok=True)
    by_run = {run.run_id: run for run in runs}
    labels = {run.run_id: [dispatcher_label(d) for d in run.scenario.dispatchers] for run in runs}
    summaries: dict[str, dict[str, dict[str, Any]]] = {run.run_id: {} for run in runs}
    tasks: list[Task] = []
    for run in runs:
        target = folder / run.run_id
        marker = target / COMPLETE
        recorded = _marker_summaries(marker)
        if recorded is not None:
            summaries[run.run_id] = recorded
            continue
        target.mkdir(exist_ok=True)
        write_json(target / "params.json", {"params": run.params})
        network = run.scenario.network.path
        resolved = run.scenario.resolved()
        for label in labels[run.run_id]:
            run_dir = target / label
            done = completed_summary(run_dir)
            if done is not None:
                summaries[run.run_id][label] = done
                continue
            if run_dir.exists():
                run_dir.rename(_aside(run_dir))
            tasks.append(
                Task(
                    f"{run.run_id}/{label}",
                    resolved,
                    label,
                    None if network is None else str(network),
                    run_dir,
                )
            )
    reused = sum(len(s) for s in summaries.values())

    progress = _SweepProgress(len(tasks), runs[0].scenario.simulation.duration_s, show_progress)

    def done(task: Task, summary: dict[str, Any]) -> None:
        rid = task.run_dir.parent.name  # <folder>/<run id>/<label>
        summaries[rid][task.label] = summary
        progress.finished(task.key, summary.get("status", "failed"))
        if len(summaries[rid]) == len(labels[rid]):
            _finish_run(by_run[rid], folder / rid, labels[rid], summaries[rid])

    try:
        executor.run(tasks, progress.update, done)
    except KeyboardInterrupt:
        write_results(folder, runs, summaries)
        raise SweepInterrupted(folder) from None
    finally:
        progress.close()
    table = write_results(folder, runs, summaries)
    return SweepResult(folder, table, ran=len(tasks), reused=reused)


def _finish_run(
    run: Run, target: Path, labels: list[str], summaries: dict[str, dict[str, Any]]
) -> None:
    """A run whose dispatchers all ended: its comparison, and ``complete.json`` if all completed."""
    ordered = {label: summaries[label] for label in labels}
    write_comparison(target, ordered)
    if all(s.get("status") == "completed" for s in ordered.values()):
        write_json(
            target / COMPLETE, {"run_id": run.run_id, "params": run.params, "summaries": ordered}
        )


def results_table(runs: list[Run], summaries: dict[str, dict[str, dict[str, Any]]]) -> pd.DataFrame:
    """One row per dispatcher run that has a summary: parameters, context and metrics."""
    rows: list[dict[str, Any]] = []
    for run in runs:
        for label in (dispatcher_label(d) for d in run.scenario.dispatchers):
            summary = summaries.get(run.run_id, {}).get(label)
            if summary is None:
                continue
            rows.append(
                {
                    "run_id": run.run_id,
                    "dispatcher": label,
                    "folder": f"{run.run_id}/{label}",
                    **{key: _cell(value) for key, value in run.params.items()},
                    **context_columns(run.scenario, label),
                    **{key: summary.get(key) for key in TABLE_METRICS},
                }
            )
    return pd.DataFrame(rows)


def write_results(
    folder: Path, runs: list[Run], summaries: dict[str, dict[str, dict[str, Any]]]
) -> pd.DataFrame:
    """``results.parquet`` and ``results.csv`` in ``folder``, each written atomically."""
    table = results_table(runs, summaries)
    write_parquet(folder / "results.parquet", table)
    tmp = folder / "results.csv.tmp"
    table.to_csv(tmp, index=False)
    tmp.replace(folder / "results.csv")
    return table


class _SweepProgress:
    """A bar for the sweep (dispatcher runs done) and one per run in flight (simulated time)."""

    def __init__(self, total: int, duration_s: float, show: bool) -> None:
        self.show = show
        self.duration_s = duration_s
        self.overall = tqdm(total=total, desc="sweep", unit="run", disable=not show, position=0)
        self.bars: dict[str, tqdm] = {}
        self.free: list[int] = []
        self.positions: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    def update(self, key: str, elapsed_s: float) -> None:
        bar = self.bars.get(key)
        if bar is None:
            position = self.free.pop(0) if self.free else len(self.bars) + 1
            bar = tqdm(
                total=self.duration_s,
                desc=f"{key:>24}",
                unit="sim s",
                position=position,
                leave=False,
                disable=not self.show,
                bar_format=RUN_BAR_FORMAT,
            )
            self.bars[key] = bar
            self.positions[key] = position
        bar.update(elapsed_s - bar.n)

    def finished(self, key: str, status: str) -> None:
        bar = self.bars.pop(key, None)
        if bar is not None:
            self.free.append(self.positions.pop(key))
            self.free.sort()
            bar.close()
        self.counts[status] = self.counts.get(status, 0) + 1
        self.overall.set_postfix(self.counts, refresh=False)
        self.overall.update()

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.overall.close()
