"""``python -m rhcsumo calibrate FILE``: the plant held against the traces, lever by lever.

Every evaluation is a sweep of the base scenario over the fitted (or judged) dates with the
plant's overrides, run as any sweep is (one process per run, resumed when the folder exists:
``<output.folder>/<name>/evaluations/<step>/``). Its runs' plant checks
(``plant_rides.parquet``, :mod:`rhcsumo.output.plant`) are pooled over the days
(:func:`rhcsumo.report.calibration.pool_rides`). The steps:

1. the plant before (``start``), on the fitted days;
2. each lever in order, on top of the ones before: fixed values (``set``), or a value fitted by
   the secant method on the pooled median ride-time ratio (``search``, :func:`secant_search`);
3. each lever alone on the plant before (the first lever alone is step 2's first);
4. the plant before and the calibrated plant on the judged days, and the calibrated plant in
   the other windows.

It writes ``calibration.json`` (every evaluation), ``calibration.md``
(:func:`rhcsumo.report.calibration.calibration_page`), ``calibrated.yaml`` (the overrides of the
calibrated plant) and ``ride_times.png``.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from rhcsumo.config.calibration import SearchConfig, load_calibration
from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.loading import parse_key_path, set_value
from rhcsumo.errors import ConfigError, RhcsumoError
from rhcsumo.experiment.executors import LocalExecutor
from rhcsumo.experiment.sweep import run_sweep
from rhcsumo.experiment.sweep_spec import expand
from rhcsumo.files import write_json
from rhcsumo.report.calibration import calibration_page, pool_rides, ride_time_figure

log = logging.getLogger("rhcsumo")


def secant_search(
    ratio_at: Callable[[float], float], cfg: SearchConfig, ratio_before: float
) -> tuple[float, list[tuple[float, float]]]:
    """The value whose ride-time ratio is nearest 1, by the secant method from
    ``(cfg.before, ratio_before)`` and ``cfg.first``; every value tried with its ratio."""
    points = [(cfg.before, ratio_before)]
    tried: list[tuple[float, float]] = []
    x = cfg.first
    for _ in range(cfg.max_evaluations):
        x = round(min(cfg.high, max(cfg.low, x)), cfg.digits)
        if any(x == t for t, _ in tried):
            break
        ratio = ratio_at(x)
        tried.append((x, ratio))
        points.append((x, ratio))
        if abs(ratio - 1) <= cfg.tolerance:
            break
        (x0, r0), (x1, r1) = points[-2], points[-1]
        if r1 == r0:
            break
        x = x1 + (1 - r1) * (x1 - x0) / (r1 - r0)
    best = min(tried, key=lambda p: abs(p[1] - 1))
    return best[0], tried


@dataclass
class _Context:
    path: Path
    base: dict[str, Any]
    base_dir: Path
    folder: Path
    executor: LocalExecutor
    show_progress: bool


def _slug(label: str) -> str:
    return re.sub(r"[^a-z0-9.]+", "-", label.lower()).strip("-")


def _runs(
    path: Path | str,
    base: dict[str, Any],
    base_dir: Path,
    label: str,
    overrides: dict[str, Any],
    dates: list[str],
) -> list[Any]:
    """The base scenario with ``overrides``, one run per date, checked to have the one
    dispatcher that runs SUMO a calibration needs."""
    data = base
    for key, value in overrides.items():
        where = f"{path}: {label}: {key}"
        data = set_value(data, parse_key_path(key, where), value, where)
    runs = expand(data, {"demand.date": list(dates)}, source=f"{path} ({label})", base_dir=base_dir)
    dispatchers = runs[0].scenario.dispatchers
    if len(dispatchers) != 1 or dispatchers[0].kind == "historical":
        raise ConfigError(
            f"{path}: the base scenario of a calibration has one dispatcher that runs SUMO "
            "(nearest, say); give it dispatchers: [{kind: nearest}] in set"
        )
    return runs


def _evaluate(ctx: _Context, label: str, overrides: dict[str, Any], dates: list[str]) -> dict:
    """One plant on some days: the sweep's runs, their plant checks pooled."""
    runs = _runs(ctx.path, ctx.base, ctx.base_dir, label, overrides, dates)
    folder = ctx.folder / "evaluations" / _slug(label)
    result = run_sweep(runs, folder, ctx.executor, show_progress=ctx.show_progress)
    bad = result.table[result.table["status"] != "completed"] if len(result.table) else []
    if len(bad):
        raise RhcsumoError(
            f"calibration step {label!r}: {len(bad)} run(s) did not complete; see {folder}"
        )
    frames, summaries = [], []
    for run in runs:
        # the dispatcher's own folder: a resumed sweep keeps unfinished ones beside it
        run_dir = folder / run.run_id / dispatcher_label(run.scenario.dispatchers[0])
        summaries.append(pd.read_json(run_dir / "summary.json", typ="series"))
        rides_file = run_dir / "plant_rides.parquet"
        if rides_file.is_file():
            frames.append(pd.read_parquet(rides_file).assign(date=run.scenario.demand.date))
    rides = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if rides.empty:
        raise RhcsumoError(
            f"calibration step {label!r}: no ride has a traced twin (the traces are needed, "
            f"and trace demand); see {folder}"
        )
    table = pd.DataFrame(summaries)
    trips = float(table["vehicles_total"].sum())

    def mean(key: str, factor: float = 1.0) -> float:
        return float(pd.to_numeric(table.get(key), errors="coerce").mean()) * factor

    out = {
        "label": label,
        "overrides": overrides,
        "dates": list(dates),
        "folder": str(folder),
        "pooled": pool_rides(rides),
        "teleports": int(table["teleports"].sum()),
        "teleports_jam": int(table.get("teleports_jam", pd.Series([0])).sum()),
        "vehicle_trips": int(trips),
        "teleports_per_1000": 1000 * float(table["teleports"].sum()) / trips if trips else 0.0,
        "speeds": {
            key: mean(f"plant_{key}")
            for key in (
                "sumo_occupied_moving_kmh",
                "trace_occupied_moving_kmh",
                "sumo_vacant_moving_kmh",
                "trace_vacant_moving_kmh",
            )
        }
        | {
            "background_kmh": mean("background_mean_speed_mps", 3.6),
            "taxi_kmh": mean("taxi_mean_speed_mps", 3.6),
            "served": float(table["requests_served"].sum()),
            "requests": float(table["requests_total"].sum()),
            "wait_mean_s": mean("wait_mean_s"),
        },
    }
    q = out["pooled"]["time_ratio"]
    hours = ", ".join(
        f"{h} h {v['time_ratio']['p50']:.3f}" for h, v in out["pooled"]["by_hour"].items()
    )
    print(
        f"{label}: ride-time ratio {q['p50']:.3f} ({q['p25']:.2f}-{q['p75']:.2f}); {hours}; "
        f"teleports {out['teleports']}",
        flush=True,
    )
    return {**out, "rides_frame": rides}


