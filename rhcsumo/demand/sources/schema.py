"""The one demand schema every source is read into, and the report of the rows not used.

A source is read into :class:`DemandRecords`: a table of requests, one row per request, with
the columns of :data:`REQUEST_SCHEMA`, and, where the source counts drop-offs apart from its
trips (a zone-hour table), a table of drop-offs (:data:`DROPOFF_SCHEMA`).

Times are local: ``day`` is the local day number (days since 1970-01-01 on the source's own
wall clock, :func:`rhcsumo.demand.history.day_number`) and ``time_s`` the seconds since that
day's local midnight. A place is given in one of three ways, per end of the trip: a
longitude/latitude, a zone id of the source's zone file, or a SUMO edge (with an optional
position on it); the columns of the other two ways are empty (NaN or None).

- ``passengers``: persons of the request (1 when the source has none);
- ``earliest_pickup_s``: when the passenger can first be picked up (NaN: at ``time_s``);
- ``dropoff_s``: the recorded drop-off, seconds since the same midnight (NaN when unknown);
- ``source_row``: where the request comes from (``file:line``), for samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

REQUEST_SCHEMA: dict[str, str] = {
    "day": "int64",
    "time_s": "float64",
    "origin_lon": "float64",
    "origin_lat": "float64",
    "origin_zone": "object",
    "origin_edge": "object",
    "origin_pos_m": "float64",
    "destination_lon": "float64",
    "destination_lat": "float64",
    "destination_zone": "object",
    "destination_edge": "object",
    "destination_pos_m": "float64",
    "passengers": "int64",
    "earliest_pickup_s": "float64",
    "dropoff_s": "float64",
    "source_row": "object",
}
DROPOFF_SCHEMA: dict[str, str] = {
    "day": "int64",
    "time_s": "float64",
    "lon": "float64",
    "lat": "float64",
    "zone": "object",
    "edge": "object",
}
SAMPLES_PER_REASON = 5


def frame(columns: dict[str, Any], schema: dict[str, str] = REQUEST_SCHEMA) -> pd.DataFrame:
    """A table of the schema from the columns given; the others are empty (NaN, None, 1
    passenger)."""
    length = max((len(v) for v in columns.values() if np.ndim(v)), default=0)
    out: dict[str, Any] = {}
    for name, dtype in schema.items():
        if name in columns:
            value = columns[name]
        elif name == "passengers":
            value = np.ones(length, dtype=np.int64)
        elif dtype == "object":
            value = np.full(length, None, dtype=object)
        else:
            value = np.full(length, np.nan)
        out[name] = (
            pd.Series(np.asarray(value), dtype=dtype) if length else pd.Series([], dtype=dtype)
        )
    unknown = set(columns) - set(schema)
    if unknown:
        raise ValueError(f"not columns of the schema: {sorted(unknown)}")
    return pd.DataFrame(out)


@dataclass
class SourceReport:
    """What a reader read and what it did not use: rows counted by reason, with up to
    :data:`SAMPLES_PER_REASON` ``file:line`` samples each."""

    source: str
    format: str
    rows: int = 0
    bad: dict[str, int] = field(default_factory=dict)
    samples: dict[str, list[str]] = field(default_factory=dict)
    columns: dict[str, str] = field(default_factory=dict)  # schema field -> the file's column
    notes: dict[str, int] = field(default_factory=dict)  # rows used with an assumption, by why
    first_day: int | None = None  # the local days the source's readable rows cover
    last_day: int | None = None

    @property
    def rejected(self) -> int:
        return sum(self.bad.values())

    def add(self, reason: str, rows: Any, count: int | None = None) -> None:
        """Count ``count`` rows (default: as many as ``rows``) as not used for ``reason``,
        sampling the first of ``rows`` (their ``file:line`` labels)."""
        labels = [str(r) for r in list(rows[:SAMPLES_PER_REASON])]
        count = len(rows) if count is None else count
        if count <= 0:
            return
        self.bad[reason] = self.bad.get(reason, 0) + int(count)
        kept = self.samples.setdefault(reason, [])
        kept.extend(labels[: max(SAMPLES_PER_REASON - len(kept), 0)])

    def span(self, days: np.ndarray) -> None:
        """Widen the days the source covers by ``days`` (local day numbers)."""
        if days.size:
            lo, hi = int(days.min()), int(days.max())
            self.first_day = lo if self.first_day is None else min(self.first_day, lo)
            self.last_day = hi if self.last_day is None else max(self.last_day, hi)

    def summary_lines(self) -> list[str]:
        """A total line, then one line per reason with its samples."""
        used = self.rows - self.rejected
        out = [
            f"{self.format} {self.source}: {used:,} of {self.rows:,} rows used, "
            f"{self.rejected:,} not used"
        ]
        for reason, count in sorted(self.bad.items(), key=lambda kv: -kv[1]):
            out.append(f"  {reason}: {count:,} (e.g. {', '.join(self.samples.get(reason, []))})")
        for note, count in self.notes.items():
            out.append(f"  used, {note}: {count:,}")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "format": self.format,
            "rows": self.rows,
            "used": self.rows - self.rejected,
            "not_used": dict(self.bad),
            "samples": {k: list(v) for k, v in self.samples.items()},
            "columns": dict(self.columns),
            "notes": dict(self.notes),
        }


@dataclass
class DemandRecords:
    """A source read into the schema. ``has_days`` is False for a source whose times carry no
    date (a SUMO route file, a table by hour of day): all its rows are of ``day`` of the
    source's ``date``, and a learned model gets one day, so no bootstrap spread."""

    requests: pd.DataFrame
    report: SourceReport
    has_days: bool = True
    dropoffs: pd.DataFrame | None = None  # drop-offs counted apart from the trips

    @property
    def days(self) -> np.ndarray:
        """The local day numbers the source has rows on, sorted."""
        days = [self.requests["day"].to_numpy()]
        if self.dropoffs is not None:
            days.append(self.dropoffs["day"].to_numpy())
        return np.unique(np.concatenate(days)).astype(np.int64)

    def dropoff_events(self) -> pd.DataFrame:
        """Every drop-off of the source in :data:`DROPOFF_SCHEMA`: the separate table if there
        is one, else each request's recorded drop-off (or, without one, a drop-off at its
        destination at its request time: the trip counted in the slot it starts in)."""
        if self.dropoffs is not None:
            return self.dropoffs
        r = self.requests
        at = r["dropoff_s"].to_numpy()
        at = np.where(np.isnan(at), r["time_s"].to_numpy(), at)
        days = r["day"].to_numpy() + (at // 86_400).astype(np.int64)
        return frame(
            {
                "day": days,
                "time_s": at % 86_400,
                "lon": r["destination_lon"].to_numpy(),
                "lat": r["destination_lat"].to_numpy(),
                "zone": r["destination_zone"].to_numpy(),
                "edge": r["destination_edge"].to_numpy(),
            },
            DROPOFF_SCHEMA,
        )
