"""``python -m rhcsumo replay FILE``: every method of a replay scenario on each of its days,
or every variant of a sweep over one (a file with ``base``, ``set`` and ``axes``, as
:mod:`rhcsumo.experiment.sweep_spec`), into a new folder
``<output.folder>/<name>/<UTC timestamp>/``:

- ``<variant>/<date>/<method>/``: ``ticks.parquet`` (each t2 tick: N, n_o and the mismatch of
  the plan and of the realised vacant taxis), ``regions.parquet`` (supply per region of both
  and r^1), ``idle_by_hour.parquet``, and for replayed methods ``legs.parquet``,
  ``requests.parquet`` and for the RHC ``rhc_steps.parquet``; ``summary.json``;
- ``results.parquet`` / ``results.csv``: a row per variant, date and method with its summary;
- ``comparison.md``: each method's mean and 95 % interval over the days, and its change
  against ``historical`` (the traces' own record) paired by day;
- ``paper.md``: the paper's claims beside this replay's figures
  (:mod:`rhcsumo.replay.paper`);
- per variant ``idle-by-hour.png`` and ``shares.png`` (:mod:`rhcsumo.replay.figures`).

The days of a variant run in parallel (``--jobs``); the traces are read once.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import logging
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
from pydantic import ValidationError
from tqdm import tqdm

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.loading import (
    apply_override,
    check_file_kind,
    check_overrides,
    format_validation_error,
    read_yaml,
)
from rhcsumo.config.replay import ReplayScenario
from rhcsumo.errors import ConfigError
from rhcsumo.files import cache_folder, output_folder, write_json, write_parquet

log = logging.getLogger("rhcsumo")


# ----------------------------------------------------------------------------- loading
def validate_replay(data: dict[str, Any], source: str, base_dir: Path) -> ReplayScenario:
    check_file_kind(data, source, "replay")
    try:
        return ReplayScenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, ReplayScenario)) from None


def load_replay(path: str | Path, overrides=()) -> list[tuple[dict[str, Any], ReplayScenario]]:
    """The variants of a replay file: one (no parameters) for a scenario, every combination of
    the axes for a sweep file; each validated before any runs."""
    from rhcsumo.experiment.sweep_spec import expand, read_sweep

    path = Path(path)
    data = read_yaml(path)
    check_overrides(list(overrides))
    if "base" not in data:
        for text in overrides:
            data = apply_override(data, text)
        return [({}, validate_replay(data, str(path), path.resolve().parent))]
    base, axes, mode, base_dir = read_sweep(path)
    for text in overrides:
        base = apply_override(base, text)
    runs = expand(base, axes, mode, str(path), base_dir, validate=validate_replay)
    return [(run.params, run.scenario) for run in runs]


# ----------------------------------------------------------------------------- inputs
def resolve_dates(scenario: ReplayScenario, records: pd.DataFrame) -> list[str]:
    """The scenario's days: its list, or every complete weekday or weekend day of the traces."""
    from rhcsumo.demand import history
    from rhcsumo.demand.model import complete_days

    dates = scenario.replay.dates
    if isinstance(dates, list):
        known = {history.day_label(int(d)) for d in complete_days(records).used}
        missing = [d for d in dates if d not in known]
        if missing:
            raise ConfigError(
                f"replay.dates: {', '.join(missing)} not complete days of the traces "
                f"(they cover {min(known)} to {max(known)})"
            )
        return list(dates)
    used = complete_days(records).used
    weekend = history.is_weekend_day(used)
    chosen = used[weekend] if dates == "weekend" else used[~weekend]
    return [history.day_label(int(d)) for d in chosen]


