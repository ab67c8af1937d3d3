"""The paper's claims beside this replay's figures and the road's (``paper.md``; pure over the
results tables).

The claims are found by the methods' names in the replay results (the ``scenarios/paper*.yaml``
files name them so): ``historical``, ``rhc``, ``rhc-no-realtime``, ``rhc-oracle`` (method
comparison); ``rhc-beta-0/2/10`` (the beta table); ``rhc-alpha-*``; ``rhc-T2/4/8``; a sweep over
``dispatch.period_s`` (t2) or ``regions.grid``; ``rhc-robust`` (the event day). The road column
reads a SUMO ``replications.parquet`` (``--road``) for the same methods where it has them.

**Aggregation.** The paper's beta table has an s/d error of 2.664 without dispatch, above the
per-step maximum of 2, and idle distances of a few degrees. :func:`readings` computes the traces'
own record (``historical``, which does not depend on any controller) under each candidate
reading; the one nearest the paper's figure is used for the beta table's absolute values.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.replay.report import change_text, paired_change
from rhcsumo.report.intervals import mean_interval

PAPER_SD_NO_DISPATCH = 2.664
PAPER_IDLE_NO_DISPATCH = 4.519
BETA_TABLE = {  # beta: (s/d error, idle distance, total cost)
    0: (0.645, 3.056, 0.645),
    2: (1.998, 1.718, 5.434),
    10: (2.049, 1.096, 13.009),
}


def readings(results: pd.DataFrame, t2_s: float = 600.0, T: int = 2) -> pd.DataFrame:
    """The traces' own s/d error and idle distance (weekday means) under each reading, beside
    the paper's "without dispatch" column."""
    h = results[results["dispatcher"] == "historical"]
    sd = float(h["mismatch_plan_mean"].mean())
    per_slot = float(h["idle_deg_per_slot"].mean())
    per_hour = float(h["idle_deg_per_hour"].mean())
    inside = (
        float(h["idle_deg_inside_per_slot"].mean()) if "idle_deg_inside_per_slot" in h else np.nan
    )
    steps_per_hour = 3600.0 / t2_s
    taxis = float(h["taxis"].mean())
    rows = [
        ("s/d", "per t2 step", sd),
        ("s/d", f"sum over the horizon (T = {T} steps)", T * sd),
        ("s/d", f"sum over an hour ({steps_per_hour:g} steps of t2)", steps_per_hour * sd),
        ("idle", "city-wide per t2 slot [deg]", per_slot),
        ("idle", "city-wide per t2 slot, inside the regions [deg]", inside),
        ("idle", "city-wide per hour [deg]", per_hour),
        ("idle", "per taxi per day [deg]", float(h["idle_deg"].mean()) / taxis),
        ("idle", "per taxi per hour [deg]", per_hour / taxis),
    ]
    frame = pd.DataFrame(rows, columns=["quantity", "reading", "traces"])
    frame["paper"] = np.where(
        frame["quantity"] == "s/d", PAPER_SD_NO_DISPATCH, PAPER_IDLE_NO_DISPATCH
    )
    frame["ratio"] = frame["traces"] / frame["paper"]
    return frame


def chosen(frame: pd.DataFrame, quantity: str) -> pd.Series:
    """The reading whose figure is nearest the paper's (smallest |log ratio|)."""
    rows = frame[(frame["quantity"] == quantity) & np.isfinite(frame["ratio"])]
    return rows.iloc[int(np.argmin(np.abs(np.log(rows["ratio"].to_numpy()))))]


def _group(results: pd.DataFrame, labels: list[str]) -> pd.DataFrame | None:
    """The (source, variant) whose methods include every label, over the most days (the
    method comparison over every weekday rather than a sweep's variant over three)."""
    best, days = None, 0
    for _, rows in results.groupby(["source", "variant"], sort=True):
        if set(labels) <= set(rows["dispatcher"]) and rows["date"].nunique() > days:
            best, days = rows, rows["date"].nunique()
    return best


def _pct(rows, label, metric, against="historical") -> str:
    return change_text(paired_change(rows, label, metric, against)) if rows is not None else "-"


def _mean(rows, label, metric, digits=3, scale=1.0) -> str:
    if rows is None:
        return "-"
    m, h, n = mean_interval(rows.loc[rows["dispatcher"] == label, metric] * scale)
    if n == 0:
        return "-"
    return f"{m:.{digits}f}" + ("" if math.isnan(h) else f" ± {h:.{digits}f}")


