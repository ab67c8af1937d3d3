"""Figures of a comparison: what people would rather look at than read."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # no pyplot: no global backend or figure state


def plot_comparison(folder: Path, labels: list[str]) -> Path | None:
    """``comparison.png`` beside the runs: vacant taxis, cumulative idle km, wait distribution and
    mismatch per slot, one line per dispatcher. Runs without tables are left out; None if none."""
    runs = {
        label: folder / label for label in labels if (folder / label / "steps.parquet").is_file()
    }
    if not runs:
        return None
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    (ax_vacant, ax_idle), (ax_wait, ax_mismatch) = axes
    for label, run in runs.items():
        steps = pd.read_parquet(run / "steps.parquet")
        requests = pd.read_parquet(run / "requests.parquet")
        slots = pd.read_parquet(run / "slots.parquet").drop_duplicates("slot")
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
        ax.legend(fontsize="small")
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
            ax.legend(fontsize="small")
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
        ax.legend(fontsize="small")
    fig.savefig(path, dpi=110)
    return path
