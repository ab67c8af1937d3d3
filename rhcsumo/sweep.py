"""Sweeps: a base scenario expanded over axes into runs (pure), each with a stable run id.

A sweep file::

    base: sf-north-short.yaml          # a scenario file, relative to the sweep file
    set:                               # optional: values changed in the base for every run
      simulation.end_s: 64800
    mode: product                      # every combination (default), or zip: the i-th values
    axes:
      dispatchers.2.beta_per_km: [0, 0.005, 0.02]
      simulation.seed: {start: 1, stop: 4}           # a range: 1, 2, 3 (stop excluded)
      regions.grid: [[2, 2], [4, 4]]

Axis keys are the dotted key paths of ``--set`` (list indices allowed). A range is
``{start, stop, step (1)}`` with ``stop`` excluded, or ``{start, stop, num}`` with ``num``
evenly spaced values including both ends. Every run is validated as a scenario before any
starts, so a bad axis value fails at once with the run it belongs to.

A run's id is the first 12 hex digits of the SHA-256 of its resolved scenario as canonical JSON
(sorted keys) without ``output``: the same parameters give the same id on any machine, so a
rerun can skip what is done.

``python -m rhcsumo sweep SWEEP.yaml [--jobs N | --executor dask --scheduler ADDR]`` runs
every dispatcher of every run as a task of its own (one process each, :mod:`rhcsumo.executors`)
into ``<base output.folder>/<sweep name>/<run id>/<dispatcher>/``, skips what is complete, and
writes ``results.parquet`` / ``results.csv`` (:func:`run_sweep`); ``python -m rhcsumo report``
turns those into figures (:mod:`rhcsumo.report`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from datetime import UTC, date, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from rhcsumo.batch import RUN_BAR_FORMAT, write_comparison
from rhcsumo.config import (
    Scenario,
    dispatcher_label,
    parse_override,
    read_yaml,
    set_value,
    validate_scenario,
)
from rhcsumo.errors import ConfigError, RhcsumoError
from rhcsumo.executors import SUMMARY, DaskExecutor, LocalExecutor, Task
from rhcsumo.files import write_json, write_parquet

MODES = ("product", "zip")


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its axis values, its validated scenario and its id."""

    params: dict[str, Any]
    scenario: Scenario
    run_id: str


def _plain(value: Any) -> Any:
    """YAML's dates as ISO text (as the scenario keeps them), so parameters are plain JSON."""
    if isinstance(value, datetime | date):
        return value.isoformat()
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def axis_values(key: str, spec: Any, source: str) -> list[Any]:
    """The values of one axis: a non-empty list, or a range mapping (see the module doc)."""
    where = f"{source}: axes.{key}"
    if isinstance(spec, list):
        if not spec:
            raise ConfigError(f"{where}: an axis needs at least one value")
        return [_plain(value) for value in spec]
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: expected a list of values or a range {{start, stop, ...}}")
    unknown = sorted(set(spec) - {"start", "stop", "step", "num"})
    if unknown or "start" not in spec or "stop" not in spec or {"step", "num"} <= set(spec):
        raise ConfigError(
            f"{where}: a range is {{start, stop, step}} or {{start, stop, num}} (got {spec})"
        )
    start, stop = spec["start"], spec["stop"]
    if "num" in spec:
        num = spec["num"]
        if not isinstance(num, int) or num < 1:
            raise ConfigError(f"{where}: num must be an integer >= 1 (got {num!r})")
        values = np.linspace(start, stop, num)
    else:
        step = spec.get("step", 1)
        if step == 0 or (stop - start) * step < 0:
            raise ConfigError(f"{where}: step {step} never gets from {start} to {stop}")
        values = np.arange(start, stop, step)
        if values.size == 0:
            raise ConfigError(f"{where}: the range is empty")
    integral = all(isinstance(v, int) for v in (start, stop, spec.get("step", 1)))
    if integral and "num" not in spec:
        return [int(v) for v in values]
    return [float(v) for v in values]


def combinations(axes: dict[str, list[Any]], mode: str) -> list[dict[str, Any]]:
    """Every parameter set of the axes: the product, or the i-th value of each (zip)."""
    keys = list(axes)
    if mode == "zip":
        sizes = {len(v) for v in axes.values()}
        if len(sizes) > 1:
            lengths = ", ".join(f"{k}: {len(v)}" for k, v in axes.items())
            raise ConfigError(f"mode zip needs axes of one length (got {lengths})")
        return [dict(zip(keys, values, strict=True)) for values in zip(*axes.values(), strict=True)]
    if mode != "product":
        raise ConfigError(f"unknown sweep mode {mode!r}; choose one of: {', '.join(MODES)}")
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*axes.values())]


def run_id(scenario: Scenario) -> str:
    """12 hex digits from the resolved scenario without ``output`` (stable across machines)."""
    resolved = scenario.resolved()
    resolved.pop("output", None)
    text = json.dumps(resolved, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def expand(
    base: dict[str, Any],
    axes: dict[str, Any],
    mode: str = "product",
    source: str = "sweep",
    base_dir: Path = Path("."),
) -> list[Run]:
    """The runs of a sweep over a raw base scenario mapping, each validated (pure)."""
    if not isinstance(axes, dict) or not axes:
        raise ConfigError(f"{source}: axes must be a mapping of key paths to values")
    values = {key: axis_values(key, spec, source) for key, spec in axes.items()}
    runs: list[Run] = []
    seen: dict[str, dict[str, Any]] = {}
    for params in combinations(values, mode):
        data = base
        for key, value in params.items():
            path, _ = parse_override(f"{key}=0")
            data = set_value(data, path, value, f"{source}: axes.{key}")
        label = ", ".join(f"{k}={v}" for k, v in params.items())
        scenario = validate_scenario(data, f"{source} (run {label})", base_dir)
        rid = run_id(scenario)
        if rid in seen:
            raise ConfigError(
                f"{source}: runs {seen[rid]} and {params} are the same scenario; an axis has "
                "no effect or repeats a value"
            )
        seen[rid] = params
        runs.append(Run(params, scenario, rid))
    return runs


def load_sweep(path: str | Path) -> list[Run]:
    """Read a sweep file and expand it (every run validated before any starts)."""
    path = Path(path)
    data = read_yaml(path)
    unknown = sorted(set(data) - {"base", "set", "axes", "mode"})
    if unknown:
        raise ConfigError(
            f"{path}: unknown key(s) {', '.join(unknown)}; allowed: base, set, axes, mode"
        )
    if "base" not in data or "axes" not in data:
        raise ConfigError(f"{path}: a sweep needs 'base' (a scenario file) and 'axes'")
    base_path = (path.resolve().parent / str(data["base"])).resolve()
    base = read_yaml(base_path)
    fixed = data.get("set") or {}
    if not isinstance(fixed, dict):
        raise ConfigError(f"{path}: set must be a mapping of key paths to values")
    for key, value in fixed.items():
        key_path, _ = parse_override(f"{key}=0")
        base = set_value(base, key_path, value, f"{path}: set.{key}")
    return expand(base, data["axes"], data.get("mode", "product"), str(path), base_path.parent)


# ----------------------------------------------------------------------------- running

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


def _stamp() -> str:
    return datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")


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
        if marker.is_file():
            summaries[run.run_id] = json.loads(marker.read_text(encoding="utf-8"))["summaries"]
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
                run_dir.rename(target / f"{label}.incomplete-{_stamp()}")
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