def planned_scenarios(path: str | Path) -> list[tuple[str, Any]]:
    """Every scenario a calibration will run that is known before it starts, validated (a
    search lever at its ``low``, ``first`` and ``high``): what ``validate`` checks."""
    spec, base, base_dir = load_calibration(path)
    plans: list[tuple[str, dict[str, Any], list[str]]] = [("before", dict(spec.start), [])]
    current = dict(spec.start)
    for lever in spec.levers:
        if lever.set is not None:
            current = {**current, **lever.set}
            plans.append((lever.name, dict(current), []))
            continue
        for x in (lever.search.low, lever.search.first, lever.search.high):
            plans.append(
                (f"{lever.name} {x:g}", {**current, **dict.fromkeys(lever.search.keys, x)}, [])
            )
        current = {**current, **dict.fromkeys(lever.search.keys, lever.search.first)}
    plans += [("calibrated, judged", current, list(spec.judge_dates))]
    plans += [
        (f"calibrated, {w.name}", {**current, **w.set}, list(w.dates)) for w in spec.extra_windows
    ]
    out = []
    for label, overrides, dates in plans:
        runs = _runs(path, base, base_dir, label, overrides, dates or list(spec.fit_dates))
        out += [(f"{label}, {run.scenario.demand.date}", run.scenario) for run in runs]
    return out


