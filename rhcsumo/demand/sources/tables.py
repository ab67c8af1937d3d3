"""Reading a source's table (CSV or Parquet), finding its columns, and parsing times and
numbers row by row so that a bad cell is a counted row, not a failed read.

- **Files**: ``.csv``, ``.csv.gz``, ``.txt`` and ``.tsv`` are read as UTF-8 text, every cell a
  string, with the separator (``,`` ``;`` ``|`` or tab) that the header line has most;
  ``.parquet``/``.pq`` keep their types. Only the columns found are read. A row's label for
  samples is ``file:line`` (CSV: the header is line 1) or ``file:row`` (Parquet, from 1).
- **Columns**: each field of a format has default column names, tried in order (the New York
  TLC names among them) and compared without case, spaces or punctuation; ``columns: {field:
  name}`` in the source picks one, which must exist.
- **Zone ids** are text as written; :func:`match_zones` matches them to a zone file's names,
  else by their whole number (``7`` and ``007``).
- **Times** (:func:`parse_times`), to the local wall clock of ``time_zone``:
  - a date-time without offset (``2024-01-05 17:03:00``) is already local wall-clock time;
  - one with an offset or ``Z`` (``2008-05-20T17:03:12-07:00``) is converted to ``time_zone``;
  - a number is Unix seconds (UTC), converted to ``time_zone``; but an 8-digit whole number
    that is a date (``20240105``, as text or a number) is that date's local midnight;
  - ``time_format`` (strftime codes) reads other layouts, e.g. ``%m/%d/%Y %I:%M:%S %p``, or
    numbers such as ``2024010517`` (``%Y%m%d%H``); with ``%z`` or ``%Z`` in it the cells'
    offsets are converted to ``time_zone``, without them the cells are wall-clock times.
"""

from __future__ import annotations

import gzip
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rhcsumo.errors import DemandSourceError, clip

TEXT_SUFFIXES = (".csv", ".csv.gz", ".txt", ".txt.gz", ".tsv", ".tsv.gz")
PARQUET_SUFFIXES = (".parquet", ".pq")
# Unix seconds a record may have, and the wall-clock seconds: 1970 (exclusive) to 2100.
UNIX_RANGE_S = (0, 4_102_444_800)
# An offset after a time of day (a date alone, 2024-01-05, ends in digits that look like one).
_OFFSET = re.compile(r"[T ]\d{1,2}(?::?\d{2}){0,2}(?:[.,]\d+)?\s*(?:Z|[+-]\d\d(?::?\d\d)?)$")


@dataclass
class Table:
    """A source's table: the columns found for the format's fields (only those are read), a
    ``file:line`` label per row, and every column name of the file (for messages)."""

    frame: pd.DataFrame
    labels: np.ndarray
    found: dict[str, str]
    names: list[str]


def read_table(
    path: Path, what: str, fields: dict[str, tuple[str, ...]], chosen: dict[str, str]
) -> Table:
    """The columns of a CSV or Parquet file that the format's ``fields`` need (see
    :func:`find_columns`), with each row's ``file:line`` label."""
    path = Path(path)
    if not path.exists():
        raise DemandSourceError(f"{what} {path} does not exist")
    if path.is_dir():
        raise DemandSourceError(f"{what} {path} is a folder; expected a CSV or Parquet file")
    name = path.name.lower()
    if name.endswith(PARQUET_SUFFIXES):
        names = _parquet_names(path, what)
        found = find_columns(names, fields, chosen, path)
        frame = _parquet(path, what, sorted(set(found.values())))
        return Table(frame, _labels(f"{path.name}:row ", len(frame), 1), found, names)
    if not name.endswith(TEXT_SUFFIXES):
        raise DemandSourceError(
            f"{what} {path}: unknown file type; expected {', '.join(TEXT_SUFFIXES)} or "
            f"{', '.join(PARQUET_SUFFIXES)}"
        )
    try:
        sep = "\t" if ".tsv" in name else _separator(path)
        options = {
            "sep": sep,
            "dtype": str,
            "keep_default_na": False,
            "index_col": False,
            "skipinitialspace": True,
        }
        names = [str(c) for c in pd.read_csv(path, nrows=0, **options).columns]
        found = find_columns(names, fields, chosen, path)
        usecols = sorted(set(found.values()))
        frame = pd.read_csv(path, usecols=usecols, **options)
    except UnicodeDecodeError as exc:
        raise DemandSourceError(
            f"{what} {path} is not UTF-8 text ({exc.reason} at byte {exc.start}); save it as UTF-8"
        ) from None
    except pd.errors.EmptyDataError:
        raise DemandSourceError(f"{what} {path} is empty; expected a header line") from None
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DemandSourceError(
            f"{what} {path} cannot be read ({clip(first, quote=False)})"
        ) from None
    return Table(frame, _labels(f"{path.name}:", len(frame), 2), found, names)


