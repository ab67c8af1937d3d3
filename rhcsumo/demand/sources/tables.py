"""Reading a source's table (CSV or Parquet), finding its columns, and parsing times and
numbers row by row so that a bad cell is a counted row, not a failed read.

- **Files**: ``.csv``, ``.csv.gz``, ``.txt`` and ``.tsv`` (tab separated) are read as text,
  every cell a string; ``.parquet``/``.pq`` keep their types. A row's label for samples is
  ``file:line`` (CSV: the header is line 1) or ``file:row`` (Parquet, from 1).
- **Columns**: each field of a format has default column names, tried in order (the New York
  TLC names among them); ``columns: {field: name}`` in the source picks one, which must exist.
- **Times** (:func:`parse_times`), to the local wall clock of ``time_zone``:
  - a date-time without offset (``2024-01-05 17:03:00``) is already local wall-clock time;
  - one with an offset or ``Z`` (``2008-05-20T17:03:12-07:00``) is converted to ``time_zone``;
  - a number is Unix seconds (UTC), converted to ``time_zone``;
  - ``time_format`` (strftime codes) reads other layouts, e.g. ``%m/%d/%Y %I:%M:%S %p``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.errors import DemandSourceError, clip

TEXT_SUFFIXES = (".csv", ".csv.gz", ".txt", ".txt.gz", ".tsv", ".tsv.gz")
PARQUET_SUFFIXES = (".parquet", ".pq")
# Unix seconds a record may have: 1970 (exclusive) to 2100.
UNIX_RANGE_S = (0, 4_102_444_800)
_OFFSET = re.compile(r"(?:Z|[+-]\d\d(?::?\d\d)?)$")
# Local days a wall-clock time may fall on: 1970 to 2100, as for the Unix times.
_MAX_WALL_S = UNIX_RANGE_S[1]


def read_table(path: Path, what: str) -> tuple[pd.DataFrame, np.ndarray]:
    """The table of a CSV or Parquet file and each row's ``file:line`` label."""
    path = Path(path)
    if not path.exists():
        raise DemandSourceError(f"{what} {path} does not exist")
    if path.is_dir():
        raise DemandSourceError(f"{what} {path} is a folder; expected a CSV or Parquet file")
    name = path.name.lower()
    try:
        if name.endswith(PARQUET_SUFFIXES):
            table = _parquet(path, what)
            return table.reset_index(drop=True), _labels(f"{path.name}:row ", len(table), 1)
        if name.endswith(TEXT_SUFFIXES):
            sep = "\t" if ".tsv" in name else ","
            table = pd.read_csv(
                path, sep=sep, dtype=str, keep_default_na=False, skipinitialspace=True
            )
            return table, _labels(f"{path.name}:", len(table), 2)
    except (OSError, ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DemandSourceError(f"{what} {path} cannot be read ({first})") from None
    raise DemandSourceError(
        f"{what} {path}: unknown file type; expected {', '.join(TEXT_SUFFIXES)} or "
        f"{', '.join(PARQUET_SUFFIXES)}"
    )


def _labels(prefix: str, count: int, first: int) -> np.ndarray:
    """``prefix`` and the row's number, for ``count`` rows from ``first`` (an object array)."""
    numbers = pd.Series(np.arange(first, first + count)).astype(str)
    return (prefix + numbers).to_numpy(dtype=object)


def _parquet(path: Path, what: str) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises its own errors (and OSError) for a bad file
        if isinstance(exc, MemoryError):
            raise
        reason = str(exc).replace(str(path), path.name).split(". ")[-1].strip()
        raise DemandSourceError(
            f"{what} {path} is not a Parquet file, or a damaged one ({clip(reason, quote=False)})"
        ) from None


def find_columns(
    table: pd.DataFrame,
    fields: dict[str, tuple[str, ...]],
    chosen: dict[str, str],
    path: Path,
) -> dict[str, str]:
    """The file's column for each field: ``chosen[field]`` (which must exist), else the first
    default name present (case-insensitive); fields without either are left out."""
    unknown = sorted(set(chosen) - set(fields))
    if unknown:
        raise DemandSourceError(
            f"source.columns: {', '.join(unknown)} not a field of this format; choose from "
            f"{', '.join(fields)}"
        )
    present = {str(c).lower(): str(c) for c in table.columns}
    out: dict[str, str] = {}
    for name, defaults in fields.items():
        if name in chosen:
            if chosen[name] not in table.columns:
                raise DemandSourceError(
                    f"{path}: source.columns.{name} is {chosen[name]!r}, which is not a column "
                    f"of the file; it has: {', '.join(map(str, table.columns))}"
                )
            out[name] = chosen[name]
            continue
        for candidate in defaults:
            if candidate.lower() in present:
                out[name] = present[candidate.lower()]
                break
    return out


def require(columns: dict[str, str], fields: list[str], path: Path, table: pd.DataFrame) -> None:
    """Raise unless every field in ``fields`` has a column."""
    missing = [f for f in fields if f not in columns]
    if missing:
        raise DemandSourceError(
            f"{path}: no column for {', '.join(missing)}; the file has "
            f"{', '.join(map(str, table.columns))}; name them in source.columns "
            f"(e.g. columns: {{{missing[0]}: <column>}})"
        )


def numbers(values: pd.Series) -> np.ndarray:
    """Float values of a column; cells that are not finite numbers are NaN."""
    out = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float, na_value=np.nan).copy()
    out[~np.isfinite(out)] = np.nan
    return out


