"""The comparison of replications: per metric and dispatcher the mean with its 95% interval,
and each dispatcher's paired difference against the baseline (:mod:`rhcsumo.report.intervals`),
as ``comparison.md`` / ``comparison.csv`` with the figures of
:mod:`rhcsumo.report.replication_figures`.

The table is one row per (date, seed, dispatcher): ``date``, ``seed``, ``dispatcher``, ``kind``,
``status``, ``folder`` (the run's folder, relative to where the comparison is written) and the
summary metrics (the keys of :data:`~rhcsumo.report.comparison.COMPARISON_ROWS`). Only completed
rows enter the statistics; a metric that no row has (runs of an older version) shows "-".
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from rhcsumo.report.comparison import COMPARISON_ROWS
from rhcsumo.report.intervals import differences, intervals
from rhcsumo.report.replication_figures import write_replication_figures

TEXT_KEYS = ("status", "demand_source")  # rows that are words, not numbers
METRICS = tuple(key for key, _, _ in COMPARISON_ROWS if key and key not in TEXT_KEYS)
# Measures of the machine rather than of the method: no paired differences.
MACHINE_KEYS = ("peak_rss_mb", "wall_time_s", "real_time_factor")
# Measures of the traces, the same for every method of a date: their differences are 0 by
# construction, so the paired table leaves them out.
TRACE_KEYS = ("plant_trace_occupied_moving_kmh", "plant_trace_vacant_moving_kmh")


def _number_format(fmt: str) -> tuple[str, float]:
    """A row's format for a mean (a count's mean has decimals) and the scale of its values."""
    if fmt == "kmh":
        return "{:.1f}", 3.6
    if fmt == "{:d}":
        return "{:.1f}", 1.0
    return fmt, 1.0


def interval_cell(mean: float, half: float, n: int, fmt: str, signed: bool = False) -> str:
    """``mean ± half-width (n)`` in the row's format; ``mean (1)`` for one replicate, "-" for
    none. ``signed`` puts a + before a positive mean (a difference)."""
    if not n or pd.isna(mean):
        return "-"
    spec, scale = _number_format(fmt)
    text = spec.format(mean * scale)
    if text.startswith("-") and not any(c in "123456789" for c in text):
        text = text[1:]  # -0.0
    if signed and mean > 0 and any(c in "123456789" for c in text):
        text = "+" + text
    if pd.isna(half):
        return f"{text} ({int(n)})"
    return f"{text} ± {spec.format(half * scale)} ({int(n)})"


def _text_cell(rows: pd.DataFrame, key: str) -> str:
    if key not in rows:
        return "-"
    counts = rows[key].dropna().astype(str).value_counts(sort=False)
    return ", ".join(f"{count} {value}" for value, count in counts.items()) or "-"


def comparison_tables(
    table: pd.DataFrame, baseline: str | None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The completed rows' intervals and paired differences (long form, one row per metric and
    dispatcher, :func:`rhcsumo.report.intervals.intervals` and ``differences``)."""
    done = table[table["status"] == "completed"] if "status" in table else table
    spread = intervals(done, METRICS)
    compared = [m for m in METRICS if m not in MACHINE_KEYS]
    paired = differences(done, compared, baseline) if baseline is not None else None
    if paired is None or paired.empty:
        columns = ["metric", "dispatcher", "baseline", "mean", "half_width", "n"]
        paired = pd.DataFrame(columns=columns)
    return spread, paired


def _lookup(long: pd.DataFrame) -> dict[tuple[str, str], tuple[float, float, int]]:
    return {
        (r["metric"], r["dispatcher"]): (r["mean"], r["half_width"], r["n"])
        for r in long.to_dict("records")
    }


def _reasons(table: pd.DataFrame) -> list[str]:
    """A line per dispatcher and reason of the rows that did not complete."""
    if "reason" not in table or "status" not in table:
        return []
    rows = table[(table["status"] != "completed") & table["reason"].notna()]
    counts = rows.groupby(["dispatcher", "status", "reason"], sort=False).size()
    lines = [f"- {label} ({n} {status}): {reason}" for (label, status, reason), n in counts.items()]
    return ["", *lines] if lines else []