def _has(rows: pd.DataFrame | None, metric: str) -> bool:
    return rows is not None and metric in rows and rows[metric].notna().any()


def _road(road: pd.DataFrame | None, label: str, metric: str) -> str:
    if road is None or label not in set(road["dispatcher"]):
        return "-"
    return change_text(paired_change(road, label, metric))


def road_table(path: Path | None) -> pd.DataFrame | None:
    """A SUMO run's table by date: a replications folder's ``replications.parquet`` or a date
    sweep's ``results.parquet`` (or the file), or None; ``mismatch_plan`` is its plan against
    the forecast r^1."""
    if path is None:
        return None
    path = Path(path)
    if path.is_dir():
        names = ("replications.parquet", "results.parquet")
        found = [path / n for n in names if (path / n).is_file()]
        if not found:
            from rhcsumo.errors import RhcsumoError

            raise RhcsumoError(f"report --road: {path} has no {' or '.join(names)}")
        path = found[0]
    table = pd.read_parquet(path)
    if "date" not in table and "demand.date" in table:  # a sweep's results, by date
        table = table.assign(date=table["demand.date"].astype(str))
    for name in ("mismatch_plan_predicted_mean", "mismatch_plan_predicted", "mismatch_mean"):
        if name in table:
            table = table.assign(mismatch_plan=table[name])
            break
    return table


# (claim, the paper's figure, method, metric, against, the road's metric or None)
METHOD_CLAIMS = (
    ("idle distance, rhc against no dispatch", "-52%", "rhc", "idle_deg", "historical",
     "idle_km"),
    ("idle distance, rhc-no-realtime against no dispatch", "-17.6%", "rhc-no-realtime",
     "idle_deg", "historical", "idle_km"),
    ("idle distance, rhc-oracle against no dispatch", "-68%", "rhc-oracle", "idle_deg",
     "historical", "idle_km"),
    ("idle distance inside the regions, rhc against no dispatch", "-52%", "rhc",
     "idle_deg_inside", "historical", None),
    ("s/d error of the plan, rhc against no dispatch", "-45%", "rhc", "mismatch_plan_mean",
     "historical", "mismatch_plan"),
    ("s/d error realised, rhc against no dispatch", "(not reported)", "rhc",
     "mismatch_realised_mean", "historical", None),
    ("idle distance, nearest (no rebalancing in the replay) against the traces", "-", "nearest",
     "idle_deg", "historical", "idle_km"),
)  # fmt: skip
EVENT_CLAIMS = (
    ("event day: s/d, rhc-robust against rhc", "-25%", "rhc-robust", "mismatch_plan_mean",
     "rhc", None),
    ("event day: s/d, rhc-robust against no dispatch", "-46%", "rhc-robust",
     "mismatch_plan_mean", "historical", None),
    ("event day: s/d, rhc against no dispatch", "-28%", "rhc", "mismatch_plan_mean",
     "historical", None),
)  # fmt: skip


def claims(results: pd.DataFrame, road: pd.DataFrame | None = None) -> list[tuple[str, ...]]:
    """(claim, paper, replay, road) rows for every claim the results hold."""
    rows: list[tuple[str, ...]] = []
    for specs, group in (
        (METHOD_CLAIMS, _group(results, ["historical", "rhc"])),
        (EVENT_CLAIMS, _group(results, ["historical", "rhc", "rhc-robust"])),
    ):
        for claim, paper, label, metric, against, road_metric in specs:
            replay = _pct(group, label, metric, against) if _has(group, metric) else "-"
            on_road = _road(road, label, road_metric) if road_metric else "-"
            rows.append((claim, paper, replay, on_road))
    return rows