def _separator(path: Path) -> str:
    """The CSV's separator: whichever of ``,`` ``;`` ``|`` and tab the header line (its first
    line that is not blank, outside quotes) has most."""
    opener = gzip.open if path.name.lower().endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8", errors="replace") as handle:
        header = next((line for line in handle if line.strip()), "")
    header = re.sub(r'"[^"]*"', "", header)  # a quoted name may hold any separator
    counts = {sep: header.count(sep) for sep in (",", ";", "\t", "|")}
    best = max(counts, key=lambda sep: counts[sep])
    return best if counts[best] else ","


def _labels(prefix: str, count: int, first: int) -> np.ndarray:
    """``prefix`` and the row's number, for ``count`` rows from ``first`` (an object array)."""
    numbers = pd.Series(np.arange(first, first + count)).astype(str)
    return (prefix + numbers).to_numpy(dtype=object)


@contextmanager
def _pyarrow_errors(path: Path, what: str, failure: str) -> Iterator[None]:
    """pyarrow's own errors (and OSError) for a bad file as one DemandSourceError line."""
    try:
        yield
    except MemoryError:
        raise
    except Exception as exc:
        reason = str(exc).replace(str(path), path.name).split(". ")[-1].strip()
        raise DemandSourceError(f"{what} {path} {failure} ({clip(reason, quote=False)})") from None


def _parquet_names(path: Path, what: str) -> list[str]:
    import pyarrow.parquet as pq

    with _pyarrow_errors(path, what, "is not a Parquet file, or a damaged one"):
        names = [str(n) for n in pq.read_schema(path).names]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise DemandSourceError(
            f"{what} {path} has more than one column named {', '.join(twice)}; rename them"
        )
    return [n for n in names if n != "__index_level_0__"]


def _parquet(path: Path, what: str, columns: list[str]) -> pd.DataFrame:
    import pyarrow.parquet as pq

    with _pyarrow_errors(path, what, "cannot be read as Parquet"):
        # without pandas' metadata, so that a column written as the index stays a column
        return pq.read_table(path, columns=columns).to_pandas(ignore_metadata=True)


def _key(name: str) -> str:
    """A column name compared without case, spaces or punctuation (``Trip Start Timestamp``
    is ``trip_start_timestamp``)."""
    return re.sub(r"[^0-9a-z]", "", name.lower())


def find_columns(
    names: list[str],
    fields: dict[str, tuple[str, ...]],
    chosen: dict[str, str],
    path: Path,
) -> dict[str, str]:
    """The file's column for each field: ``chosen[field]`` (which must exist), else the first
    default name present, compared without case, spaces or punctuation (the first such column
    of the file); fields without either are left out."""
    unknown = sorted(set(chosen) - set(fields))
    if unknown:
        raise DemandSourceError(
            f"source.columns: {', '.join(unknown)} not a field of this format; choose from "
            f"{', '.join(fields)}"
        )
    present: dict[str, str] = {}
    for name in names:
        present.setdefault(_key(name), name)
    out: dict[str, str] = {}
    for field, defaults in fields.items():
        if field in chosen:
            if chosen[field] not in names:
                raise DemandSourceError(
                    f"{path}: source.columns.{field} is {chosen[field]!r}, which is not a "
                    f"column of the file; it has: {clip(', '.join(names), 300, quote=False)}"
                )
            out[field] = chosen[field]
            continue
        for candidate in defaults:
            if _key(candidate) in present:
                out[field] = present[_key(candidate)]
                break
    return out


def require(columns: dict[str, str], fields: list[str], path: Path, names: list[str]) -> None:
    """Raise unless every field in ``fields`` has a column."""
    missing = [f for f in fields if f not in columns]
    if missing:
        raise DemandSourceError(
            f"{path}: no column for {', '.join(missing)}; the file has "
            f"{clip(', '.join(names), 300, quote=False)}; name them in source.columns "
            f"(e.g. columns: {{{missing[0]}: <column>}})"
        )


