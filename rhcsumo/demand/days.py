"""Which days a demand model is learned on: the traces' complete days
(:func:`rhcsumo.demand.model.complete_days`) without ``history.exclude_dates`` and without the
date a ``leave-day-out`` model holds out."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rhcsumo.config.sections import HistoryConfig
from rhcsumo.demand import history
from rhcsumo.demand.model import DaySelection
from rhcsumo.errors import ConfigError, TraceError


def learning_days(
    cfg: HistoryConfig, selection: DaySelection, held_out: str | None, data: str | None = None
) -> tuple[np.ndarray, dict[str, str]]:
    """The complete days without ``history.exclude_dates`` and ``held_out``, and why each
    other day of the data (``data``: by default "the traces in <history.traces>") is left
    out. A listed date that is no day of the data, and a selection that leaves no day, are
    ConfigErrors."""
    data = data or f"the traces in {cfg.traces}"
    labels = [history.day_label(int(d)) for d in selection.used]
    known = sorted([*labels, *selection.excluded])
    excluded = dict(selection.excluded)
    for date in cfg.exclude_dates or []:
        if date not in known:
            span = f"they run from {known[0]} to {known[-1]}" if known else "they hold no day"
            raise ConfigError(
                f"history.exclude_dates: {date} is not a day of {data} ({span}); remove it or "
                "correct it"
            )
        excluded.setdefault(date, "history.exclude_dates")
    if held_out is not None and held_out in labels:
        excluded[held_out] = "held out: the run's demand.date (history.model: leave-day-out)"
    left = set(cfg.exclude_dates or []) | {held_out}
    used = np.array(
        [d for d, label in zip(selection.used, labels, strict=True) if label not in left]
    )
    if used.size == 0:
        if selection.used.size == 0:
            raise TraceError(_no_complete_day(cfg.traces, selection.excluded, cfg.min_day_share))
        dropped = sorted(set(labels) & left)
        what = ["history.exclude_dates"] if cfg.exclude_dates else []
        if held_out in labels:
            what.append(f"holding out demand.date {held_out} (history.model: leave-day-out)")
        raise ConfigError(
            f"no day left to learn from: {data}: {len(labels)} complete day(s) "
            f"({', '.join(dropped)}), and {' and '.join(what)} leave(s) out all of them; "
            "exclude fewer dates"
        )
    return used.astype(np.int64), excluded


def _no_complete_day(folder: Path, excluded: dict[str, str], min_share: float) -> str:
    shown = ", ".join(f"{day} ({why})" for day, why in list(excluded.items())[:3])
    more = f" and {len(excluded) - 3} more" if len(excluded) > 3 else ""
    return (
        f"no complete day in the traces of {folder} to learn from: a day needs records in its "
        f"first and last local hour and at least history.min_day_share ({min_share:g}) of the "
        f"median day's records; excluded {shown or 'nothing (no records)'}{more}"
    )
