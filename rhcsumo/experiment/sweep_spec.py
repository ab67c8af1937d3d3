"""Sweeps: a base scenario expanded over axes into runs (pure), each with a stable run id.

A sweep file::

    base: sf-north-short.yaml          # a scenario file, relative to the sweep file
    set:                               # optional: values changed in the base for every run
      simulation.end_s: 64800
    mode: product                      # every combination (default), or zip: the i-th values
    axes:
      dispatchers.rhc.beta_per_km: [0, 0.005, 0.02]   # a dispatcher by its name (or kind)
      simulation.seed: {start: 1, stop: 4}           # a range: 1, 2, 3 (stop excluded)
      regions.grid: [[2, 2], [4, 4]]

Axis keys are the dotted key paths of ``--set``: list indices are allowed, but a dispatcher is
named by its ``name`` (or kind), since a position silently points at another one when the list
is reordered; a position works only when the scenario has a single dispatcher. A range is
``{start, stop, step (1)}`` with ``stop`` excluded, or ``{start, stop, num}`` with ``num``
evenly spaced values including both ends. Every run is validated as a scenario before any
starts, so a bad axis value fails at once with the run it belongs to.

A run's id is the first 12 hex digits of the SHA-256 of its resolved scenario as canonical JSON
(sorted keys) without ``output``: the same parameters give the same id on any machine, so a
rerun can skip what is done.

``python -m rhcsumo sweep SWEEP.yaml [--jobs N | --executor dask --scheduler ADDR]`` runs
every dispatcher of every run as a task of its own (one process each,
:mod:`rhcsumo.experiment.executors`) into
``<base output.folder>/<sweep name>/<run id>/<dispatcher>/``, skips what is complete, and writes
``results.parquet`` / ``results.csv`` (:func:`run_sweep`); ``python -m rhcsumo report`` turns
those into figures (:mod:`rhcsumo.report`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import date, datetime
from pathlib import Path
from typing import Any

import numpy as np

from rhcsumo.config.limits import MAX_RUNS
from rhcsumo.config.loading import (
    based_on,
    check_overlaps,
    parse_key_path,
    read_yaml,
    set_value,
    validate_scenario,
)
from rhcsumo.config.scenario import Scenario
from rhcsumo.errors import ConfigError, clip

MODES = ("product", "zip")


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its axis values, its validated scenario and its id."""

    params: dict[str, Any]
    scenario: Scenario  # (a ReplayScenario for the trace replay's sweeps)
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
            f"{where}: a range is {{start, stop, step}} or {{start, stop, num}} (got {clip(spec)})"
        )
    start, stop = spec["start"], spec["stop"]
    for name in ("start", "stop", "step", "num"):
        value = spec.get(name, 1)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise ConfigError(f"{where}: {name} must be a finite number (got {clip(value)})")
    if "num" in spec:
        num = spec["num"]
        if not isinstance(num, int) or num < 1:
            raise ConfigError(f"{where}: num must be an integer >= 1 (got {num!r})")
        _check_runs(num, where)
        values = np.linspace(start, stop, num)
    else:
        step = spec.get("step", 1)
        if step == 0 or (stop - start) * step < 0:
            raise ConfigError(f"{where}: step {step} never gets from {start} to {stop}")
        count = (stop - start) / step
        if not math.isfinite(count) or count > MAX_RUNS:
            raise ConfigError(
                f"{where}: {count:,.3g} runs, more than the limit of {MAX_RUNS:,}; split the "
                "sweep into parts"
            )
        values = np.arange(start, stop, step)
        if values.size == 0:
            raise ConfigError(f"{where}: the range is empty")
    integral = all(isinstance(v, int) for v in (start, stop, spec.get("step", 1)))
    if integral and "num" not in spec:
        return [int(v) for v in values]
    return [float(v) for v in values]


def _check_runs(count: int, where: str) -> None:
    """ConfigError when an axis, or the axes together, make more runs than a command may."""
    if count > MAX_RUNS:
        raise ConfigError(
            f"{where}: {count:,} runs, more than the limit of {MAX_RUNS:,}; split the sweep "
            "into parts"
        )