# Cells that mean "no value" (pandas' own spellings).
NULLS = frozenset({"", "nan", "na", "n/a", "none", "null", "nat", "<na>", "-nan"})


def given(cells: pd.Series) -> np.ndarray:
    """Cells that hold something: not null, and not a text spelling of null (NULLS)."""
    if pd.api.types.is_object_dtype(cells) or pd.api.types.is_string_dtype(cells):
        text = cells.astype(str).str.strip().str.lower()
        return (cells.notna() & ~text.isin(NULLS)).to_numpy()
    return cells.notna().to_numpy()


def numbers(values: pd.Series) -> np.ndarray:
    """Float values of a column; cells that are not finite numbers are NaN."""
    out = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float, na_value=np.nan).copy()
    out[~np.isfinite(out)] = np.nan
    return out


def zone_ids(values: pd.Series) -> np.ndarray:
    """Zone ids as text, as written (``007`` stays ``007``; a whole number stored as a float,
    ``132.0``, is ``132``); empty cells are None. Each distinct value is converted once."""
    codes, uniques = pd.factorize(values, use_na_sentinel=True)
    converted = np.array([_zone_id(u) for u in uniques] + [None], dtype=object)
    return converted[codes]  # code -1 (a missing cell) takes the trailing None


def _zone_id(value: Any) -> str | None:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return None
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return str(int(value)) if float(value).is_integer() else str(value)
    text = str(value).strip()
    if text.lower() in NULLS:
        return None
    whole = re.fullmatch(r"([+-]?\d+)\.0*", text)
    return whole.group(1) if whole else text


def _whole(text: str) -> int | None:
    match = re.fullmatch(r"[+-]?\d+", text)
    return int(text) if match else None


def match_zones(ids: np.ndarray, zones: tuple[str, ...]) -> np.ndarray:
    """Zone ids as the zone file names them: the same text, else the one zone whose name is
    the same whole number (``7`` and ``007``, ``6075010100`` and ``06075010100``)."""
    names = set(zones)
    by_number: dict[int, list[str]] = {}
    for zone in zones:
        number = _whole(zone)
        if number is not None:
            by_number.setdefault(number, []).append(zone)
    codes, uniques = pd.factorize(pd.Series(ids, dtype=object), use_na_sentinel=True)
    out = []
    for value in uniques:
        text = str(value)
        number = _whole(text) if text not in names else None
        found = by_number.get(number, []) if number is not None else []
        out.append(found[0] if len(found) == 1 else text)
    return np.array([*out, None], dtype=object)[codes]