def beta_rows(results: pd.DataFrame, reading: pd.DataFrame) -> list[tuple[str, ...]]:
    """The beta table in the chosen readings: s/d, idle and s/d + beta idle per beta."""
    b = _group(results, ["historical", "rhc-beta-0", "rhc-beta-2", "rhc-beta-10"])
    if b is None:
        return []
    sd_read, idle_read = chosen(reading, "s/d"), chosen(reading, "idle")
    sd_factor = sd_read["traces"] / reading.iloc[0]["traces"]  # per step -> the reading
    idle_col = {
        "city-wide per t2 slot [deg]": "idle_deg_per_slot",
        "city-wide per t2 slot, inside the regions [deg]": "idle_deg_inside_per_slot",
        "city-wide per hour [deg]": "idle_deg_per_hour",
    }.get(idle_read["reading"], "idle_deg_per_slot")
    if not _has(b, idle_col):  # a run from before the reading existed: all driving
        idle_col = "idle_deg_per_slot"
    out = []
    for beta, (p_sd, p_idle, p_cost) in BETA_TABLE.items():
        label = f"rhc-beta-{beta}"
        sd = b.loc[b["dispatcher"] == label, "mismatch_plan_mean"] * sd_factor
        idle = b.loc[b["dispatcher"] == label, idle_col]
        cost = sd.to_numpy() + beta * idle.to_numpy()
        out.append(
            (
                f"beta {beta}",
                f"{p_sd} / {p_idle} / {p_cost}",
                f"{_fmt(sd)} / {_fmt(idle)} / {_fmt(cost)}",
            )
        )
    h = b[b["dispatcher"] == "historical"]
    sd = h["mismatch_plan_mean"] * sd_factor
    idle = h[idle_col]
    out.append(
        (
            f"without dispatch (cost at beta 10); idle is {idle_col}",
            "2.664 / 4.519 / 47.854",
            f"{_fmt(sd)} / {_fmt(idle)} / {_fmt(sd.to_numpy() + 10 * idle.to_numpy())}",
        )
    )
    return out


def _fmt(values) -> str:
    m, h, n = mean_interval(values)
    return "-" if n == 0 else f"{m:.3f}" + ("" if math.isnan(h) else f" ± {h:.3f}")


def trend_rows(results: pd.DataFrame) -> list[tuple[str, str, str]]:
    """T, t2, alpha and regions: the rhc's idle distance and s/d per value."""
    out = []
    t = _group(results, ["rhc-T2", "rhc-T4", "rhc-T8"])
    if t is not None:
        cells = ", ".join(f"T={k}: {_mean(t, f'rhc-T{k}', 'idle_deg_per_slot')}" for k in (2, 4, 8))
        out.append(("T = 4 better than 2, 8 worst (idle deg per slot)", "T4 < T2 < T8", cells))
    alphas = sorted(
        {d for d in results["dispatcher"] if d.startswith("rhc-alpha-")},
        key=lambda d: float(d.removeprefix("rhc-alpha-")),
    )
    a = _group(results, alphas) if alphas else None
    if a is not None:
        cells = ", ".join(
            f"{d.removeprefix('rhc-')}: {_mean(a, d, 'mismatch_plan_mean')}" for d in alphas
        )
        out.append(("s/d falls as alpha grows (plan, per step)", "falling", cells))
    for column, claim, paper in (
        (
            "dispatch.period_s",
            "smaller t2 better until 1 minute (idle deg per slot of 10 min)",
            "t2=1 min no better than 10",
        ),
        (
            "regions.grid",
            "idle falls with more regions, then flat (idle deg per slot)",
            "falling, then flat",
        ),
    ):
        if column not in results:
            continue
        sub = results[results[column].notna() & (results["dispatcher"] == "rhc")]
        if sub.empty:
            continue
        cells = []
        for value, rows in sub.groupby(column, sort=False):
            per_10min = rows["idle_deg_per_hour"] / 6.0
            cells.append(f"{value}: {_fmt(per_10min)}")
        out.append((claim, paper, ", ".join(cells)))
    return out


DIAGNOSTICS = (
    ("rhc_J_E1_relaxed_mean", "s/d of X^1, relaxed LP"),
    ("rhc_J_E1_rounded_mean", "s/d of X^1, rounded (sent)"),
    ("rhc_J_D_deg_relaxed_mean", "LP distance over T, relaxed [deg]"),
    ("rhc_J_D_deg_rounded_mean", "LP distance over T, rounded [deg]"),
    ("rhc_moved_total", "taxis sent in the window"),
    ("mismatch_realised_mean", "s/d realised (per step)"),
    ("return_deg", "return legs in the window [deg]"),
    ("pickups_across_regions", "pickups across regions in the window"),
    ("service_rate", "requests served"),
)


