"""``python -m rhcsumo report RESULTS_DIR``: every section of the sweep report
(:mod:`rhcsumo.report.stats` explains replicates and aggregates; cells show the mean and the
half-width of its 95% interval). A sweep over dates and seeds only (one configuration per
dispatcher, as ``run`` with replications makes) gets the replications' comparison first:
:func:`rhcsumo.report.replications.replication_markdown` and its figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rhcsumo.config.scenario import default_baseline
from rhcsumo.report.figures import _NotInSweep, _Sweep
from rhcsumo.report.replication_figures import write_replication_figures
from rhcsumo.report.replications import replication_markdown
from rhcsumo.report.sections import SECTIONS, _section_overview
from rhcsumo.report.stats import REPORT_FILE, completed, load_results, parameter_columns

PREFIX = "report-replications-"


@dataclass(frozen=True)
class Report:
    path: Path
    figures: list[Path]
    replications: str | None = None  # the replications' comparison, when the sweep has one


def replications_section(s: _Sweep) -> str:
    """Means with intervals and paired differences against the default baseline, when every
    dispatcher has one configuration (the sweep varies only dates and seeds) and a dispatcher
    has at least two replicates."""
    t = s.table
    by_label = t.groupby("dispatcher", sort=False)
    varied = [p for p in s.params if by_label[p].nunique(dropna=False).max() > 1]
    replicates = by_label[["date", "seed"]].apply(lambda g: len(g.drop_duplicates())).max()
    if varied or replicates < 2:
        raise _NotInSweep(
            "needs runs that differ only in date and seed (one configuration per dispatcher) "
            + (f"but {', '.join(varied)} vary within a dispatcher" if varied else "and ≥2 of them")
        )
    pairs = dict(zip(t["dispatcher"], t["kind"], strict=True))
    text = replication_markdown(t, default_baseline(pairs.items()))
    figures, notes = write_replication_figures(s.folder, t, prefix=PREFIX)
    s.figures.extend(figures)
    extra = [f"![{p.stem}]({p.name})" for p in figures] + [f"- {n}" for n in notes]
    return text + ("\n\n" + "\n".join(extra) if extra else "")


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
        "mean ± the half-width of its 95% confidence interval (Student t, n - 1 degrees of "
        "freedom; n replicates over seeds and dates); error bars show the same interval.",
        f"## Overview\n\n{_section_overview(sweep)}",
    ]
    missing, replications = [], None
    try:
        replications = replications_section(sweep)
        parts.append(f"## Replications\n\n{replications}")
    except _NotInSweep as reason:
        missing.append(f"- Replications: {reason}")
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
    return Report(path, sweep.figures, replications)
