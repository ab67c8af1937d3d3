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