def zone_ids(values: pd.Series) -> np.ndarray:
    """Zone ids as text (a whole number written ``132.0`` is ``132``, as zone files name it);
    empty cells are None. Each distinct value is converted once."""
    codes, uniques = pd.factorize(values, use_na_sentinel=True)
    converted = np.array([_zone_id(u) for u in uniques] + [None], dtype=object)
    return converted[codes]  # code -1 (a missing cell) takes the trailing None


def _zone_id(value: Any) -> str | None:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return None
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    text = str(value).strip()
    try:
        number = float(text)
    except ValueError:
        return text or None
    if not np.isfinite(number):
        return text
    return str(int(number)) if number.is_integer() and abs(number) < 1e15 else text


def parse_times(
    values: pd.Series, time_zone: str, time_format: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local day number, seconds since local midnight and an ok-flag of each cell (see the
    module docstring); a cell that is not a time, or out of 1970-2100, is not ok."""
    wall = _wall_seconds(values, time_zone, time_format)
    ok = np.isfinite(wall) & (wall > UNIX_RANGE_S[0]) & (wall < _MAX_WALL_S)
    safe = np.where(ok, wall, 0.0)
    day = np.floor(safe / 86_400).astype(np.int64)
    return day, safe - day * 86_400.0, ok


def _wall_seconds(values: pd.Series, time_zone: str, time_format: str | None) -> np.ndarray:
    """Seconds since 1970-01-01 00:00 on the local wall clock (NaN where unreadable)."""
    if pd.api.types.is_datetime64_any_dtype(values):
        stamps = values
        if getattr(stamps.dt, "tz", None) is not None:
            stamps = stamps.dt.tz_convert(time_zone).dt.tz_localize(None)
        return _seconds(stamps)
    if pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values):
        return _from_unix(values.to_numpy(dtype=float, na_value=np.nan), time_zone)
    text = values.astype(str).str.strip()
    out = np.full(len(text), np.nan)
    if time_format is not None:
        parsed = pd.to_datetime(text, format=time_format, errors="coerce")
        if getattr(parsed.dt, "tz", None) is not None:
            parsed = parsed.dt.tz_convert(time_zone).dt.tz_localize(None)
        return _seconds(parsed)
    given = (text != "").to_numpy()
    aware = given & text.str.contains(_OFFSET).to_numpy()
    naive = given & ~aware
    if naive.any():
        out[naive] = _seconds(pd.to_datetime(text[naive], errors="coerce", format="ISO8601"))
    if aware.any():
        stamps = pd.to_datetime(text[aware], errors="coerce", utc=True, format="ISO8601")
        out[aware] = _seconds(stamps.dt.tz_convert(time_zone).dt.tz_localize(None))
    # what is no date-time may be Unix seconds (a plain number is no ISO 8601 date-time, but
    # an 8-digit one reads as a basic-format date, 20080520)
    rest = given & np.isnan(out)
    if rest.any():
        numeric = pd.to_numeric(text[rest], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        out[rest] = _from_unix(numeric, time_zone)
    return out


def _seconds(stamps: pd.Series) -> np.ndarray:
    ns = stamps.to_numpy(dtype="datetime64[ns]").astype(np.int64).astype(float)
    ns[stamps.isna().to_numpy()] = np.nan
    return ns / 1e9


def _from_unix(unix_s: np.ndarray, time_zone: str) -> np.ndarray:
    out = np.full(unix_s.shape, np.nan)
    ok = np.isfinite(unix_s) & (unix_s > UNIX_RANGE_S[0]) & (unix_s < UNIX_RANGE_S[1])
    if ok.any():
        stamps = pd.Series(pd.to_datetime(unix_s[ok], unit="s", utc=True))
        out[ok] = _seconds(stamps.dt.tz_convert(time_zone).dt.tz_localize(None))
    return out


def check_time_zone(name: Any) -> str:
    """An IANA time zone name (``America/New_York``), else ValueError listing how to name one."""
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    if not isinstance(name, str) or not name:
        raise ValueError("time_zone must be an IANA name such as America/New_York")
    try:
        ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError):
        raise ValueError(
            f"time_zone {name!r} is not an IANA time zone; use a name such as "
            "America/New_York, Europe/Berlin or UTC"
        ) from None
    return name
