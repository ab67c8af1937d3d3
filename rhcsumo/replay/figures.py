"""The replay's figures, the paper's Figures 4 and 6 redone: idle distance per hour by method
(``idle-by-hour.png``) and each region's share of the plan's vacant taxis against its share of
the forecast requests (``shares.png``), each a mean over the days, per variant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # no pyplot: no global backend or figure state


def _tables(folder: Path, name: str) -> dict[str, list[pd.DataFrame]]:
    """``name``.parquet of every (date, method) of a variant folder, by method."""
    out: dict[str, list[pd.DataFrame]] = {}
    for path in sorted(folder.glob(f"*/*/{name}.parquet")):
        out.setdefault(path.parent.name, []).append(pd.read_parquet(path))
    return out


def idle_figure(folder: Path) -> Path | None:
    tables = _tables(folder, "idle_by_hour")
    if not tables:
        return None
    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot()
    for label, frames in tables.items():
        hourly = pd.concat(frames).groupby("hour")["idle_deg"].mean()
        ax.plot(hourly.index, hourly.to_numpy(), marker="o", ms=3, label=label)
    days = max(len(f) for f in tables.values())
    ax.set(
        xlabel="hour of the day",
        ylabel="idle distance, city-wide [degrees]",
        title=f"Idle distance per hour (mean over {days} days)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path = folder / "idle-by-hour.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def shares_figure(folder: Path) -> Path | None:
    tables = _tables(folder, "regions")
    if not tables:
        return None
    fig = Figure(figsize=(9, 4.5))
    ax = fig.add_subplot()
    labels = list(tables)
    width = 0.8 / (len(labels) + 1)
    demand = None
    for k, label in enumerate(labels):
        frame = pd.concat(tables[label])
        frame = frame.assign(
            supply=frame["plan_supply"] / frame.groupby("time_s")["plan_supply"].transform("sum"),
            demand=frame["predicted"] / frame.groupby("time_s")["predicted"].transform("sum"),
        )
        per_region = frame.groupby("region")[["supply", "demand"]].mean()
        x = per_region.index.to_numpy()
        ax.bar(x + k * width, per_region["supply"], width, label=f"{label}: plan's vacant taxis")
        demand = per_region["demand"]
    if demand is not None:
        x = demand.index.to_numpy()
        ax.bar(x + len(labels) * width, demand, width, color="black", label="forecast requests")
    ax.set(
        xlabel="region",
        ylabel="share of the city",
        title="Supply and demand by region (mean share over the t2 ticks and days)",
    )
    ax.set_xticks(np.arange(len(demand)) + 0.4 if demand is not None else [])
    ax.set_xticklabels([str(r) for r in (demand.index if demand is not None else [])])
    ax.legend(fontsize=7)
    path = folder / "shares.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def write_figures(folder: Path) -> list[Path]:
    """Both figures of a variant folder (the ones it has data for)."""
    return [p for p in (idle_figure(folder), shares_figure(folder)) if p is not None]
