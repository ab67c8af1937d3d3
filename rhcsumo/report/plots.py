"""Figures of a comparison: what people would rather look at than read."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure  # no pyplot: no global backend or figure state


def _legend(ax: Axes, **kwargs: Any) -> None:
    """A legend where the axes has labelled artists (an empty one makes matplotlib warn, e.g.
    the wait panel of a run without requests)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


_PLOTTED = {
    "steps": ("time_s", "vacant", "idle_km_total"),
    "requests": ("wait_s",),
    "slots": ("slot", "start_s", "mismatch"),
}


def _run_tables(run: Path) -> tuple[pd.DataFrame, ...] | None:
    """A run's steps, requests and slots tables, or None when one is missing, unreadable or
    lacks a plotted column (a run that failed before its first step writes empty tables)."""
    found = []
    for name, columns in _PLOTTED.items():
        try:
            frame = pd.read_parquet(run / f"{name}.parquet")
        except (OSError, ValueError):
            return None
        if any(column not in frame.columns for column in columns):
            return None
        found.append(frame)
    steps, requests, slots = found
    if steps.empty:
        return None
    return steps, requests, slots.drop_duplicates("slot")


def plot_comparison(folder: Path, labels: list[str]) -> Path | None:
    """``comparison.png`` beside the runs: vacant taxis, cumulative idle km, wait distribution and
    mismatch per slot, one line per dispatcher. Runs without tables are left out; None if none."""
    tables = {label: _run_tables(folder / label) for label in labels}
    runs = {label: found for label, found in tables.items() if found is not None}
    if not runs:
        return None
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    (ax_vacant, ax_idle), (ax_wait, ax_mismatch) = axes
    for label, (steps, requests, slots) in runs.items():
        minutes = steps["time_s"] / 60
        ax_vacant.plot(minutes, steps["vacant"], label=label)
        ax_idle.plot(minutes, steps["idle_km_total"], label=label)
        waits = np.sort(requests["wait_s"].dropna().to_numpy())
        if waits.size:
            ax_wait.step(
                waits / 60, np.arange(1, waits.size + 1) / len(requests), where="post", label=label
            )
        ax_mismatch.plot(slots["start_s"] / 60, slots["mismatch"], marker="o", label=label)
    ax_vacant.set(title="Vacant taxis", xlabel="time [min]", ylabel="taxis")
    ax_idle.set(title="Idle (empty) distance, cumulative", xlabel="time [min]", ylabel="km")
    ax_wait.set(
        title="Pickup wait (share of all requests served within)",
        xlabel="wait [min]",
        ylabel="share of requests",
        ylim=(0, 1),
    )
    ax_mismatch.set(
        title="Supply-demand mismatch per dispatch slot",
        xlabel="slot start [min]",
        ylabel="sum_j |v_j/N - r_j/R|",
        ylim=(0, 2),
    )
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        _legend(ax, fontsize="small")
    path = folder / "comparison.png"
    fig.savefig(path, dpi=110)
    return path


def plot_demand(model, path: Path, regions: int = 4) -> Path:
    """``demand.png``: bootstrap r_hat (with the +-sqrt(V_hat) band) and dp_hat per slot for the
    regions with the most weekday pickups; weekdays and weekends side by side (the paper's Fig. 4).
    """
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    weekday = np.nan_to_num(model.r_mean[0]).sum(axis=0)
    busiest = np.argsort(-weekday)[:regions]
    hours = (np.arange(model.r_mean.shape[1]) + 0.5) * model.slot_s / 3600
    for col, day_type in enumerate(("weekday", "weekend")):
        count = len(model.days.get(day_type, []))
        for row, (mean, var, what) in enumerate(
            (
                (model.r_mean, model.r_var, "Requests (pickups)"),
                (model.dp_mean, model.dp_var, "Drop-offs"),
            )
        ):
            ax = axes[row, col]
            for j in busiest:
                line = ax.plot(hours, mean[col, :, j], label=f"region {j}")[0]
                sd = np.sqrt(var[col, :, j])
                ax.fill_between(
                    hours,
                    mean[col, :, j] - sd,
                    mean[col, :, j] + sd,
                    color=line.get_color(),
                    alpha=0.2,
                    linewidth=0,
                )
            ax.set(title=f"{what}, {day_type}s ({count} days)", ylabel="per slot")
            ax.grid(alpha=0.3)
            _legend(ax, fontsize="small")
    for ax in axes[1]:
        ax.set(xlabel="local time [h]", xlim=(0, 24), xticks=range(0, 25, 3))
    fig.savefig(path, dpi=110)
    return path


