"""The replay's comparison: each method's mean and 95 % interval over the days, and its change
against the traces' own record (``historical``) paired by day (pure over ``results``)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rhcsumo.report.intervals import mean_interval

REFERENCE = "historical"
METRICS = (
    ("idle_deg_per_slot", "idle [deg per t2 slot]", 3),
    ("idle_km", "idle [km]", 0),
    ("dispatch_deg", "of it dispatch legs [deg]", 2),
    ("mismatch_plan_mean", "s/d error of the plan (per step)", 3),
    ("mismatch_realised_mean", "s/d error realised (per step)", 3),
    ("service_rate", "served", 3),
    ("wait_mean_s", "wait [s]", 0),
)


def _cell(values, digits: int) -> str:
    mean, half, n = mean_interval(values)
    if n == 0:
        return "-"
    if math.isnan(half):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def paired_change(results: pd.DataFrame, label: str, metric: str, against: str = REFERENCE):
    """(mean, half-width, n) of the per-day change of ``metric`` of ``label`` against
    ``against``, in % (100 (x / x_ref - 1)), over the days both have."""
    a = results[results["dispatcher"] == label].set_index("date")[metric]
    b = results[results["dispatcher"] == against].set_index("date")[metric]
    both = a.index.intersection(b.index)
    x = pd.to_numeric(a[both], errors="coerce").to_numpy(float)
    y = pd.to_numeric(b[both], errors="coerce").to_numpy(float)
    ok = np.isfinite(x) & np.isfinite(y) & (y != 0)
    return mean_interval(100.0 * (x[ok] / y[ok] - 1.0))


def change_text(change: tuple[float, float, int]) -> str:
    mean, half, n = change
    if n == 0:
        return "-"
    return f"{mean:+.1f}%" + ("" if math.isnan(half) else f" ± {half:.1f}") + f" (n={n})"


def comparison_markdown(results: pd.DataFrame) -> str:
    """A table per variant: metrics by method (mean ± 95 % interval over days), then the
    change of idle distance and s/d error against the traces, paired by day."""
    lines = ["# Trace replay: methods compared", ""]
    for variant, rows in results.groupby("variant", sort=True):
        labels = list(dict.fromkeys(rows["dispatcher"]))
        days = rows["date"].nunique()
        params = [c for c in rows.columns if "." in c]
        title = ", ".join(f"{c} = {rows[c].iloc[0]}" for c in params) or "the scenario"
        lines += [f"## {variant}: {title} ({days} days)", ""]
        lines.append("| metric | " + " | ".join(labels) + " |")
        lines.append("|---|" + "---:|" * len(labels))
        for metric, name, digits in METRICS:
            if metric not in rows:
                continue
            cells = [_cell(rows.loc[rows["dispatcher"] == m, metric], digits) for m in labels]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        if REFERENCE in labels:
            for metric, name in (
                ("idle_deg", "idle"),
                ("mismatch_plan_mean", "s/d of the plan"),
                ("mismatch_realised_mean", "s/d realised"),
            ):
                cells = [
                    change_text(paired_change(rows, m, metric)) if m != REFERENCE else "-"
                    for m in labels
                ]
                lines.append(f"| {name} against the traces | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"
