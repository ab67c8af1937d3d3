"""Building blocks of the sweep report's sections: the sweep being reported, table cells and plots
with error bars.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

from rhcsumo.report.intervals import half_width_from_sd
from rhcsumo.report.stats import (
    DPI,
    REFERENCE_KIND,
    REPLICATE,
    SUMMARY,
    _param_label,
    _reference,
    _swept,
    _varying,
    aggregate,
)

# ----------------------------------------------------------------------------- markdown and plots


class _NotInSweep(Exception):
    """A section the table does not support; the message is the reason."""


@dataclass
class _Sweep:
    folder: Path
    table: pd.DataFrame  # prepared, every row
    done: pd.DataFrame  # its completed rows
    params: list[str]
    figures: list[Path] = field(default_factory=list)

    def swept(self, x: str, exclude: Iterable[str] = ()) -> pd.DataFrame:
        """RHC-family rows of the curves over ``x``, with their no-dispatch reference rows."""
        family = self.done[self.done["kind"].astype(str).str.startswith("rhc")]
        rows = _swept(family, x, self.params, exclude)
        if rows.empty:
            raise _NotInSweep(
                f"needs ≥2 values of {x} among completed RHC-family rows (kind rhc*) with "
                "otherwise equal parameters"
            )
        reference = _reference(self.done, rows, self.params)
        return rows if reference.empty else pd.concat([rows, reference], ignore_index=True)

    def figure(self, width: float = 6.5, height: float = 4.2, panels: int = 1):
        fig = Figure(figsize=(width, height))
        fig.set_layout_engine("constrained")
        return fig, fig.subplots(1, panels)

    def save(self, fig: Figure, name: str, alt: str) -> str:
        fig.savefig(self.folder / name, dpi=DPI)
        self.figures.append(self.folder / name)
        return f"![{alt}]({name})"


def _cell(mean: float, sd: float, n: float, spec: str = ".3f") -> str:
    """``mean ± half-width (n)``, the half-width of the 95% interval of the mean from the
    sample sd (Student t, n - 1 degrees of freedom); ``mean (1)`` for one replicate; an em dash
    for none."""
    if not n or pd.isna(mean):
        return "—"
    if n < 2 or pd.isna(sd):
        return f"{mean:{spec}} ({int(n)})"
    return f"{mean:{spec}} ± {half_width_from_sd(sd, n):{spec}} ({int(n)})"


def _half_widths(sd: pd.Series, n: pd.Series) -> np.ndarray:
    """Error bars: the 95% half-width where n > 1, else 0."""
    return np.array([0.0 if pd.isna(h) else h for h in map(half_width_from_sd, sd, n)])


def _stat_cell(record: dict, metric: str, spec: str, scale: float = 1.0) -> str:
    mean, sd = record[f"{metric}_mean"] * scale, record[f"{metric}_sd"] * scale
    return _cell(mean, sd, record[f"{metric}_n"], spec)


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join([*lines, *("| " + " | ".join(map(str, row)) + " |" for row in rows)])


def _series(rows, x: str, params, exclude=(), metrics=SUMMARY, also=()) -> pd.DataFrame:
    """:func:`aggregate` by kind, the other varying parameters (one curve each, named in
    ``series``), ``x`` and ``also``."""
    keys = [c for c in _varying(rows, params) if c != x and c not in set(exclude)]
    out = aggregate(rows, ["kind", *keys, x, *also], metrics)
    names = []
    for record in out.to_dict("records"):
        kind = "nearest (no rebalancing)" if record["kind"] == REFERENCE_KIND else record["kind"]
        names.append(" ".join(filter(None, [kind, _param_label({k: record[k] for k in keys})])))
    return out.assign(series=names)


def _plot_against(ax, series: pd.DataFrame, x: str, metric: str, scale: float = 1.0) -> None:
    """One line per series with error bars (95% intervals) where n > 1; a series without x
    values (no dispatch against beta) is a dashed level with its interval as a band."""
    for name, part in series.dropna(subset=[f"{metric}_mean"]).groupby("series", sort=False):
        mean = part[f"{metric}_mean"].to_numpy(float)
        err = _half_widths(part[f"{metric}_sd"], part[f"{metric}_n"])
        if part[x].isna().all():
            line = ax.axhline(mean[0], linestyle="--", label=name)
            if err[0] > 0:
                band = (mean[0] - err[0], mean[0] + err[0])
                ax.axhspan(*band, color=line.get_color(), alpha=0.15, linewidth=0)
        else:
            ax.errorbar(part[x] * scale, mean, yerr=err, marker="o", capsize=3, label=name)


def _finish(ax, **settings) -> None:
    ax.set(**settings)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")


def _grouped_bars(ax, groups: list, bars: dict[str, pd.DataFrame], names=None) -> list:
    """Bars per group and label (frames indexed by group, with mean, sd, n), error bars (95%
    intervals) where n > 1, group names as ticks. Returns each label's bar centres."""
    x = np.arange(len(groups))
    width = 0.8 / max(1, len(bars))
    centres = []
    for k, (label, stats) in enumerate(bars.items()):
        stats = stats.reindex(groups)
        offset = x + (k - (len(bars) - 1) / 2) * width
        err = _half_widths(stats["sd"], stats["n"])
        ax.bar(offset, stats["mean"].fillna(0), width, yerr=err, capsize=2, label=label)
        centres.append(offset)
    ax.set_xticks(x, names or [str(g) for g in groups])
    return centres


def _bar_stats(frame: pd.DataFrame, index: str, metric: str) -> pd.DataFrame:
    columns = {f"{metric}_mean": "mean", f"{metric}_sd": "sd", f"{metric}_n": "n"}
    return frame.set_index(index)[list(columns)].rename(columns=columns)


def _series_md(series: pd.DataFrame, x: str, x_header: str, x_text, columns) -> str:
    rows = [
        [
            r["series"],
            "—" if pd.isna(r[x]) else x_text(r[x]),
            *(_stat_cell(r, metric, spec, scale) for metric, _, spec, scale in columns),
        ]
        for r in series.to_dict("records")
    ]
    return _md_table(["configuration", x_header, *(h for _, h, _, _ in columns)], rows)


def _per_run(s: _Sweep, rows: pd.DataFrame, table) -> pd.DataFrame:
    """``table(run folder, row)`` (a frame or None) for each row, tagged with the row's kind,
    replicate and parameters, stacked."""
    frames = []
    for record in rows[["kind", "folder", *REPLICATE, *s.params]].to_dict("records"):
        frame = table(s.folder / str(record["folder"]), record)
        if frame is not None and not frame.empty:
            frames.append(frame.assign(**record))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