def replication_markdown(table: pd.DataFrame, baseline: str | None) -> str:
    """Both tables as Markdown: ``mean ± half-width (n)`` per metric (rows) and dispatcher
    (columns), then the paired differences against ``baseline``."""
    labels = list(dict.fromkeys(table["dispatcher"]))
    spread, paired = comparison_tables(table, baseline)
    cells, diffs = _lookup(spread), _lookup(paired)
    keys = [k for k in ("date", "seed") if k in table]
    count = len(table[keys].drop_duplicates()) if keys else len(table)
    header = [
        f"Replications: {count} (dates x seeds). Cells are mean ± half-width of the 95% "
        "confidence interval (Student t, n - 1 degrees of freedom) over the completed "
        "replications (n); historical replays the traces and is replicated by date only.",
        "",
        "| metric | " + " | ".join(labels) + " |",
        "|---|" + "---:|" * len(labels),
    ]
    lines = list(header)
    for key, name, fmt in COMPARISON_ROWS:
        if not key:
            lines.append(f"| **{name}** |" + " |" * len(labels))
        elif key in TEXT_KEYS:
            column = [_text_cell(table[table["dispatcher"] == label], key) for label in labels]
            lines.append(f"| {name} | " + " | ".join(column) + " |")
        else:
            # a dispatcher with no completed replication (skipped: no traces) has no cell
            none = (math.nan, math.nan, 0)
            column = [interval_cell(*cells.get((key, label), none), fmt) for label in labels]
            lines.append(f"| {name} | " + " | ".join(column) + " |")
    lines += _reasons(table)
    others = [label for label in labels if label != baseline]
    if baseline is None or baseline not in labels or not others:
        lines += ["", f"No paired differences: no baseline among {', '.join(labels)}."]
        return "\n".join(lines)
    lines += [
        "",
        f"Paired differences against {baseline} (dispatcher minus {baseline}, paired by date "
        "and seed): mean ± 95% half-width (n pairs); * marks an interval that excludes 0.",
        "",
        "| metric | " + " | ".join(f"{label} − {baseline}" for label in others) + " |",
        "|---|" + "---:|" * len(others),
    ]
    # a row no pair measured (every cell "-": the baseline or every other method lacks it)
    # is left out, and so is a section heading left with no row under it
    heading = None
    for key, name, fmt in COMPARISON_ROWS:
        if not key:
            heading = f"| **{name}** |" + " |" * len(others)
            continue
        if key in TEXT_KEYS or key in MACHINE_KEYS or key in TRACE_KEYS:
            continue
        column = []
        for label in others:
            mean, half, n = diffs.get((key, label), (math.nan, math.nan, 0))
            cell = interval_cell(mean, half, n, fmt, signed=True)
            column.append(cell + (" *" if abs(mean) > half else ""))
        if all(cell == "-" for cell in column):
            continue
        if heading is not None:
            lines.append(heading)
            heading = None
        lines.append(f"| {name} | " + " | ".join(column) + " |")
    return "\n".join(lines)


def write_replication_comparison(folder: Path, table: pd.DataFrame, baseline: str | None) -> str:
    """``comparison.md`` and ``comparison.csv`` (both tables, long form) and the figures with
    intervals in ``folder``; returns the Markdown (with the figures' notes)."""
    spread, paired = comparison_tables(table, baseline)
    csv = pd.concat(
        [spread.assign(table="interval", baseline=None), paired.assign(table="difference")],
        ignore_index=True,
    )[["table", "metric", "dispatcher", "baseline", "mean", "half_width", "n"]]
    csv.to_csv(folder / "comparison.csv", index=False)
    text = replication_markdown(table, baseline)
    figures, notes = write_replication_figures(folder, table)
    extra = [f"![{path.stem}]({path.name})" for path in figures] + [f"- {n}" for n in notes]
    if extra:
        text += "\n\nFigures (mean and 95% interval over replications):\n\n" + "\n".join(extra)
    (folder / "comparison.md").write_text(text + "\n", encoding="utf-8")
    return text