def _forecast(scenario: ReplayScenario, partition: Any, date: str) -> Any:
    """The forecast of ``date`` by ``history.model`` (a file, ``auto``, ``leave-day-out``)."""
    from rhcsumo.demand.forecast import model_forecast
    from rhcsumo.demand.learning import cached_model
    from rhcsumo.demand.model import DemandModel
    from rhcsumo.experiment.inputs import check_model_regions

    model_kind = scenario.history.model
    if model_kind == "auto":
        path = cached_model(scenario)
    elif model_kind == "leave-day-out":
        path = cached_model(scenario, held_out=date)
    else:
        path = scenario.model_path
    model = DemandModel.load(path)
    check_model_regions(model, partition, path)
    if model_kind == "leave-day-out" and date in model.dates:
        raise ConfigError(f"{path}: learned on {date}, the day it is to forecast")
    forecast = model_forecast(model, date)
    try:
        forecast.check_period(scenario.dispatch.period_s)
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return forecast, model


def _day_task(args: tuple) -> list[dict[str, Any]]:
    """One day of one variant: every method, each written to its folder (a worker process)."""
    from rhcsumo.demand.forecast import true_mobility
    from rhcsumo.replay.run import historical_method, replay_method

    scenario, day, records, partition, forecast, folder = args
    rows = []
    true_C = None
    if any(d.kind == "rhc-oracle" for d in scenario.dispatchers):
        r = day.requests
        frame = pd.DataFrame(
            {
                "time_s": r["time_s"],
                "origin_region": r["region"],
                "destination_region": r["dest_region"],
                "dropoff_outside": r["dest_region"] < 0,
            }
        )
        true_C = true_mobility(frame, partition.n, scenario.dispatch.period_s)
    for cfg in scenario.dispatchers:
        label = dispatcher_label(cfg)
        if cfg.kind == "historical":
            result = historical_method(scenario, records, day, partition, forecast)
        else:
            result = replay_method(scenario, cfg, day, partition, forecast, true_C)
        out = folder / day.date / label
        out.mkdir(parents=True, exist_ok=True)
        for name, table in result.tables.items():
            write_parquet(out / f"{name}.parquet", table)
        summary = {"dispatcher": label, "kind": cfg.kind, **result.summary}
        write_json(out / "summary.json", summary)
        rows.append(summary)
    return rows


def run_replay(
    path: str | Path,
    overrides=(),
    jobs: int = 2,
    out_root: Path | None = None,
    progress: bool = True,
) -> Path:
    """Replay every variant of ``path``; return the results folder."""
    from rhcsumo.demand import history
    from rhcsumo.demand.learning import build_partition
    from rhcsumo.demand.traces import load_traces
    from rhcsumo.replay.day import replay_day
    from rhcsumo.replay.figures import write_figures
    from rhcsumo.replay.paper import write_paper
    from rhcsumo.replay.report import comparison_markdown

    variants = load_replay(path, overrides)
    first = variants[0][1]
    name = Path(path).stem if len(variants) > 1 else first.name
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    for scenario in {id(s): s for _, s in variants}.values():
        cache_folder(scenario)
    base = output_folder(out_root or first.output.folder / name, "output.folder")
    root = base / stamp
    root.mkdir(exist_ok=False)
    started = time.perf_counter()
    cfg = first.history
    traces = load_traces(
        cfg.traces,
        taxis=cfg.taxis,
        area=tuple(cfg.area),
        cache_dir=cfg.cache_dir,
        progress=progress,
    )
    records = traces.records
    events = history.events(records)
    pickups = events[events["kind"] == "pickup"]
    rows: list[dict[str, Any]] = []
    for v, (params, scenario) in enumerate(variants):
        vid = f"v{v:02d}" if params else "base"
        folder = root / vid
        folder.mkdir()
        (folder / "params.json").write_text(json.dumps(params, default=str), encoding="utf-8")
        partition = build_partition(scenario, pickups)
        dates = resolve_dates(scenario, records)
        rep = scenario.replay
        tasks = []
        for date in dates:
            day = replay_day(
                records,
                date,
                rep.begin_s,
                rep.end_s,
                lambda p, part=partition: part.region_of(p, clip=False),
                scenario.history.gap_s,
            )
            # every method needs the forecast: its r^1 is what the mismatch is measured against
            forecast, _ = _forecast(scenario, partition, date)
            tasks.append(
                (
                    scenario,
                    day,
                    _slice(records, date, rep, scenario.history.gap_s),
                    partition,
                    forecast,
                    folder,
                )
            )
        desc = f"replay {vid} ({len(dates)} days)" if params else f"replay ({len(dates)} days)"
        bar = tqdm(total=len(tasks), desc=desc, unit="day", disable=not progress)
        if jobs > 1 and len(tasks) > 1:
            with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
                for day_rows in pool.map(_day_task, tasks):
                    rows.extend({"variant": vid, **_plain(params), **r} for r in day_rows)
                    bar.update()
        else:
            for task in tasks:
                rows.extend({"variant": vid, **_plain(params), **r} for r in _day_task(task))
                bar.update()
        bar.close()
        write_figures(folder)
    results = pd.DataFrame(rows)
    write_parquet(root / "results.parquet", results)
    results.to_csv(root / "results.csv", index=False)
    (root / "comparison.md").write_text(comparison_markdown(results), encoding="utf-8")
    write_paper(root, results, _cv_errors(variants, records, events, pickups))
    wall = time.perf_counter() - started
    write_json(
        root / "timing.json",
        {"wall_time_s": wall, "variants": len(variants), "day_runs": len(results)},
    )
    log.info("replay of %s: %d day runs in %.0f s, into %s", path, len(results), wall, root)
    return root


