"""The sweep report: Section V-D of the paper (design parameters) from a sweep's results folder.

``python -m rhcsumo report RESULTS_DIR`` reads ``RESULTS_DIR/results.parquet`` (one row per run
and dispatcher, written by the sweep) and the run folders beside it, and writes
``RESULTS_DIR/report.md`` with figures ``RESULTS_DIR/report-*.png``: the objective weight beta
(the paper's Table ``table_beta``), the distance threshold alpha, the number of regions, the
horizon T, the dispatch period t2, robust against nominal RHC and the Pareto front of every
configuration. A section is written only when the sweep varies what it needs; the others are
listed under "Not in this sweep" with the reason.

Replicates: rows that differ only in ``seed`` and/or ``date`` are replicates of one
configuration. Rows of one configuration with the same (seed, date) are one replicate (a
``none`` dispatcher repeated in every run of a beta sweep is one simulation, not several) and
are averaged first. Aggregates are the mean, the sample standard deviation (ddof 1) and n over
replicates, of completed rows only. Reductions are paired: ``100 (1 - x_i / ref_i)`` for each
replicate i that both have, then mean, sd and n.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

from rhcsumo.errors import ConfigError
from rhcsumo.plots import idle_km_per_hour

RESULTS_FILE = "results.parquet"
REPORT_FILE = "report.md"
REPLICATE = ("seed", "date")
# With the dispatcher label and kind, these identify a configuration.
PARAMS = (
    "beta_per_km",
    "alpha_m",
    "horizon_steps",
    "period_s",
    "n_regions",
    "regions",
    "begin_s",
    "end_s",
)
# What a no-dispatch row shares with the rows it is the reference of.
CONTEXT = ("begin_s", "end_s", "period_s", "regions")
REFERENCE_KIND = "none"
HISTORICAL_KIND = "historical"  # what the traces show: the paper's "without dispatch"
REFERENCE_KINDS = (REFERENCE_KIND, HISTORICAL_KIND)
IDENTITY = ("run_id", "dispatcher", "kind", "folder")
REQUIRED = (*IDENTITY, "status", *REPLICATE, *PARAMS, "idle_km", "mismatch_mean", "wait_mean_s")
SUMMARY = ("idle_km", "mismatch_mean", "wait_mean_s", "service_rate")
# The paper's Table table_beta (idle distance in GPS degrees, not km).
PAPER_BETA = {
    "s/d error": [0.645, 1.998, 2.049, 2.664],
    "idle distance [deg]": [3.056, 1.718, 1.096, 4.519],
    "total cost": [0.645, 5.434, 13.009, 47.854],
}
PAPER_BETA_COLUMNS = ["β=0", "β=2", "β=10", "without dispatch"]
DPI = 110


# ----------------------------------------------------------------------------- loading


def _prepare(table: pd.DataFrame, source: str = "results table") -> pd.DataFrame:
    """Numeric columns as floats, missing metrics as NaN, and the derived per-slot columns:
    ``slots = (end_s - begin_s) / period_s`` and ``idle_km_per_slot = idle_km / slots``."""
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise ConfigError(
            f"{source}: lacks column(s) {', '.join(missing)}; rerun the sweep with this version"
        )
    t = table.copy()
    for name in (*PARAMS, *SUMMARY, "wall_time_s", "vacant_km", "to_pickup_km"):
        if name != "regions":
            t[name] = pd.to_numeric(t[name], errors="coerce") if name in t else np.nan
    t["slots"] = (t["end_s"] - t["begin_s"]) / t["period_s"]
    t["idle_km_per_slot"] = t["idle_km"] / t["slots"]
    return t


def load_results(folder: str | Path) -> pd.DataFrame:
    """A sweep's ``results.parquet``, prepared; ConfigError if the folder, file or rows are
    missing."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such results folder (pass a sweep's output folder)")
    path = folder / RESULTS_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: no {RESULTS_FILE} in this folder (is it a sweep's output?)")
    try:
        table = pd.read_parquet(path)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: unreadable ({str(exc).splitlines()[0]})") from None
    if table.empty:
        raise ConfigError(f"{path}: the results table has no rows")
    return _prepare(table, str(path))


# ----------------------------------------------------------------------------- numbers


def completed(table: pd.DataFrame) -> pd.DataFrame:
    """The rows whose run completed (the only ones that enter aggregates)."""
    return table[table["status"] == "completed"]


def parameter_columns(table: pd.DataFrame) -> list[str]:
    """:data:`PARAMS` plus the sweep's axis columns (dotted key paths) that are hidden
    parameters: those that vary within one (dispatcher, kind, PARAMS) group, are not a replicate
    axis (fixed by seed and date) and are not a dispatcher's setting (``dispatchers.*``, in
    PARAMS already), e.g. a ``fleet.size`` axis. Without them, different fleets would be pooled
    as replicates."""
    extras = []
    for name in table.columns:
        if "." not in name or name.startswith("dispatchers"):
            continue
        keyed = table.groupby(["dispatcher", "kind", *PARAMS], dropna=False)[name]
        if keyed.nunique(dropna=False).max() <= 1:
            continue
        if table.groupby(list(REPLICATE), dropna=False)[name].nunique(dropna=False).max() <= 1:
            continue
        extras.append(name)
    return [*PARAMS, *extras]


def _stats(rows: pd.DataFrame, metric: str) -> tuple[float, float, int]:
    """Mean, sample sd and n over the replicates (seed, date) of ``rows`` (one configuration)."""
    per_replicate = rows.groupby(list(REPLICATE), dropna=False)[metric].mean().dropna()
    n = len(per_replicate)
    mean = float(per_replicate.mean()) if n else np.nan
    return mean, float(per_replicate.std(ddof=1)) if n > 1 else np.nan, n


def aggregate(rows: pd.DataFrame, by: Iterable[str], metrics: Iterable[str] = SUMMARY):
    """One row per group of ``by`` (NaN-safe) with ``<metric>_mean``, ``_sd`` (ddof 1) and
    ``_n`` over replicates: rows of a group with the same (seed, date) are averaged first."""
    by, metrics = list(by), list(metrics)
    columns = by + [f"{m}_{s}" for m in metrics for s in ("mean", "sd", "n")]
    if rows.empty:
        return pd.DataFrame(columns=columns)
    replicates = rows.groupby([*by, *REPLICATE], dropna=False, sort=False)[metrics].mean()
    grouped = replicates.reset_index().groupby(by, dropna=False, sort=True)[metrics]
    mean, sd, n = grouped.mean(), grouped.std(ddof=1), grouped.count()
    out = pd.DataFrame(index=mean.index)
    for m in metrics:
        out[f"{m}_mean"], out[f"{m}_sd"], out[f"{m}_n"] = mean[m], sd[m], n[m]
    return out.reset_index()[columns]


def paired_reduction(
    rows: pd.DataFrame, reference: pd.DataFrame, metric: str
) -> tuple[float, float, int]:
    """Reduction of ``metric`` in percent against ``reference``, paired by replicate:
    ``100 (1 - x_i / ref_i)`` for each (seed, date) i in both (ref_i != 0); mean, sd, n."""
    keys = list(REPLICATE)
    x = rows.groupby(keys, dropna=False)[metric].mean().rename("x").reset_index()
    ref = reference.groupby(keys, dropna=False)[metric].mean().rename("ref").reset_index()
    both = x.merge(ref, on=keys).dropna(subset=["x", "ref"])
    both = both[both["ref"] != 0]
    reduction = 100 * (1 - both["x"] / both["ref"])
    n = len(reduction)
    mean = float(reduction.mean()) if n else np.nan
    return mean, float(reduction.std(ddof=1)) if n > 1 else np.nan, n


def _varying(frame: pd.DataFrame, columns: Iterable[str]) -> list[str]:
    return [c for c in columns if frame[c].dropna().nunique() > 1]


def _clock(seconds: float) -> str:
    return f"{int(seconds // 3600):02d}:{int(seconds % 3600 // 60):02d}"


LABELS = {
    "beta_per_km": lambda v: f"β={v:g}",
    "alpha_m": lambda v: f"α={v / 1000:g} km",
    "horizon_steps": lambda v: f"T={v:g}",
    "period_s": lambda v: f"t2={v / 60:g} min",
    "n_regions": lambda v: f"n={v:g}",
    "begin_s": lambda v: f"from {_clock(v)}",
    "end_s": lambda v: f"to {_clock(v)}",
}


def _param_label(values: dict) -> str:
    """Short text of parameter values: ``β=2 T=4 t2=10 min``; NaN values are left out, and the
    number of regions when the partition's name is there."""
    return " ".join(
        LABELS.get(name, lambda v, name=name: f"{name}={v}")(value)
        for name, value in values.items()
        if not pd.isna(value) and not (name == "n_regions" and "regions" in values)
    )


def configurations(table: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration (dispatcher, kind, parameters) of the completed rows: the
    :func:`aggregate` of :data:`SUMMARY` and a short ``label`` (the dispatcher label and the
    parameters that vary across configurations)."""
    t = _prepare(table)
    params = parameter_columns(t)
    out = aggregate(completed(t), ["dispatcher", "kind", *params])
    shown = _varying(out, params)
    labels = [
        " ".join(filter(None, [row["dispatcher"], _param_label({c: row[c] for c in shown})]))
        for row in out.to_dict("records")
    ]
    return out.assign(label=labels)


def pareto_front(values: np.ndarray) -> np.ndarray:
    """Which rows of ``values`` (points x objectives, all minimised) are Pareto-optimal: no other
    row is <= in every objective and < in one. Equal rows do not dominate each other (both stay
    on the front). Rows with a NaN are never on the front and dominate nothing."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 2:
        raise ValueError(f"values must be a 2-d array (points x objectives), got shape {v.shape}")
    finite = np.isfinite(v).all(axis=1)
    others = v[finite]
    front = np.zeros(len(v), dtype=bool)
    for i in np.flatnonzero(finite):
        dominated = np.all(others <= v[i], axis=1) & np.any(others < v[i], axis=1)
        front[i] = not dominated.any()
    return front


def _slices(rows: pd.DataFrame, params: list[str], exclude: Iterable[str]):
    """``rows`` split by the parameters that vary among them (except ``exclude``): a list of
    (label, rows); one slice with an empty label when nothing else varies."""
    keys = [c for c in _varying(rows, params) if c not in set(exclude)]
    if not keys:
        return [("", rows)]
    return [
        (_param_label(dict(zip(keys, values, strict=True))), part)
        for values, part in rows.groupby(keys, dropna=False, sort=True)
    ]


def _swept(rows: pd.DataFrame, x: str, params: list[str], exclude: Iterable[str] = ()):
    """The rows of the curves that sweep ``x``: rows of one kind and equal other parameters
    (except ``exclude``) form a curve; kept are the curves with >=2 values of ``x``. A
    one-at-a-time sweep thus leaves out, say, the T=4 run from the curve over alpha."""
    others = [c for c in _varying(rows, params) if c != x and c not in set(exclude)]
    values = rows.groupby(["kind", *others], dropna=False)[x].transform("nunique")
    return rows[values >= 2]


def _reference(
    done: pd.DataFrame, rows: pd.DataFrame, params: list[str], kind: str = REFERENCE_KIND
) -> pd.DataFrame:
    """The completed no-dispatch rows (or those of ``kind``) with the window, t2, regions (and
    hidden parameters) of ``rows``."""
    context = [*CONTEXT, *(p for p in params if p not in PARAMS)]
    reference = done[done["kind"] == kind]
    return reference.merge(rows[context].drop_duplicates(), on=context)


def beta_table(table: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table ``table_beta`` for the completed ``rhc`` rows: one slice per setting of
    the other parameters that has >=2 values of beta, each with its no-dispatch rows. Long
    form: ``slice``, ``column`` ("β=<value>" ascending, then "no dispatch"), ``beta_per_km``,
    ``quantity``, ``mean``, ``sd``, ``n``. Quantities:

    - ``mismatch``: ``mismatch_mean``, the mean over slots of ``sum_j |v_j/N - r_j/R|``;
    - ``idle_km`` and ``idle_km_per_slot = idle_km / ((end_s - begin_s) / period_s)``;
    - ``total_cost = mismatch + beta * idle_km_per_slot`` per replicate, the no-dispatch
      column at the largest beta of the slice (as the paper uses its largest beta, 10);
    - ``mismatch_reduction_pct`` and ``idle_km_reduction_pct`` against no dispatch,
      :func:`paired_reduction` (beta columns only).
    """
    t = _prepare(table)
    params, done = parameter_columns(t), completed(t)
    records = []
    swept = _swept(done[done["kind"] == "rhc"], "beta_per_km", params)
    for label, rows in _slices(swept, params, ["beta_per_km"]):
        betas = sorted(rows["beta_per_km"].dropna().unique())
        reference = _reference(done, rows, params)
        columns = [(f"β={b:g}", b, rows[rows["beta_per_km"] == b]) for b in betas]
        if not reference.empty:
            columns.append(("no dispatch", max(betas), reference))
        traces = _reference(done, rows, params, kind=HISTORICAL_KIND)
        if not traces.empty:
            columns.append(("historical (traces)", max(betas), traces))
        for name, beta, part in columns:
            part = part.assign(total_cost=part["mismatch_mean"] + beta * part["idle_km_per_slot"])
            quantities = {
                "mismatch": _stats(part, "mismatch_mean"),
                "idle_km": _stats(part, "idle_km"),
                "vacant_km": _stats(part, "vacant_km"),
                "to_pickup_km": _stats(part, "to_pickup_km"),
                "wait_mean_s": _stats(part, "wait_mean_s"),
                "idle_km_per_slot": _stats(part, "idle_km_per_slot"),
                "total_cost": _stats(part, "total_cost"),
            }
            if name.startswith("β=") and not reference.empty:
                quantities["mismatch_reduction_pct"] = paired_reduction(
                    part, reference, "mismatch_mean"
                )
                quantities["idle_km_reduction_pct"] = paired_reduction(part, reference, "idle_km")
            for quantity, (mean, sd, n) in quantities.items():
                records.append(
                    {
                        "slice": label,
                        "column": name,
                        "beta_per_km": beta if name != "no dispatch" else np.nan,
                        "quantity": quantity,
                        "mean": mean,
                        "sd": sd,
                        "n": n,
                    }
                )
    columns = ["slice", "column", "beta_per_km", "quantity", "mean", "sd", "n"]
    return pd.DataFrame(records, columns=columns)


def common_window_shares(
    slots: pd.DataFrame, period_s: float, window_s: float, begin_s: float
) -> pd.DataFrame:
    """A run's slots (length ``period_s``) on common windows of ``window_s`` (the largest t2
    of the sweep), so that runs with different t2 compare on one footing.

    A slot starting at ``s`` falls in window ``w = floor((s - begin_s) / window_s)``. Per window
    and region j: ``v_j(w)`` = the mean of the slots' vacant counts, ``r_j(w)`` = the sum of their
    requests; ``N(w) = sum_j v_j(w)``, ``R(w) = sum_j r_j(w)``. Kept are the complete windows (at
    least ``floor(window_s / period_s)`` slots; the run's last one may be cut short) with
    ``N(w) > 0`` and ``R(w) > 0``. One row per (window, region): ``window``, ``region``,
    ``vacant``, ``requests``, ``vacant_share = v_j/N``, ``request_share = r_j/R`` and the
    window's ``mismatch = sum_j |v_j/N - r_j/R|``.
    """
    columns = ["window", "region", "vacant", "requests", "vacant_share", "request_share"]
    if window_s < period_s:
        raise ValueError(f"window_s ({window_s:g}) must be >= period_s ({period_s:g})")
    if slots.empty:
        return pd.DataFrame(columns=[*columns, "mismatch"])
    window = np.floor((slots["start_s"] - begin_s) / window_s + 1e-6).astype(int)
    t = slots.assign(window=window)
    per = t.groupby(["window", "region"]).agg(
        vacant=("vacant", "mean"), requests=("requests", "sum")
    )
    per = per.reset_index()
    sub_slots = t.groupby("window")["start_s"].nunique()
    need = max(1, int(np.floor(window_s / period_s + 1e-6)))
    totals = per.groupby("window")[["vacant", "requests"]].transform("sum")
    keep = per["window"].map(sub_slots).ge(need) & (totals["vacant"] > 0)
    keep &= totals["requests"] > 0
    per = per.assign(
        vacant_share=per["vacant"] / totals["vacant"],
        request_share=per["requests"] / totals["requests"],
    )[keep]
    gap = (per["vacant_share"] - per["request_share"]).abs()
    per = per.assign(mismatch=gap.groupby(per["window"]).transform("sum"))
    return per.reset_index(drop=True)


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
    """``mean ± sd (n)``; ``mean (1)`` for one replicate; an em dash for none."""
    if not n or pd.isna(mean):
        return "—"
    if n < 2 or pd.isna(sd):
        return f"{mean:{spec}} ({int(n)})"
    return f"{mean:{spec}} ± {sd:{spec}} ({int(n)})"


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
        kind = "none (no dispatch)" if record["kind"] == REFERENCE_KIND else record["kind"]
        names.append(" ".join(filter(None, [kind, _param_label({k: record[k] for k in keys})])))
    return out.assign(series=names)


def _plot_against(ax, series: pd.DataFrame, x: str, metric: str, scale: float = 1.0) -> None:
    """One line per series with error bars where n > 1; a series without x values (no dispatch
    against beta) is a dashed level with a +-sd band."""
    for name, part in series.dropna(subset=[f"{metric}_mean"]).groupby("series", sort=False):
        mean = part[f"{metric}_mean"].to_numpy(float)
        err = np.where(part[f"{metric}_n"] > 1, part[f"{metric}_sd"].fillna(0), 0.0)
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
    """Bars per group and label (frames indexed by group, with mean, sd, n), error bars where
    n > 1, group names as ticks. Returns each label's bar centres."""
    x = np.arange(len(groups))
    width = 0.8 / max(1, len(bars))
    centres = []
    for k, (label, stats) in enumerate(bars.items()):
        stats = stats.reindex(groups)
        offset = x + (k - (len(bars) - 1) / 2) * width
        err = np.where(stats["n"] > 1, stats["sd"].fillna(0), 0.0)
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


# ----------------------------------------------------------------------------- sections

MISMATCH = "s/d error (mismatch ‖v/N − r/R‖₁, mean over slots)"
IDLE_COLUMN = ("idle_km", "idle km", ".1f", 1.0)
MISMATCH_COLUMN = ("mismatch_mean", "s/d error", ".3f", 1.0)


def _section_overview(s: _Sweep) -> str:
    t = s.table
    status = t["status"].fillna("unknown").value_counts()
    counts = ", ".join(f"{count} {name}" for name, count in status.items())
    lines = [
        f"- {t['run_id'].nunique()} runs, {len(t)} dispatcher rows: {counts}. Only completed rows "
        "enter the aggregates below."
    ]
    wall = t["wall_time_s"].dropna()
    if not wall.empty:
        lines.append(
            f"- Wall time: {wall.sum() / 3600:.2f} h in total, at most {wall.max() / 60:.1f} min "
            "for one dispatcher run."
        )
    dates = sorted({str(d) for d in t["date"].dropna()})
    seeds = sorted({int(x) for x in pd.to_numeric(t["seed"], errors="coerce").dropna()})
    lines.append(f"- Dates: {', '.join(dates) or 'none (synthetic demand)'}.")
    lines.append(f"- Seeds: {', '.join(map(str, seeds)) or 'none'}.")
    failed = t[t["status"] != "completed"]
    if not failed.empty:
        lines.append("- Not completed:")
        for r in failed.to_dict("records"):
            what = f"{r['dispatcher']}, run {r['run_id']}"
            lines.append(f"  - {r['status']}: `{r['folder']}` ({what})")
    rows = [
        [
            c["label"],
            c["kind"],
            _stat_cell(c, "service_rate", ".3f"),
            _stat_cell(c, "wait_mean_s", ".1f", 1 / 60),
            _stat_cell(c, "idle_km", ".1f"),
            _stat_cell(c, "mismatch_mean", ".3f"),
        ]
        for c in configurations(t).to_dict("records")
    ]
    header = ["configuration", "kind", "service rate", "wait [min]", "idle km", "s/d error"]
    return "\n".join(lines) + "\n\nConfigurations:\n\n" + _md_table(header, rows)


BETA_ROWS = (
    ("mismatch", MISMATCH, ".3f"),
    ("idle_km", "idle km (fleet total in the window)", ".1f"),
    ("vacant_km", "  of which sent by the dispatcher (vacant)", ".1f"),
    ("to_pickup_km", "  of which to pickups", ".1f"),
    ("wait_mean_s", "mean wait [s]", ".0f"),
    ("idle_km_per_slot", "idle km per slot", ".2f"),
    ("total_cost", "total cost = s/d error + β × idle km per slot", ".3f"),
    ("mismatch_reduction_pct", "s/d error reduction vs no dispatch [%]", ".1f"),
    ("idle_km_reduction_pct", "idle km reduction vs no dispatch [%]", ".1f"),
)


def _section_beta(s: _Sweep) -> str:
    table = beta_table(s.done)
    if table.empty:
        raise _NotInSweep("needs ≥2 values of beta_per_km among completed rhc rows")
    parts = [
        "β is `beta_per_km`, the weight per km of idle distance against the mismatch. The "
        "no-dispatch and historical columns' total cost uses the largest β swept (as the paper "
        "uses its largest, β=10). Reductions are paired by seed and date. No dispatch is SUMO "
        "without rebalancing (vacant taxis wait where they dropped off and are matched to "
        "requests centrally); historical is what the traces show for the same window and fleet "
        "(the paper's \"without dispatch\": taxis cruising for street hails), with no waits."
    ]
    for label, part in table.groupby("slice", sort=False):
        columns = list(dict.fromkeys(part["column"]))
        cells = part.set_index(["quantity", "column"])
        rows = [
            [name]
            + [
                _cell(*cells.loc[(quantity, c), ["mean", "sd", "n"]], spec)
                if (quantity, c) in cells.index
                else "—"
                for c in columns
            ]
            for quantity, name, spec in BETA_ROWS
            if quantity in cells.index.get_level_values(0)
        ]
        parts.append((f"**{label}**\n\n" if label else "") + _md_table(["", *columns], rows))
    paper = [[name, *map(str, values)] for name, values in PAPER_BETA.items()]
    parts.append(
        "The paper's Table table_beta for reference (idle distance in GPS degrees, so its β and "
        "total cost are in other units than ours):\n\n"
        + _md_table(["", *PAPER_BETA_COLUMNS], paper)
    )
    rows = s.done[s.done["kind"] == "rhc"]
    rows = _swept(rows, "beta_per_km", s.params)
    rows = pd.concat([rows, _reference(s.done, rows, s.params)], ignore_index=True)
    series = _series(rows, "beta_per_km", s.params)
    fig, (ax_mismatch, ax_idle) = s.figure(11, 4.2, panels=2)
    _plot_against(ax_mismatch, series, "beta_per_km", "mismatch_mean")
    _plot_against(ax_idle, series, "beta_per_km", "idle_km")
    _finish(ax_mismatch, title="Supply-demand mismatch", xlabel="β [per km]", ylabel="s/d error")
    _finish(ax_idle, title="Idle (empty) distance", xlabel="β [per km]", ylabel="idle km")
    parts.append(s.save(fig, "report-beta.png", "mismatch and idle km against β"))
    return "\n\n".join(parts)


def _section_alpha(s: _Sweep) -> str:
    series = _series(s.swept("alpha_m"), "alpha_m", s.params)
    fig, ax = s.figure()
    _plot_against(ax, series, "alpha_m", "mismatch_mean", 1 / 1000)
    _finish(ax, title="Mismatch against α", xlabel="α [km per step]", ylabel="s/d error")
    columns = [MISMATCH_COLUMN, IDLE_COLUMN]
    return (
        "α is `alpha_m`, the distance a taxi may be sent per step.\n\n"
        + _series_md(series, "alpha_m", "α [km]", lambda v: f"{v / 1000:g}", columns)
        + "\n\n"
        + s.save(fig, "report-alpha.png", "mismatch against α")
    )


def _section_regions(s: _Sweep) -> str:
    rows = s.swept("n_regions", exclude=["regions"])
    series = _series(rows, "n_regions", s.params, exclude=["regions"])
    fig, ax = s.figure()
    _plot_against(ax, series, "n_regions", "idle_km")
    _finish(ax, title="Idle distance against the number of regions", xlabel="regions n")
    ax.set_ylabel("idle km")
    columns = [IDLE_COLUMN, MISMATCH_COLUMN]
    return (
        _series_md(series, "n_regions", "regions n", lambda v: f"{v:g}", columns)
        + "\n\n"
        + s.save(fig, "report-regions.png", "idle km against the number of regions")
    )


def _hourly_idle(run: Path, record: dict) -> pd.DataFrame | None:
    """A run's idle km per local hour from ``steps.parquet`` (or the historical dispatcher's
    ``idle_by_hour.parquet``); hours before ``begin_s`` (a step exactly at it) are left out."""
    if (run / "steps.parquet").is_file():
        steps = pd.read_parquet(run / "steps.parquet", columns=["time_s", "idle_km_total"])
        hourly = idle_km_per_hour(steps)
        hourly = hourly[hourly.index >= record["begin_s"] // 3600]
    elif (run / "idle_by_hour.parquet").is_file():
        hourly = pd.read_parquet(run / "idle_by_hour.parquet").groupby("hour")["idle_km"].sum()
    else:
        return None
    return pd.DataFrame({"hour": hourly.index.astype(int), "idle_km_hour": hourly.to_numpy()})


def _section_horizon(s: _Sweep) -> str:
    rows = s.swept("horizon_steps")
    hourly = _per_run(s, rows, _hourly_idle)
    if hourly.empty:
        raise _NotInSweep("varies horizon_steps, but no run folder has steps.parquet")
    by_hour = _series(hourly, "horizon_steps", s.params, metrics=["idle_km_hour"], also=["hour"])
    by_hour["bar"] = [
        r["series"] if pd.isna(r["horizon_steps"]) else f"{r['series']} T={r['horizon_steps']:g}"
        for r in by_hour.to_dict("records")
    ]
    hours = sorted(by_hour["hour"].unique())
    names = [f"{h % 24:02d}:00" for h in hours]
    bars = {
        label: _bar_stats(part, "hour", "idle_km_hour")
        for label, part in by_hour.groupby("bar", sort=False)
    }
    fig, ax = s.figure(max(7.0, 1.2 + 0.35 * len(hours) * len(bars)), 4.5)
    _grouped_bars(ax, hours, bars, names)
    _finish(ax, title="Idle distance per hour for each horizon T", xlabel="local hour")
    ax.set_ylabel("idle km in the hour")
    table = [
        [name, *(_cell(*b.loc[h, ["mean", "sd", "n"]], ".1f") for b in bars.values())]
        for h, name in zip(hours, names, strict=True)
    ]
    totals = _series(rows, "horizon_steps", s.params)
    columns = [IDLE_COLUMN, MISMATCH_COLUMN]
    return (
        "Idle km per local hour (fleet total):\n\n"
        + _md_table(["hour", *bars], table)
        + "\n\nTotals over the window:\n\n"
        + _series_md(totals, "horizon_steps", "T [steps]", lambda v: f"{v:g}", columns)
        + "\n\n"
        + s.save(fig, "report-horizon.png", "idle km per hour for each T")
    )


def _section_period(s: _Sweep) -> str:
    rows = s.swept("period_s")
    window_s = float(rows["period_s"].max())
    minutes = f"{window_s / 60:g}-min"

    def windows(run: Path, record: dict) -> pd.DataFrame | None:
        if not (run / "slots.parquet").is_file():
            return None
        slots = pd.read_parquet(run / "slots.parquet")
        return common_window_shares(slots, record["period_s"], window_s, record["begin_s"])

    shares = _per_run(s, rows, windows)
    series = _series(rows, "period_s", s.params)
    columns = [IDLE_COLUMN, ("mismatch_mean", "s/d error per slot", ".3f", 1.0)]
    if not shares.empty:
        # one mismatch per (run, window); per replicate the mean over its windows
        per_window = shares.drop_duplicates(["folder", "window"])
        common = _series(per_window, "period_s", s.params, metrics=["mismatch"])
        common = common.rename(columns=lambda c: c.replace("mismatch_", "common_mismatch_"))
        stats = [f"common_mismatch_{x}" for x in ("mean", "sd", "n")]
        series = series.merge(common[["series", "period_s", *stats]], how="left")
        columns.append(("common_mismatch", f"s/d error on {minutes} windows", ".3f", 1.0))
    fig, ax = s.figure()
    _plot_against(ax, series, "period_s", "idle_km", 1 / 60)
    _finish(ax, title="Idle distance against the dispatch period t2", xlabel="t2 [min]")
    ax.set_ylabel("idle km")
    parts = [
        _series_md(series, "period_s", "t2 [min]", lambda v: f"{v / 60:g}", columns),
        s.save(fig, "report-period.png", "idle km against t2"),
    ]
    if shares.empty:
        parts.append("No run folder has slots.parquet: no per-region comparison.")
        return "\n\n".join(parts)
    # per replicate the mean share over its windows, then mean +- sd over replicates
    metrics = ["vacant_share", "request_share"]
    by_region = _series(shares, "period_s", s.params, metrics=metrics, also=["region"])
    by_region["bar"] = [
        f"{r['series']} t2={r['period_s'] / 60:g} min" for r in by_region.to_dict("records")
    ]
    regions = sorted(by_region["region"].unique())
    groups = dict(list(by_region.groupby("bar", sort=False)))
    fig, ax = s.figure(min(16.0, max(7.0, 0.3 * len(regions) * len(groups))), 4.8)
    bars = {label: _bar_stats(part, "region", "vacant_share") for label, part in groups.items()}
    centres = _grouped_bars(ax, regions, bars, [str(int(j)) for j in regions])
    half = 0.4 / len(bars)
    for k, (offset, part) in enumerate(zip(centres, groups.values(), strict=True)):
        ticks = part.set_index("region")["request_share_mean"].reindex(regions).fillna(0)
        label = "request share r_j/R" if k == 0 else None
        ax.hlines(ticks, offset - half, offset + half, colors="black", linewidth=2, label=label)
    _finish(
        ax,
        title=f"Vacant share against request share per region ({minutes} windows)",
        xlabel="region j",
        ylabel="share of the city-wide total",
    )
    ax.set_ylim(bottom=0)
    parts.append(
        f"Supply-demand ratio per region on common {minutes} windows (the largest t2): per "
        "window the vacant counts of its slots are averaged and the requests summed. Bars: the "
        "mean vacant share v_j/N over windows; black ticks: the request share r_j/R.\n\n"
        + s.save(fig, "report-period-regions.png", "vacant and request shares per region")
    )
    return "\n\n".join(parts)


MEASURES = ("mismatch_mean", "idle_km")
ROBUST_PAIRS = (
    ("rhc-robust", "rhc"),
    ("rhc-robust", "none"),
    ("rhc", "none"),
    ("rhc-robust", HISTORICAL_KIND),
    ("rhc", HISTORICAL_KIND),
)


def _section_robust(s: _Sweep) -> str:
    rows = s.done[s.done["kind"].isin(["rhc", "rhc-robust"])]
    slices = [(k, part) for k, part in _slices(rows, s.params, []) if part["kind"].nunique() == 2]
    if not slices:
        raise _NotInSweep(
            "needs completed rows of both kind rhc and kind rhc-robust with otherwise equal "
            "parameters"
        )
    parts, frames = [], []
    for label, part in slices if len(slices) > 1 else [("", slices[0][1])]:
        references = [_reference(s.done, part, s.params, kind) for kind in REFERENCE_KINDS]
        part = pd.concat([part, *references], ignore_index=True)
        kinds = {kind: member for kind, member in part.groupby("kind")}
        stats = aggregate(part, ["kind"], ["mismatch_mean", "idle_km"])
        frames.append(stats.assign(slice=label))
        table = [
            [r["kind"], _stat_cell(r, "mismatch_mean", ".3f"), _stat_cell(r, "idle_km", ".1f")]
            for r in stats.to_dict("records")
        ]
        reductions = [
            [f"{a} vs {b}"]
            + [_cell(*paired_reduction(kinds[a], kinds[b], m), ".1f") for m in MEASURES]
            for a, b in ROBUST_PAIRS
            if a in kinds and b in kinds
        ]
        parts.append(
            (f"**{label}**\n\n" if label else "")
            + _md_table(["dispatcher kind", "s/d error", "idle km"], table)
            + "\n\nReductions in percent (paired by seed and date):\n\n"
            + _md_table(["", "s/d error", "idle km"], reductions)
        )
    parts.append(
        "Paper (event day 2008-05-31): robust RHC reduces the mismatch by 25% against nominal "
        "RHC and by 46% against no dispatch; nominal RHC by 28% against no dispatch. The "
        "paper's no dispatch is the traces' record, `historical` here; `none` is SUMO "
        "without rebalancing."
    )
    stats = pd.concat(frames, ignore_index=True)
    groups = list(dict.fromkeys(stats["slice"]))
    fig, axes = s.figure(11, 4.2, panels=2)
    for ax, metric, name in zip(axes, MEASURES, ("s/d error", "idle km"), strict=True):
        bars = {k: _bar_stats(p, "slice", metric) for k, p in stats.groupby("kind", sort=False)}
        _grouped_bars(ax, groups, bars)
        _finish(ax, title=f"{name}: robust against nominal RHC", ylabel=name)
    parts.append(s.save(fig, "report-robust.png", "robust against nominal RHC"))
    return "\n\n".join(parts)


def _section_pareto(s: _Sweep) -> str:
    configs = configurations(s.table)
    configs = configs.dropna(subset=["idle_km_mean", "mismatch_mean_mean"]).reset_index(drop=True)
    if len(configs) < 2:
        raise _NotInSweep("needs ≥2 configurations with idle km and mismatch")
    objectives = ["idle_km_mean", "mismatch_mean_mean", "wait_mean_s_mean"]
    front = pareto_front(configs[objectives].to_numpy(float))
    fig, ax = s.figure(8, 5.5)
    x, y, wait = configs["idle_km_mean"], configs["mismatch_mean_mean"], configs["wait_mean_s_mean"]
    error = {
        key: np.where(configs[f"{m}_n"] > 1, configs[f"{m}_sd"].fillna(0), 0.0)
        for key, m in (("xerr", "idle_km"), ("yerr", "mismatch_mean"))
    }
    ax.errorbar(x, y, **error, fmt="none", ecolor="0.6", capsize=2, zorder=1)
    timed = wait.notna().to_numpy()
    if timed.any():
        points = ax.scatter(x[timed], y[timed], c=wait[timed] / 60, cmap="viridis", zorder=2)
        fig.colorbar(points, ax=ax, label="mean wait [min]")
    if not timed.all():
        ax.scatter(x[~timed], y[~timed], facecolors="none", edgecolors="0.4", label="no wait")
    if front.any():
        ax.scatter(x[front], y[front], s=160, facecolors="none", edgecolors="red", label="Pareto")
    for label, xi, yi in zip(configs["label"], x, y, strict=True):
        ax.annotate(label, (xi, yi), xytext=(4, 4), textcoords="offset points", fontsize="x-small")
    _finish(ax, title="Idle distance against mismatch", xlabel="idle km", ylabel="s/d error")
    rows = [
        [
            c["label"],
            _stat_cell(c, "idle_km", ".1f"),
            _stat_cell(c, "mismatch_mean", ".3f"),
            _stat_cell(c, "wait_mean_s", ".1f", 1 / 60),
        ]
        for c in configs[front].to_dict("records")
    ]
    return (
        "Pareto-optimal configurations in (idle km, s/d error, mean wait), all minimised "
        "(configurations without a wait are not compared):\n\n"
        + _md_table(["configuration", "idle km", "s/d error", "wait [min]"], rows)
        + "\n\n"
        + s.save(fig, "report-pareto.png", "idle km against mismatch, coloured by wait")
    )


SECTIONS = (
    ("Objective weight β (paper Table table_beta)", _section_beta),
    ("Mismatch against the distance threshold α", _section_alpha),
    ("Idle distance against the number of regions", _section_regions),
    ("Idle distance by hour for each horizon T", _section_horizon),
    ("Dispatch period t2", _section_period),
    ("Robust against nominal RHC", _section_robust),
    ("Pareto front", _section_pareto),
)


@dataclass(frozen=True)
class Report:
    path: Path
    figures: list[Path]


def write_report(folder: str | Path) -> Report:
    """Write ``report.md`` and its ``report-*.png`` figures into a sweep's results folder."""
    folder = Path(folder)
    table = load_results(folder)
    sweep = _Sweep(folder, table, completed(table), parameter_columns(table))
    parts = [
        f"# Sweep report: {folder.name}",
        "Section V-D of Miao et al. (design parameters) on this sweep. Units: distances in km "
        "(the paper: GPS degrees); s/d error is the supply-demand mismatch ‖v/N − r/R‖₁ in "
        "[0, 2], the mean over dispatch slots; waits, t2 in minutes; α in km. Cells are "
        "mean ± sample sd (n replicates over seeds and dates); error bars show ±1 sd.",
        f"## Overview\n\n{_section_overview(sweep)}",
    ]
    missing = []
    for title, section in SECTIONS:
        try:
            parts.append(f"## {title}\n\n{section(sweep)}")
        except _NotInSweep as reason:
            missing.append(f"- {title}: {reason}")
    if missing:
        parts.append("## Not in this sweep\n\n" + "\n".join(missing))
    path = folder / REPORT_FILE
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n\n".join(parts) + "\n", encoding="utf-8")
    tmp.replace(path)
    return Report(path, sweep.figures)
