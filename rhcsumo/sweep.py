"""Sweeps: a base scenario expanded over axes into runs (pure), each with a stable run id.

A sweep file::

    base: sf-north-short.yaml          # a scenario file, relative to the sweep file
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

``python -m rhcsumo sweep SWEEP.yaml [--jobs N]`` runs the scenarios one after another (each
one's dispatchers in parallel, one process each) into ``<base output.folder>/<sweep name>/<run
id>/`` and skips runs that are complete (:func:`run_sweep`). A Dask executor and the report
are not built yet.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from rhcsumo.config import (
    Scenario,
    parse_override,
    read_yaml,
    set_value,
    validate_scenario,
)
from rhcsumo.errors import ConfigError

MODES = ("product", "zip")


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its axis values, its validated scenario and its id."""

    params: dict[str, Any]
    scenario: Scenario
    run_id: str


def axis_values(key: str, spec: Any, source: str) -> list[Any]:
    """The values of one axis: a non-empty list, or a range mapping (see the module doc)."""
    where = f"{source}: axes.{key}"
    if isinstance(spec, list):
        if not spec:
            raise ConfigError(f"{where}: an axis needs at least one value")
        return spec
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
    unknown = sorted(set(data) - {"base", "axes", "mode"})
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {', '.join(unknown)}; allowed: base, axes, mode")
    if "base" not in data or "axes" not in data:
        raise ConfigError(f"{path}: a sweep needs 'base' (a scenario file) and 'axes'")
    base_path = (path.resolve().parent / str(data["base"])).resolve()
    base = read_yaml(base_path)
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
    "mean_speed_mps",
    "taxi_mean_speed_mps",
    "background_mean_speed_mps",
    "time_loss_total_h",
    "teleports",
    "rhc_failed",
    "rhc_slow",
    "wall_time_s",
)


@dataclass(frozen=True)
class SweepResult:
    folder: Path
    table: pd.DataFrame
    ran: int
    skipped: int


def _cell(value: Any) -> Any:
    """Scalars as they are; lists and mappings as JSON text (one column type per parameter)."""
    return json.dumps(value) if isinstance(value, list | dict) else value


def run_sweep(
    runs: list[Run], folder: Path, jobs: int = 1, show_progress: bool = True
) -> SweepResult:
    """Run what is not complete yet, one scenario after another (its dispatchers in parallel).

    A run is complete when ``<folder>/<run id>/complete.json`` exists; it is written atomically
    after every dispatcher of the run completed, so a killed sweep loses only the run in flight.
    A run folder without it (killed, or a dispatcher failed) is moved aside to
    ``<run id>.incomplete-<UTC time>`` (never deleted) and the run is done again.
    """
    from rhcsumo.batch import run_scenario
    from rhcsumo.files import write_json, write_parquet

    folder.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    ran = skipped = 0
    bar = tqdm(total=len(runs), desc="sweep", unit="run", disable=not show_progress)
    for run in runs:
        target = folder / run.run_id
        marker = target / COMPLETE
        if marker.is_file():
            summaries = json.loads(marker.read_text(encoding="utf-8"))["summaries"]
            skipped += 1
        else:
            if target.exists():
                stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
                target.rename(folder / f"{run.run_id}.incomplete-{stamp}")
            result = run_scenario(run.scenario, jobs=jobs, show_progress=False, folder=target)
            summaries = result.summaries
            if result.all_completed:
                write_json(
                    marker, {"run_id": run.run_id, "params": run.params, "summaries": summaries}
                )
            ran += 1
        for label, summary in summaries.items():
            rows.append(
                {
                    "run_id": run.run_id,
                    **{key: _cell(value) for key, value in run.params.items()},
                    "dispatcher": label,
                    **{key: summary.get(key) for key in TABLE_METRICS},
                }
            )
        bar.update()
    bar.close()
    table = pd.DataFrame(rows)
    write_parquet(folder / "results.parquet", table)
    tmp = folder / "results.csv.tmp"
    table.to_csv(tmp, index=False)
    tmp.replace(folder / "results.csv")
    return SweepResult(folder, table, ran, skipped)