def _cv_errors(
    variants, records: pd.DataFrame, events: pd.DataFrame, pickups: pd.DataFrame
) -> dict[str, str]:
    """The leave-one-day-out error of the hourly weekday C_hat (the paper's 34.8 %) on each
    variant's regions (once per partition)."""
    from rhcsumo.demand import history
    from rhcsumo.demand.learning import _hourly_cv, build_partition
    from rhcsumo.demand.model import complete_days, place

    trips = None
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    days = complete_days(records).used
    for params, scenario in variants:
        partition = build_partition(scenario, pickups)
        key = json.dumps(partition.to_dict(), sort_keys=True)
        if key not in seen:
            if trips is None:
                trips = history.trips(records, scenario.history.gap_s)
            cfg = scenario.history
            inputs = place(events, trips, partition)
            cv = _hourly_cv(inputs, days, partition.n, cfg.bootstrap, cfg.seed)["weekday"]
            seen[key] = (
                f"{100 * cv['relative_frobenius']:.1f}% (relative Frobenius; "
                f"{100 * cv['total_variation']:.1f}% of trips to a wrong region)"
            )
        label = ", ".join(f"{k}={v}" for k, v in params.items()) or scenario.name
        out[f"{label} ({partition.n} regions)"] = seen[key]
    return out


def replay_command(path: str, overrides, jobs: int, progress: bool) -> int:
    """``python -m rhcsumo replay``: run, then print the comparison and paper.md."""
    from rhcsumo.errors import RhcsumoError

    if jobs < 1:
        raise RhcsumoError(f"--jobs must be at least 1 (got {jobs})")
    root = run_replay(path, overrides, jobs, progress=progress)
    print((root / "comparison.md").read_text(encoding="utf-8"))
    print((root / "paper.md").read_text(encoding="utf-8"))
    print(f"results: {root} (results.parquet, comparison.md, paper.md)")
    return 0


def _slice(records: pd.DataFrame, date: str, rep: Any, gap_s: float) -> pd.DataFrame:
    """The records a worker needs for the traces' own record of the window."""
    from rhcsumo.demand.replay import local_midnight

    midnight = local_midnight(date)
    t = records["time"].to_numpy()
    keep = (t >= midnight + rep.begin_s - gap_s) & (t <= midnight + rep.end_s + 4 * 3600)
    return records[keep].reset_index(drop=True)


def _plain(params: dict[str, Any]) -> dict[str, Any]:
    return {k: (json.dumps(v) if isinstance(v, list | dict) else v) for k, v in params.items()}
