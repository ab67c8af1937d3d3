"""Figures of a comparison over replications: mean and 95% interval over the replications of
each method (:func:`rhcsumo.report.intervals.mean_interval`), from the run folders' tables.

- ``idle_per_hour.png``: idle km per local hour (``steps.parquet`` ``idle_km_total`` at the hour
  marks, :func:`rhcsumo.report.plots.idle_km_per_hour`; ``idle_by_hour.parquet`` for
  ``historical``).
- ``supply_demand_ratio.png``: per region, the share of the slot's realised requests
  (``slots.parquet`` ``requests``), of the plan's supply (``plan_supply``) and of the supply
  measured on the road (``mean_supply``, vacant taxis averaged over the slot's ticks); per slot
  ``x_j / sum_j x_j`` over the slots where the sum is > 0, averaged over the slots of a run.
- ``mismatch_since_plan.png``: the mismatch against the realised requests at every matching tick
  (``steps.parquet`` ``mismatch_realised``) against the time since the slot's plan
  (``since_plan_s``), averaged over the slots of a run.

Each figure is computed per run first, then over the replications (the ``historical`` method's
replicate is the date). A figure whose columns no run has is skipped, with a note saying why.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

from rhcsumo.report.intervals import SEEDLESS_KINDS, mean_interval
from rhcsumo.report.plots import idle_km_per_hour

DPI = 110
SHARES = (("plan_supply", "plan"), ("mean_supply", "road"))


def _columns(path: Path) -> list[str]:
    import pyarrow.parquet as pq

    return list(pq.read_schema(path).names)


def run_idle_by_hour(run: Path, begin_s: float = 0.0) -> pd.DataFrame | None:
    """A run's idle km per local hour (``hour``, ``value``); None without its table."""
    if (run / "steps.parquet").is_file():
        steps = pd.read_parquet(run / "steps.parquet", columns=["time_s", "idle_km_total"])
        hourly = idle_km_per_hour(steps)
        hourly = hourly[hourly.index >= begin_s // 3600]  # a step exactly at begin_s
    elif (run / "idle_by_hour.parquet").is_file():
        hourly = pd.read_parquet(run / "idle_by_hour.parquet").groupby("hour")["idle_km"].sum()
    else:
        return None
    return pd.DataFrame({"hour": hourly.index.astype(int), "value": hourly.to_numpy(float)})


def run_shares(run: Path, begin_s: float = 0.0) -> pd.DataFrame | None:
    """A run's mean shares per region over its slots: ``region``, ``form`` (``requests``,
    ``plan``, ``road``), ``value``; None without ``requests`` and one supply column."""
    path = run / "slots.parquet"
    if not path.is_file():
        return None
    have = _columns(path)
    forms = [("requests", "requests"), *((c, f) for c, f in SHARES if c in have)]
    if "requests" not in have or len(forms) == 1:
        return None
    slots = pd.read_parquet(path, columns=["slot", "region", *(c for c, _ in forms)])
    frames = []
    for column, form in forms:
        wide = slots.pivot_table(index="slot", columns="region", values=column, aggfunc="sum")
        total = wide.sum(axis=1)
        shares = wide[total > 0].div(total[total > 0], axis=0).mean()
        frames.append(pd.DataFrame({"region": shares.index, "form": form, "value": shares}))
    return pd.concat(frames, ignore_index=True)


def run_mismatch_since_plan(run: Path, begin_s: float = 0.0) -> pd.DataFrame | None:
    """A run's mean ``mismatch_realised`` by ``since_plan_s`` over its slots (``since_s``,
    ``value``); None without the columns."""
    path = run / "steps.parquet"
    if not path.is_file() or not {"since_plan_s", "mismatch_realised"} <= set(_columns(path)):
        return None
    steps = pd.read_parquet(path, columns=["since_plan_s", "mismatch_realised"]).dropna()
    since = steps["since_plan_s"].round(6)
    curve = steps.groupby(since)["mismatch_realised"].mean()
    return pd.DataFrame({"since_s": curve.index.to_numpy(float), "value": curve.to_numpy(float)})


def per_run(
    folder: Path, table: pd.DataFrame, read: Callable[[Path, float], pd.DataFrame | None]
) -> pd.DataFrame:
    """``read(run folder, begin_s)`` for every completed row of the table, tagged with its
    dispatcher, kind, date and seed, stacked (empty when no run has the table)."""
    done = table[table["status"] == "completed"] if "status" in table else table
    frames = []
    for record in done.to_dict("records"):
        frame = read(folder / str(record["folder"]), float(record.get("begin_s") or 0.0))
        if frame is not None and not frame.empty:
            tags = {k: record.get(k) for k in ("dispatcher", "kind", "date", "seed")}
            frames.append(frame.assign(**tags))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def over_replications(frame: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """``mean``, ``half_width`` and ``n`` of ``value`` over the replications, per ``by``
    (``dispatcher`` first); a seedless kind's runs of one date are averaged first."""
    seed = frame["seed"].where(~frame["kind"].isin(SEEDLESS_KINDS))
    keyed = frame.assign(seed=seed)
    per = keyed.groupby([*by, "date", "seed"], dropna=False, sort=False)["value"].mean()
    rows = []
    for key, values in per.groupby(level=list(range(len(by))), sort=False):
        mean, half, n = mean_interval(values)
        key = key if isinstance(key, tuple) else (key,)
        rows.append({**dict(zip(by, key, strict=True)), "mean": mean, "half_width": half, "n": n})
    return pd.DataFrame(rows, columns=[*by, "mean", "half_width", "n"])


def _error(stats: pd.DataFrame) -> np.ndarray:
    return stats["half_width"].fillna(0).to_numpy(float)


def plot_idle_per_hour(stats: pd.DataFrame, path: Path) -> Path:
    """Grouped bars per local hour, one per method, with the 95% interval as error bars."""
    labels = list(dict.fromkeys(stats["dispatcher"]))
    hours = sorted(stats["hour"].unique())
    x = np.arange(len(hours))
    width = 0.8 / len(labels)
    fig = Figure(figsize=(max(6.5, 1.5 + 0.5 * len(hours) * len(labels)), 4.5))
    fig.set_layout_engine("constrained")
    ax = fig.subplots()
    for k, label in enumerate(labels):
        part = stats[stats["dispatcher"] == label].set_index("hour").reindex(hours)
        offset = x + (k - (len(labels) - 1) / 2) * width
        ax.bar(offset, part["mean"].fillna(0), width, yerr=_error(part), capsize=2, label=label)
    ax.set_xticks(x, [f"{int(h) % 24:02d}:00" for h in hours])
    ax.set(title="Idle (empty) distance per hour", xlabel="local hour", ylabel="idle km")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=DPI)
    return path


def plot_shares(stats: pd.DataFrame, path: Path) -> Path:
    """Per region and method a hatched bar (the plan's supply share) beside a solid one (on the
    road), and the request share as a black tick over the pair; 95% intervals as error bars."""
    labels = list(dict.fromkeys(stats["dispatcher"]))
    regions = sorted(stats["region"].unique())
    x = np.arange(len(regions))
    width = 0.8 / (2 * len(labels))
    fig = Figure(figsize=(min(18.0, max(7.0, 0.45 * len(regions) * len(labels) + 2)), 4.8))
    fig.set_layout_engine("constrained")
    ax = fig.subplots()
    for k, label in enumerate(labels):
        part = stats[stats["dispatcher"] == label]
        left = x + (2 * k - (2 * len(labels) - 1) / 2) * width
        colour = f"C{k % 10}"
        for shift, (_, form) in enumerate(SHARES):
            bars = part[part["form"] == form].set_index("region").reindex(regions)
            if bars["mean"].isna().all():
                continue
            ax.bar(
                left + shift * width,
                bars["mean"].fillna(0),
                width,
                yerr=_error(bars),
                capsize=1.5,
                color=colour,
                alpha=0.55 if form == "plan" else 1.0,
                hatch="//" if form == "plan" else None,
                label=f"{label}, {form}",
            )
        ticks = part[part["form"] == "requests"].set_index("region").reindex(regions)
        centre = left + width / 2
        ax.hlines(ticks["mean"], centre - width, centre + width, colors="black", linewidth=2)
        ax.errorbar(centre, ticks["mean"], yerr=_error(ticks), fmt="none", ecolor="black")
    ax.plot([], [], color="black", linewidth=2, label="request share")
    ax.set_xticks(x, [str(int(j)) for j in regions])
    ax.set(
        title="Supply share against request share per region (mean over slots)",
        xlabel="region j",
        ylabel="share of the city-wide total",
    )
    ax.set_ylim(0, min(1.0, ax.get_ylim()[1]))  # shares; an interval past 1 is cut off
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.savefig(path, dpi=DPI)
    return path


def plot_mismatch_since_plan(stats: pd.DataFrame, path: Path) -> Path:
    """One line per method: the mismatch against the minutes since the plan, with its band."""
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    for label, part in stats.groupby("dispatcher", sort=False):
        part = part.sort_values("since_s")
        minutes = part["since_s"] / 60
        line = ax.plot(minutes, part["mean"], marker=".", label=label)[0]
        low, high = part["mean"] - _error(part), part["mean"] + _error(part)
        ax.fill_between(minutes, low, high, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set(
        title="Mismatch against the realised requests, by time since the orders",
        xlabel="time since the slot's plan [min]",
        ylabel="sum_j |v_j/N - r_j/R|",
    )
    ax.set_ylim(0, min(2.0, ax.get_ylim()[1]))  # the mismatch is in [0, 2]
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=DPI)
    return path


FIGURES = (
    (
        "idle_per_hour.png",
        run_idle_by_hour,
        ["dispatcher", "hour"],
        plot_idle_per_hour,
        "steps.parquet (idle_km_total) or idle_by_hour.parquet",
    ),
    (
        "supply_demand_ratio.png",
        run_shares,
        ["dispatcher", "form", "region"],
        plot_shares,
        "slots.parquet with requests and plan_supply or mean_supply",
    ),
    (
        "mismatch_since_plan.png",
        run_mismatch_since_plan,
        ["dispatcher", "since_s"],
        plot_mismatch_since_plan,
        "steps.parquet with since_plan_s and mismatch_realised",
    ),
)


def write_replication_figures(
    folder: Path, table: pd.DataFrame, prefix: str = ""
) -> tuple[list[Path], list[str]]:
    """The figures (``prefix`` + name) in ``folder`` from the runs the table lists (their
    ``folder`` relative to it), and a note per figure skipped."""
    written, notes = [], []
    for name, read, by, plot, needs in FIGURES:
        values = per_run(folder, table, read)
        if values.empty:
            notes.append(
                f"{prefix}{name} not drawn: no completed run has {needs} (an older version?)"
            )
            continue
        written.append(plot(over_replications(values, by), folder / f"{prefix}{name}"))
    return written, notes
