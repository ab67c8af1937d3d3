"""The calibration's figures and page: the plant check pooled over days, per hour, with the
spread from day to day (pure), ``calibration.md`` and the ride-time figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.output.plant import ride_figures


def pool_rides(rides: pd.DataFrame) -> dict[str, Any]:
    """The ride-time and ride-distance ratios pooled over the runs' rides (``plant_rides``
    rows with a ``date`` column): over all hours and per local hour, the quartiles, the number
    of rides, and each day's median with the lowest and highest of them."""

    def figures(frame: pd.DataFrame) -> dict[str, Any]:
        days = frame.groupby("date")["time_ratio"].median()
        return {
            **ride_figures(frame),
            "day_medians": {str(k): float(v) for k, v in days.items()},
            "day_min": float(days.min()) if len(days) else float("nan"),
            "day_max": float(days.max()) if len(days) else float("nan"),
        }

    if rides.empty:
        return {"rides": 0, "by_hour": {}}
    out = figures(rides)
    out["by_hour"] = {
        f"{int(hour):02d}": figures(frame) for hour, frame in rides.groupby("hour", sort=True)
    }
    return out


def _ratio(fig: dict[str, Any]) -> str:
    q = fig.get("time_ratio")
    if not q or not np.isfinite(q["p50"]):
        return "-"
    return f"{q['p50']:.3f} ({q['p25']:.2f}-{q['p75']:.2f})"


def _with_days(fig: dict[str, Any]) -> str:
    return f"{_ratio(fig)}, days {fig['day_min']:.2f}-{fig['day_max']:.2f}"


def _hours(evaluations: list[dict[str, Any]]) -> list[str]:
    return sorted({h for e in evaluations for h in e["pooled"].get("by_hour", {})})


def _hour_cells(ev: dict[str, Any], hours: list[str]) -> list[str]:
    by_hour = ev["pooled"].get("by_hour", {})
    return [f"{by_hour[h]['time_ratio']['p50']:.3f}" if h in by_hour else "-" for h in hours]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _plant(ev: dict[str, Any]) -> str:
    return f"{ev['teleports']} ({ev['teleports_per_1000']:.2f}), jam {ev['teleports_jam']}"


