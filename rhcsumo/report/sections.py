"""The sections of the sweep report, one per design parameter of the paper."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from rhcsumo.report.figures import (
    _bar_stats,
    _cell,
    _finish,
    _grouped_bars,
    _half_widths,
    _md_table,
    _NotInSweep,
    _per_run,
    _plot_against,
    _series,
    _series_md,
    _stat_cell,
    _Sweep,
)
from rhcsumo.report.plots import idle_km_per_hour
from rhcsumo.report.stats import (
    HISTORICAL_KIND,
    PAPER_BETA,
    PAPER_BETA_COLUMNS,
    REFERENCE_KIND,
    REFERENCE_KINDS,
    _reference,
    _slices,
    _swept,
    aggregate,
    beta_table,
    common_window_shares,
    configurations,
    paired_reduction,
    pareto_front,
)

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
        '(the paper\'s "without dispatch": taxis cruising for street hails), with no waits.'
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
    # per replicate the mean share over its windows, then mean and interval over replicates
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
    ("rhc-robust", REFERENCE_KIND),
    ("rhc", REFERENCE_KIND),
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
        "paper's no dispatch is the traces' record, `historical` here; `nearest` is SUMO "
        "without rebalancing (central matching, parked taxis)."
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
        key: _half_widths(configs[f"{m}_sd"], configs[f"{m}_n"])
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