def combinations(
    axes: dict[str, list[Any]], mode: str, source: str = "sweep"
) -> list[dict[str, Any]]:
    """Every parameter set of the axes: the product, or the i-th value of each (zip)."""
    keys = list(axes)
    if mode == "zip":
        sizes = {len(v) for v in axes.values()}
        if len(sizes) > 1:
            lengths = ", ".join(f"{k}: {len(v)}" for k, v in axes.items())
            raise ConfigError(f"{source}: mode zip needs axes of one length (got {lengths})")
        return [dict(zip(keys, values, strict=True)) for values in zip(*axes.values(), strict=True)]
    if mode != "product":
        raise ConfigError(
            f"{source}: unknown sweep mode {clip(mode)}; choose one of: {', '.join(MODES)}"
        )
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
    validate: Callable[[dict[str, Any], str, Path], Any] = validate_scenario,
) -> list[Run]:
    """The runs of a sweep over a raw base scenario mapping, each validated (pure) by
    ``validate`` (a road scenario's, or the trace replay's)."""
    if not isinstance(axes, dict) or not axes:
        raise ConfigError(f"{source}: axes must be a mapping of key paths to values")
    for key in axes:
        if not isinstance(key, str):
            raise ConfigError(
                f"{source}: axes keys are dotted key paths such as fleet.size (got {clip(key)})"
            )
    values = {key: axis_values(key, spec, source) for key, spec in axes.items()}
    paths = {key: parse_key_path(key, f"{source}: axes.{clip(key)}") for key in values}
    if mode == "product":
        _check_runs(math.prod(len(v) for v in values.values()), f"{source}: the axes together")
    else:
        _check_runs(max(len(v) for v in values.values()), f"{source}: the axes")
    check_overlaps(list(paths.values()), source)
    runs: list[Run] = []
    seen: dict[str, dict[str, Any]] = {}
    for params in combinations(values, mode, source):
        data = base
        for key, value in params.items():
            data = set_value(data, paths[key], value, f"{source}: axes.{key}")
        label = ", ".join(f"{k}={clip(v, 40, quote=False)}" for k, v in params.items())
        scenario = validate(data, f"{source} (run {label})", base_dir)
        rid = run_id(scenario)
        if rid in seen:
            raise ConfigError(
                f"{source}: runs {clip(seen[rid])} and {clip(params)} are the same scenario; an "
                "axis has no effect or repeats a value"
            )
        seen[rid] = params
        runs.append(Run(params, scenario, rid))
    total = sum(len(run.scenario.dispatchers) for run in runs)
    _check_runs(total, f"{source}: {len(runs):,} variants x their dispatchers")
    return runs


def load_sweep(path: str | Path) -> list[Run]:
    """Read a sweep file and expand it (every run validated before any starts)."""
    base, axes, mode, base_dir = read_sweep(path)
    return expand(base, axes, mode, str(path), base_dir)


def read_sweep(path: str | Path) -> tuple[dict[str, Any], Any, str, Path]:
    """A sweep file's base scenario (as a mapping, its ``set`` applied), axes, mode and the
    base's folder (what its paths are relative to)."""
    path = Path(path)
    data = read_yaml(path)
    unknown = sorted(set(data) - {"base", "set", "axes", "mode"})
    if unknown:
        raise ConfigError(
            f"{path}: unknown key(s) {', '.join(unknown)}; allowed: base, set, axes, mode"
        )
    if "base" not in data or "axes" not in data:
        raise ConfigError(f"{path}: a sweep needs 'base' (a scenario file) and 'axes'")
    if not isinstance(data["base"], str) or not data["base"].strip():
        raise ConfigError(
            f"{path}: base must be the path of a scenario file (got {clip(data['base'])})"
        )
    base, base_dir = based_on(path, data["base"], data.get("set"))
    return base, data["axes"], data.get("mode", "product"), base_dir