def calibration_page(result: dict[str, Any]) -> str:
    """``calibration.md``: the levers cumulative and alone, the judged days before and after,
    the speeds, and the other windows."""
    steps, alone = result["steps"], result["alone"]
    hours = _hours(steps)
    start = steps[0]["pooled"]["time_ratio"]["p50"]
    gap = 1 - start
    lines = [
        f"# Calibration: {result['name']}",
        "",
        f"Fitted on {', '.join(result['fit_dates'])}; judged on "
        f"{', '.join(result['judge_dates']) or 'no other day'}. The ride-time ratio is SUMO's "
        "ride time over the traced ride time of the same request (median, quartiles); 1 is a "
        "plant as slow as the city the cabs drove. Target per hour: "
        f"{result['target'][0]}-{result['target'][1]}.",
        "",
        "## The levers, cumulative, on the fitted days",
        "",
    ]
    rows = []
    previous = start
    for ev in steps:
        ratio = ev["pooled"]["time_ratio"]["p50"]
        share = (ratio - previous) / gap if ev is not steps[0] and gap else float("nan")
        rows.append(
            [
                ev["label"],
                ev.get("about", ""),
                _ratio(ev["pooled"]),
                *_hour_cells(ev, hours),
                "-" if not np.isfinite(share) else f"{100 * share:+.0f}%",
                _plant(ev),
            ]
        )
        previous = ratio
    lines += _table(
        [
            "step",
            "what",
            "ratio (quartiles)",
            *[f"{h} h" for h in hours],
            "share of the gap",
            "teleports (per 1,000 trips)",
        ],
        rows,
    )
    lines += ["", "## Each lever alone, on the plant before", ""]
    rows = [
        [ev["label"], _ratio(ev["pooled"]), f"{ev['pooled']['time_ratio']['p50'] - start:+.3f}"]
        for ev in alone
    ]
    lines += _table(["lever", "ratio (quartiles)", "change"], rows)
    judged = result.get("judged") or []
    if judged:
        hours = _hours(judged)
        lines += ["", "## Judged days", ""]
        rows = []
        for ev in judged:
            by_hour = ev["pooled"].get("by_hour", {})
            cells = [_with_days(by_hour[h]) if h in by_hour else "-" for h in hours]
            rows.append([ev["label"], _ratio(ev["pooled"]), *cells, _plant(ev)])
        header = ["plant", "ratio (quartiles)", *[f"{h} h (days' medians)" for h in hours]]
        lines += _table([*header, "teleports (per 1,000 trips)"], rows)
    extra = result.get("extra") or []
    if extra:
        lines += ["", "## Other windows, calibrated", ""]
        rows = [
            [ev["label"], "all", _ratio(ev["pooled"]), str(ev["pooled"]["rides"]), _plant(ev)]
            for ev in extra
        ]
        for ev in extra:
            rows += [
                [ev["label"], f"{h} h", _ratio(fig), str(fig["rides"]), ""]
                for h, fig in ev["pooled"].get("by_hour", {}).items()
            ]
        header = ["plant", "hour", "ratio (quartiles)", "rides", "teleports (per 1,000 trips)"]
        lines += _table(header, rows)
    lines += ["", "## Speeds [km/h] and service", ""]
    rows = []
    for ev in [*steps, *(result.get("judged") or [])]:
        s = ev["speeds"]
        rows.append(
            [
                ev["label"],
                f"{ev['pooled'].get('ride_speed_kmh', float('nan')):.1f} / "
                f"{ev['pooled'].get('trace_ride_speed_kmh', float('nan')):.1f}",
                f"{s['sumo_occupied_moving_kmh']:.1f} / {s['trace_occupied_moving_kmh']:.1f}",
                f"{s['background_kmh']:.1f}",
                f"{ev['pooled'].get('distance_ratio', {}).get('p50', float('nan')):.3f}",
                f"{s['served']:.0f} / {s['requests']:.0f}",
                f"{s['wait_mean_s']:.0f}",
            ]
        )
    lines += _table(
        [
            "plant",
            "ride speed SUMO / traced",
            "occupied moving SUMO / traced",
            "background cars",
            "ride distance ratio",
            "served / requests",
            "wait [s]",
        ],
        rows,
    )
    lines += ["", "The result, as scenario keys (`calibrated.yaml`):", "", "```yaml"]
    lines += [f"{k}: {v}" for k, v in result["calibrated"].items()]
    lines += ["```", ""]
    return "\n".join(lines)


def ride_time_figure(path: Path, rides: dict[str, pd.DataFrame]) -> None:
    """SUMO's ride time against the traced one, one point per ride, a panel per plant (or
    dispatcher), at most three panels a row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(3, len(rides))
    rows = -(-len(rides) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4.6 * rows), squeeze=False)
    for ax in axes.flat[len(rides) :]:
        ax.set_visible(False)
    for ax, (label, frame) in zip(axes.flat, rides.items(), strict=False):
        traced, sumo = frame["trace_ride_s"] / 60, frame["sumo_ride_s"] / 60
        top = float(np.nanpercentile(np.r_[traced, sumo], 99)) if len(frame) else 1.0
        ax.scatter(traced, sumo, s=4, alpha=0.25, color="tab:blue", linewidths=0)
        ax.plot([0, top], [0, top], color="black", lw=1, label="SUMO = traces")
        median = float(np.nanmedian(frame["time_ratio"])) if len(frame) else float("nan")
        ax.plot([0, top], [0, top * median], color="tab:red", lw=1, label=f"median {median:.2f}")
        ax.set(xlim=(0, top), ylim=(0, top), xlabel="traced ride [min]", ylabel="SUMO ride [min]")
        ax.set_title(f"{label}: {len(frame):,} rides", fontsize=10)
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