def _ratio(ev: dict[str, Any]) -> float:
    return float(ev["pooled"]["time_ratio"]["p50"])


def run_calibration(path: str | Path, jobs: int | None, show_progress: bool = True) -> int:
    """Run a calibration file; 0 when every judged (else fitted) hour is within the target."""
    from rhcsumo.config.loading import validate_scenario

    spec, base, base_dir = load_calibration(path)
    path = Path(path)
    scenario = validate_scenario(base, str(path), base_dir)
    folder = scenario.output.folder / (spec.name or path.stem)
    folder.mkdir(parents=True, exist_ok=True)
    ctx = _Context(
        path,
        base,
        base_dir,
        folder,
        LocalExecutor(jobs or os.cpu_count() or 1),
        show_progress,
    )
    fit = list(spec.fit_dates)
    start = _evaluate(ctx, "before", dict(spec.start), fit)
    steps, current, lever_values = [start], dict(spec.start), {}
    for lever in spec.levers:
        if lever.set is not None:
            values = dict(lever.set)
            ev = _evaluate(ctx, lever.name, {**current, **values}, fit)
        else:
            found: dict[float, dict[str, Any]] = {}

            def ratio_at(x: float, lever=lever, found=found) -> float:
                keys = dict.fromkeys(lever.search.keys, x)
                found[x] = _evaluate(ctx, f"{lever.name} {x:g}", {**current, **keys}, fit)
                return _ratio(found[x])

            value, tried = secant_search(ratio_at, lever.search, _ratio(steps[-1]))
            values = dict.fromkeys(lever.search.keys, value)
            ev = {**found[value], "tried": {f"{x:g}": ratio for x, ratio in tried}}
        ev["about"] = lever.about
        lever_values[lever.name] = values
        current.update(values)
        steps.append(ev)
    alone = [{**steps[1], "label": spec.levers[0].name}]
    for lever in spec.levers[1:]:
        alone.append(
            _evaluate(ctx, f"{lever.name} alone", {**spec.start, **lever_values[lever.name]}, fit)
        )
    judged = []
    if spec.judge_dates:
        judged = [
            _evaluate(ctx, "before, judged", dict(spec.start), list(spec.judge_dates)),
            _evaluate(ctx, "calibrated, judged", current, list(spec.judge_dates)),
        ]
    extra = [
        _evaluate(ctx, f"calibrated, {w.name}", {**current, **w.set}, list(w.dates))
        for w in spec.extra_windows
    ]
    result = {
        "name": spec.name or path.stem,
        "fit_dates": fit,
        "judge_dates": list(spec.judge_dates),
        "target": list(spec.target),
        "steps": steps,
        "alone": alone,
        "judged": judged,
        "extra": extra,
        "calibrated": current,
    }
    frames = {
        ev["label"]: ev.pop("rides_frame")
        for ev in [*steps, *alone, *judged, *extra]
        if "rides_frame" in ev
    }
    write_json(folder / "calibration.json", result)
    (folder / "calibration.md").write_text(calibration_page(result), encoding="utf-8")
    (folder / "calibrated.yaml").write_text(
        yaml.safe_dump(current, sort_keys=True), encoding="utf-8"
    )
    shown = judged or [steps[0], steps[-1]]
    ride_time_figure(folder / "ride_times.png", {ev["label"]: frames[ev["label"]] for ev in shown})
    print(
        f"calibration: {folder / 'calibration.md'} (and calibration.json, calibrated.yaml, "
        "ride_times.png)"
    )
    lo, hi = spec.target
    final = judged[-1] if judged else steps[-1]
    hours = final["pooled"]["by_hour"].values()
    return 0 if all(lo <= h["time_ratio"]["p50"] <= hi for h in hours) else 1