def parse_times(
    values: pd.Series, time_zone: str, time_format: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Local day number, seconds since local midnight, an ok-flag, and the instant (Unix
    seconds where the cell fixes one: an offset, UTC or a Unix number; NaN for a wall-clock
    time) of each cell (see the module docstring); a cell that is not a time, or out of
    1970-2100, is not ok."""
    wall, instant = _wall_seconds(values, time_zone, time_format)
    ok = np.isfinite(wall) & (wall > UNIX_RANGE_S[0]) & (wall < UNIX_RANGE_S[1])
    safe = np.where(ok, wall, 0.0)
    day = np.floor(safe / 86_400).astype(np.int64)
    return day, safe - day * 86_400.0, ok, np.where(ok, instant, np.nan)


def _wall_seconds(
    values: pd.Series, time_zone: str, time_format: str | None
) -> tuple[np.ndarray, np.ndarray]:
    """Seconds since 1970-01-01 00:00 on the local wall clock, and the Unix seconds where the
    cell fixes the instant (NaN where unreadable, or for a wall-clock time)."""
    if pd.api.types.is_datetime64_any_dtype(values):
        if getattr(values.dt, "tz", None) is None:
            return _seconds(values), np.full(len(values), np.nan)
        return _aware(values, time_zone)
    if _numeric(values):
        number = values.to_numpy(dtype=float, na_value=np.nan)
        if time_format is None:
            return _from_numbers(number, time_zone)
        values = pd.Series(_number_text(number), index=values.index)  # 2024010517: %Y%m%d%H
    text = values.astype(str).str.strip()
    wall, instant = np.full(len(text), np.nan), np.full(len(text), np.nan)
    present = given(text)
    if time_format is not None:  # the format says whether a cell has an offset
        aware = present & bool(re.search(r"%[zZ]", time_format))
    else:
        aware = present & _has_offset(text)
    naive = present & ~aware
    fmt = time_format or "ISO8601"
    if naive.any():
        try:
            stamps = pd.to_datetime(text[naive], errors="coerce", format=fmt)
        except ValueError:  # offsets the pattern did not see: read them as instants
            stamps = None
        if stamps is None or getattr(stamps.dt, "tz", None) is not None:
            aware, naive = present, np.zeros_like(present)
        else:
            wall[naive] = _seconds(stamps)
    if aware.any():
        stamps = pd.to_datetime(text[aware], errors="coerce", utc=True, format=fmt)
        wall[aware], instant[aware] = _aware(stamps, time_zone)
    if time_format is None:
        # what is no date-time may be a number: Unix seconds, or an 8-digit date
        rest = present & np.isnan(wall)
        if rest.any():
            number = pd.to_numeric(text[rest], errors="coerce").to_numpy(
                dtype=float, na_value=np.nan
            )
            wall[rest], instant[rest] = _from_numbers(number, time_zone)
    return wall, instant


def _number_text(number: np.ndarray) -> np.ndarray:
    """Numbers as text for a time_format: whole ones without a fraction, NaN as empty."""
    whole = np.isfinite(number) & (number == np.round(number)) & (np.abs(number) < 1e18)
    out = np.full(number.shape, "", dtype=object)
    out[whole] = number[whole].astype(np.int64).astype(str)
    rest = np.isfinite(number) & ~whole
    out[rest] = number[rest].astype(str)
    return out


def _from_numbers(number: np.ndarray, time_zone: str) -> tuple[np.ndarray, np.ndarray]:
    """Wall clock and instant of numbers: an 8-digit whole number that is a date (20240105) is
    that date's local midnight; any other number is Unix seconds."""
    wall, instant = _from_unix(number, time_zone)
    eight = np.isfinite(number) & (number >= 19000101) & (number <= 21001231)
    eight &= number == np.round(number)
    if eight.any():
        dates = pd.to_datetime(
            pd.Series(number[eight].astype(np.int64).astype(str)), format="%Y%m%d", errors="coerce"
        )
        seconds = _seconds(dates)
        is_date = np.isfinite(seconds)
        idx = np.flatnonzero(eight)[is_date]
        wall[idx], instant[idx] = seconds[is_date], np.nan
    return wall, instant


def _has_offset(text: pd.Series) -> np.ndarray:
    """Which cells end in a UTC offset after a time of day (pyarrow's RE2: ~5x Python's re)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    cells = pa.array(text.to_numpy(dtype=object), type=pa.string(), from_pandas=True)
    found = pc.fill_null(pc.match_substring_regex(cells, _OFFSET.pattern), False)
    return found.to_numpy(zero_copy_only=False).astype(bool)


def _numeric(values: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)


def _aware(stamps: pd.Series, time_zone: str) -> tuple[np.ndarray, np.ndarray]:
    """Wall clock of ``time_zone`` and Unix seconds of time-zone-aware stamps."""
    stamps = stamps.dt.tz_convert(time_zone)
    return _seconds(stamps.dt.tz_localize(None)), _seconds(
        stamps.dt.tz_convert("UTC").dt.tz_localize(None)
    )


def _seconds(stamps: pd.Series) -> np.ndarray:
    ns = stamps.to_numpy(dtype="datetime64[ns]").astype(np.int64).astype(float)
    ns[stamps.isna().to_numpy()] = np.nan
    return ns / 1e9


def _from_unix(unix_s: np.ndarray, time_zone: str) -> tuple[np.ndarray, np.ndarray]:
    """Wall clock of ``time_zone`` and the instant of Unix seconds (NaN outside 1970-2100)."""
    ok = np.isfinite(unix_s) & (unix_s > UNIX_RANGE_S[0]) & (unix_s < UNIX_RANGE_S[1])
    wall = np.full(unix_s.shape, np.nan)
    if ok.any():
        stamps = pd.Series(pd.to_datetime(unix_s[ok], unit="s", utc=True))
        wall[ok] = _seconds(stamps.dt.tz_convert(time_zone).dt.tz_localize(None))
    return wall, np.where(ok, unix_s, np.nan)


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