def plot_mobility(model, path: Path, hour: float = 17.0) -> Path:
    """``mobility.png``: the weekday mobility matrix C_hat of the slot holding ``hour`` (local)."""
    slot = int(hour * 3600 // model.mobility_slot_s)
    C = model.C[0, slot]
    fig = Figure(figsize=(6.5, 5.5), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(C, vmin=0, vmax=1, cmap="viridis")
    fig.colorbar(image, ax=ax, label="probability")
    start = slot * model.mobility_slot_s / 3600
    ax.set(
        title=f"C_hat, weekdays, slot from {int(start):02d}:{int(start % 1 * 60):02d}",
        xlabel="destination region j",
        ylabel="origin region i",
    )
    fig.savefig(path, dpi=110)
    return path


def plot_idle_by_hour(by_hour: pd.DataFrame, path: Path) -> Path:
    """``idle.png``: the historical idle distance by local hour of day, weekdays and weekends:
    vacant km per on-duty taxi-hour (left) and taxis on duty (right; taxi-hours per day)."""
    fig = Figure(figsize=(11, 4), layout="constrained")
    ax_km, ax_duty = fig.subplots(1, 2)
    for weekend, label in ((False, "weekdays"), (True, "weekends")):
        part = by_hour[by_hour["weekend"] == weekend]
        if part.empty:
            continue
        sums = part.groupby("hour")[["vacant_km", "vacant_s", "occupied_s"]].sum()
        on_duty_h = (sums["vacant_s"] + sums["occupied_s"]) / 3600
        ax_km.plot(sums.index, sums["vacant_km"] / on_duty_h, marker="o", label=label)
        days = part["day"].nunique()
        ax_duty.plot(sums.index, on_duty_h / days, marker="o", label=label)
    ax_km.set(
        title="Idle (vacant) km per on-duty taxi-hour",
        xlabel="local hour",
        ylabel="km per taxi-hour",
    )
    ax_duty.set(title="Taxis on duty", xlabel="local hour", ylabel="taxi-hours per day")
    for ax in (ax_km, ax_duty):
        ax.set(xlim=(-0.5, 23.5), xticks=range(0, 24, 3))
        ax.grid(alpha=0.3)
        _legend(ax, fontsize="small")
    fig.savefig(path, dpi=110)
    return path


def plot_idle_per_hour(series: dict[str, pd.Series], path: Path) -> Path | None:
    """Idle (vacant) km per local hour, one bar per method in each hour's group (the paper's idle
    distance comparison). ``series`` maps a method's label to its idle km indexed by local hour
    (e.g. :class:`rhcsumo.experiment.historical.HistoricalWindow`'s ``idle_by_hour``). Hours missing
    from a method draw no bar. None if there is nothing to draw."""
    series = {label: s.dropna() for label, s in series.items() if not s.dropna().empty}
    if not series:
        return None
    hours = sorted({int(h) for s in series.values() for h in s.index})
    x = np.arange(len(hours))
    width = 0.8 / len(series)
    fig = Figure(figsize=(max(6.0, 1.2 + 1.1 * len(hours) * max(1, len(series) / 2)), 4.5))
    fig.set_layout_engine("constrained")
    ax = fig.subplots()
    for k, (label, s) in enumerate(series.items()):
        values = s.groupby(s.index.astype(int)).sum().reindex(hours)
        offset = x + (k - (len(series) - 1) / 2) * width
        bars = ax.bar(offset, values.to_numpy(), width, label=label)
        ax.bar_label(bars, fmt="%.0f", fontsize="small", padding=2)
    ax.set_xticks(x, [f"{h:02d}:00" for h in hours])
    ax.set(title="Idle (vacant) distance per hour", xlabel="local hour", ylabel="idle km")
    ax.margins(y=0.12)
    ax.grid(axis="y", alpha=0.3)
    _legend(ax, fontsize="small")
    fig.savefig(path, dpi=110)
    return path


def plot_supply_demand_ratio(slots: dict[str, pd.DataFrame], path: Path) -> Path | None:
    """Per region, the vacant supply share against the request share, averaged over slots.

    For each method's slots table (a run's ``slots.parquet`` layout: ``slot``, ``region``,
    ``vacant``, ``requests``) and region j, the bar is ``mean_k v_j(k) / N(k)`` and the black tick
    over it ``mean_k r_j(k) / R(k)``, over the slots k with ``N(k) = sum_j v_j(k) > 0`` and
    ``R(k) = sum_j r_j(k) > 0`` (the slots whose mismatch is defined; the others are skipped).
    A method whose bars follow the ticks puts its vacant taxis where the requests are (the paper's
    supply-demand ratio per region against the city-wide ratio). None if no method has a slot
    with both supply and requests.
    """
    shares: dict[str, tuple[pd.Series, pd.Series, int]] = {}
    for label, table in slots.items():
        if table.empty:
            continue
        vacant = table.pivot_table(index="slot", columns="region", values="vacant", aggfunc="sum")
        requests = table.pivot_table(
            index="slot", columns="region", values="requests", aggfunc="sum"
        )
        vacant, requests = vacant.fillna(0), requests.reindex_like(vacant).fillna(0)
        big_n, big_r = vacant.sum(axis=1), requests.sum(axis=1)
        valid = (big_n > 0) & (big_r > 0)
        if not valid.any():
            continue
        shares[label] = (
            vacant[valid].div(big_n[valid], axis=0).mean(),
            requests[valid].div(big_r[valid], axis=0).mean(),
            int(valid.sum()),
        )
    if not shares:
        return None
    regions = sorted({int(j) for v, _, _ in shares.values() for j in v.index if j >= 0})
    x = np.arange(len(regions))
    width = 0.8 / len(shares)
    fig = Figure(figsize=(min(16.0, max(7.0, 0.3 * len(regions) * len(shares) + 2)), 4.8))
    fig.set_layout_engine("constrained")
    ax = fig.subplots()
    for k, (label, (vacant_share, request_share, count)) in enumerate(shares.items()):
        offset = x + (k - (len(shares) - 1) / 2) * width
        ax.bar(
            offset,
            vacant_share.reindex(regions).fillna(0).to_numpy(),
            width,
            label=f"{label} ({count} slots)",
        )
        ax.hlines(
            request_share.reindex(regions).fillna(0).to_numpy(),
            offset - width / 2,
            offset + width / 2,
            colors="black",
            linewidth=2,
            label="request share r_j/R" if k == 0 else None,
        )
    ax.set_xticks(x, [str(j) for j in regions])
    ax.set(
        title="Vacant supply share against request share per region (mean over slots)",
        xlabel="region j",
        ylabel="share of the city-wide total",
    )
    ax.set_ylim(bottom=0)
    ax.grid(axis="y", alpha=0.3)
    _legend(ax, fontsize="small", ncol=min(4, len(shares) + 1), loc="upper right")
    fig.savefig(path, dpi=110)
    return path


def idle_km_per_hour(steps: pd.DataFrame) -> pd.Series:
    """A run's idle km per local hour, from the cumulative ``idle_km_total`` of its steps table
    (the increase over each hour, the clock being seconds since local midnight)."""
    if steps.empty:
        return pd.Series(dtype=float)
    # a step exactly on an hour boundary closes the hour before it (the last one is at end_s)
    hour = ((steps["time_s"] - 1e-6) // 3600).astype(int)
    end_of_hour = steps.groupby(hour)["idle_km_total"].max()
    return end_of_hour.diff().fillna(end_of_hour.iloc[0])


def plot_dispatch_figures(folder: Path, labels: list[str]) -> list[Path]:
    """``idle_per_hour.png`` and ``supply_demand_ratio.png`` beside the runs (simulated ones and
    ``historical``), the paper's two comparison figures, ``in_service.png`` and, for runs with
    traced rides, ``plant_rides.png``; runs without tables are left out."""
    idle: dict[str, pd.Series] = {}
    slots: dict[str, pd.DataFrame] = {}
    for label in labels:
        run = folder / label
        if (run / "steps.parquet").is_file():
            idle[label] = idle_km_per_hour(pd.read_parquet(run / "steps.parquet"))
        elif (run / "idle_by_hour.parquet").is_file():
            table = pd.read_parquet(run / "idle_by_hour.parquet")
            idle[label] = table.set_index("hour")["idle_km"]
        if (run / "slots.parquet").is_file():
            slots[label] = pd.read_parquet(run / "slots.parquet")
    steps = {
        label: pd.read_parquet(folder / label / "steps.parquet")
        for label in labels
        if (folder / label / "steps.parquet").is_file()
    }
    rides = {
        label: pd.read_parquet(folder / label / "plant_rides.parquet")
        for label in labels
        if (folder / label / "plant_rides.parquet").is_file()
    }
    written = [
        plot_idle_per_hour(idle, folder / "idle_per_hour.png"),
        plot_supply_demand_ratio(slots, folder / "supply_demand_ratio.png"),
        plot_in_service(steps, folder / "in_service.png"),
    ]
    if rides:  # the plant check: SUMO's ride time against the traced one, a panel per method
        from rhcsumo.report.calibration import ride_time_figure

        ride_time_figure(folder / "plant_rides.png", rides)
        written.append(folder / "plant_rides.png")
    return [p for p in written if p is not None]


def plot_in_service(steps: dict[str, pd.DataFrame], path: Path) -> Path | None:
    """``in_service.png``: taxis in service over the window in each run, against the traces'
    own count where the fleet follows the traces; None when no run has the columns."""
    runs = {k: s for k, s in steps.items() if "in_service" in s and not s.empty}
    if not runs:
        return None
    fig = Figure(figsize=(8, 4), layout="constrained")
    ax = fig.add_subplot()
    traces = None
    for label, table in runs.items():
        hours = table["time_s"] / 3600
        ax.plot(hours, table["in_service"], label=label, linewidth=1.2)
        if traces is None and table["in_service_traces"].notna().any():
            traces = (hours, table["in_service_traces"])
    if traces is not None:
        ax.plot(*traces, color="black", linestyle="--", linewidth=1.5, label="traces")
    ax.set_xlabel("local time [h]")
    ax.set_ylabel("taxis in service")
    ax.set_title("Taxis in service in the network's area")
    _legend(ax, fontsize=8)
    fig.savefig(path, dpi=110)
    return path
