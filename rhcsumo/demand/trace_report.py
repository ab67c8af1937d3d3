"""What a trace load read and what it rejected: the kinds of line that are not used, counted
with ``file:line`` samples (:mod:`rhcsumo.demand.traces` documents each kind)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field

BAD_KINDS = (
    "blank",
    "header",
    "comma_separated",
    "field_count",
    "not_a_number",
    "time_not_integer",
    "occupancy",
    "time_in_milliseconds",
    "time_out_of_range",
    "swapped_lat_lon",
    "outside_area",
    "duplicate_time",
)
# What each kind of rejected line most likely means, for the report.
BAD_HINTS = {
    "header": "a column header",
    "comma_separated": "fields separated by commas, not the spaces the format has",
    "time_not_integer": "times with a fraction or an exponent, not whole seconds",
    "time_in_milliseconds": "times in milliseconds, not the seconds the format has",
    "time_out_of_range": "times before 1990 or after 2100",
    "swapped_lat_lon": "longitude first: the format is latitude longitude occupancy time",
}
# Unix seconds a GPS trace may have: 1990-01-01 to 2100-01-01.
TIME_RANGE_S = (631_152_000, 4_102_444_800)
SAMPLES_PER_KIND = 5


@dataclass
class TraceReport:
    """What a load read and what it rejected (counts per kind, a few ``file:line`` samples)."""

    folder: str
    files: int = 0
    lines: int = 0
    records: int = 0
    bad: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BAD_KINDS, 0))
    samples: dict[str, list[str]] = field(default_factory=lambda: {k: [] for k in BAD_KINDS})
    from_cache: bool = False
    ignored_files: int = 0  # files of the folder that are not trace files
    ignored_samples: list[str] = field(default_factory=list)

    @property
    def rejected(self) -> int:
        return sum(self.bad.values())

    def add(self, kind: str, file: str, line_numbers: Iterable[int], count: int) -> None:
        self.bad[kind] += count
        room = SAMPLES_PER_KIND - len(self.samples[kind])
        if room > 0:
            self.samples[kind].extend(f"{file}:{n}" for n in list(line_numbers)[:room])

    def merge(self, other: TraceReport) -> None:
        self.files += other.files
        self.lines += other.lines
        self.records += other.records
        for kind in BAD_KINDS:
            self.bad[kind] += other.bad[kind]
            room = SAMPLES_PER_KIND - len(self.samples[kind])
            self.samples[kind].extend(other.samples[kind][: max(room, 0)])

    def summary_lines(self) -> list[str]:
        """Human-readable lines: totals, then one line per kind of rejected line."""
        source = " (from cache)" if self.from_cache else ""
        out = [
            f"{self.records:,} records from {self.files} files in {self.folder}{source}; "
            f"{self.rejected:,} of {self.lines:,} lines rejected"
        ]
        for kind in BAD_KINDS:
            if self.bad[kind]:
                hint = f", {BAD_HINTS[kind]}" if kind in BAD_HINTS else ""
                out.append(
                    f"  {kind}: {self.bad[kind]:,}{hint} (e.g. {', '.join(self.samples[kind])})"
                )
        if self.ignored_files:
            out.append(
                f"  ignored files: {self.ignored_files:,}, not named new_<cabid>.txt[.gz] (e.g. "
                f"{', '.join(self.ignored_samples)})"
            )
        return out

    def unused_line(self) -> str | None:
        """One line naming what was not used (rejected lines by kind, ignored files), or None."""
        parts = [
            f"{kind} {self.bad[kind]:,} (e.g. {self.samples[kind][0]}"
            + (f"; {BAD_HINTS[kind]}" if kind in BAD_HINTS else "")
            + ")"
            for kind in BAD_KINDS
            if self.bad[kind]
        ]
        if self.ignored_files:
            files = "file" if self.ignored_files == 1 else "files"
            parts.append(f"{self.ignored_files:,} other {files} (e.g. {self.ignored_samples[0]})")
        if not parts:
            return None
        return (
            f"traces {self.folder}: {self.rejected:,} of {self.lines:,} lines not used: "
            + ", ".join(parts)
        )

    def to_json(self) -> str:
        data = {
            k: getattr(self, k)
            for k in ("folder", "files", "lines", "records", "ignored_files", "ignored_samples")
        }
        return json.dumps({**data, "bad": self.bad, "samples": self.samples})

    @classmethod
    def from_json(cls, text: str) -> TraceReport:
        data = json.loads(text)
        return cls(**data)