def diagnostics(results: pd.DataFrame) -> list[str]:
    """What explains a replay figure: the LP's relaxed against its rounded plan, and the plant's
    own legs, per method of the first variant that has an RHC (means over the days)."""
    rhc = results[results["dispatcher"].str.startswith("rhc")]
    if rhc.empty or "rhc_J_E1_relaxed_mean" not in results:
        return []
    first = rhc.iloc[0]
    same = (results["source"] == first["source"]) & (results["variant"] == first["variant"])
    rows = results[same]
    labels = [m for m in dict.fromkeys(rows["dispatcher"]) if m != "historical"]
    lines = [
        "",
        f"## Diagnostics ({first['source']}, {first['variant']})",
        "",
        "| measure | " + " | ".join(labels) + " |",
        "|---|" + "---:|" * len(labels),
    ]
    for metric, name in DIAGNOSTICS:
        if metric in rows:
            cells = [_mean(rows, m, metric) for m in labels]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def write_paper(
    root: Path, results: pd.DataFrame, cv: dict[str, Any] | None = None, road=None
) -> Path:
    """``paper.md`` in ``root``: the readings, the claims, the beta table and the trends."""
    results = results.copy()
    if "source" not in results:
        results["source"] = root.name
    lines = ["# The paper's claims: paper, this replay, the road", ""]
    if (results["dispatcher"] == "historical").any():
        reading = readings(_group(results, ["historical"]))  # the run over the most days
        lines += [
            "## Aggregation of the paper's s/d error and idle distance",
            "",
            "The traces' own record (no controller involved) under each reading:",
            "",
            "| quantity | reading | traces | paper (no dispatch) | ratio |",
            "|---|---|---:|---:|---:|",
        ]
        for r in reading.itertuples(index=False):
            lines.append(
                f"| {r.quantity} | {r.reading} | {r.traces:.3f} | {r.paper} | {r.ratio:.2f} |"
            )
        lines += [
            "",
            f"Chosen: s/d {chosen(reading, 's/d')['reading']}; idle "
            f"{chosen(reading, 'idle')['reading']} (the nearest to the paper).",
            "",
        ]
        beta = beta_rows(results, reading)
        if beta:
            lines += [
                "## The beta table (s/d / idle / total)",
                "",
                "| beta | paper | replay |",
                "|---|---|---|",
            ]
            lines += [f"| {a} | {b} | {c} |" for a, b, c in beta]
            lines.append("")
    lines += [
        "## Claims (replay: mean ± 95 % interval over the days, paired by day)",
        "",
        "| claim | paper | replay | road (SUMO) |",
        "|---|---:|---:|---:|",
    ]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in claims(results, road)]
    trends = trend_rows(results)
    if trends:
        lines += ["", "## Parameters", "", "| claim | paper | replay |", "|---|---|---|"]
        lines += [f"| {a} | {b} | {c} |" for a, b, c in trends]
    lines += diagnostics(results)
    if cv:
        lines += [
            "",
            "## Cross-validation error of C",
            "",
            "| variant | paper | replay |",
            "|---|---:|---:|",
        ]
        lines += [f"| {k} | 34.8% | {v} |" for k, v in cv.items() if v is not None]
    path = root / "paper.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def combined_results(folders: list[Path]) -> pd.DataFrame:
    """The results of several replay folders, each tagged with its ``source``."""
    frames = []
    for folder in folders:
        frame = pd.read_parquet(Path(folder) / "results.parquet")
        frame["source"] = Path(folder).parent.name + "/" + Path(folder).name
        frames.append(frame)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def is_replay_folder(folder: Path) -> bool:
    folder = Path(folder)
    if not (folder / "results.parquet").is_file() or not (folder / "timing.json").is_file():
        return False
    return "day_runs" in json.loads((folder / "timing.json").read_text(encoding="utf-8"))


def report_replays(folders: list[Path], road: Path | None = None) -> Path:
    """``report`` on replay folders: ``paper.md`` in the last, from all of them (and the road's
    replications with ``road``)."""
    from rhcsumo.errors import RhcsumoError

    others = [str(f) for f in folders if not is_replay_folder(f)]
    if others:
        raise RhcsumoError(f"report: not replay results folders: {', '.join(others)}")
    if road is not None and not road.exists():
        raise RhcsumoError(f"report --road: no such file or folder: {road}")
    return write_paper(folders[-1], combined_results(folders), None, road_table(road))
