"""Loading taxi GPS traces in the cabspotting format, with a Parquet cache and a bad-line report.

The format (CRAWDAD epfl/mobility) is one file per taxi, ``new_<cabid>.txt``, plain or
gzip-compressed (``new_<cabid>.txt.gz``), one record per line::

    latitude longitude occupancy unix_time

with occupancy 1 when a passenger is on board and 0 when vacant, and the time in Unix seconds
(UTC). Lines end at ``\\n`` (``\\r\\n`` works too) and may be in any time order; records are
sorted by time per taxi.

Nothing is dropped silently. A line is rejected, counted by kind and sampled as ``file:line``
when it

- ``blank``: is empty or only white space;
- ``header``: has no field that is a number (a column header such as ``lat lon occupancy
  time``);
- ``comma_separated``: has its fields separated by commas or semicolons, not spaces;
- ``field_count``: does not have exactly four whitespace-separated fields;
- ``not_a_number``: has a field that is not a finite decimal number in ASCII (``0x1F``,
  ``1_000`` and full-width digits are not), or a time beyond 64 bits;
- ``time_not_integer``: has a time that is a number but not a whole one (``1211033530.0``);
- ``occupancy``: has an occupancy other than 0 or 1;
- ``time_in_milliseconds``: has a time that is a plausible Unix time in milliseconds (or
  micro- or nanoseconds), not seconds;
- ``time_out_of_range``: has a time before 1990 or from 2100 on, in seconds or any such unit;
- ``swapped_lat_lon``: lies outside the valid area, but inside it with latitude and longitude
  swapped (the columns are latitude first);
- ``outside_area``: lies outside the valid area (by default a generous box around the San
  Francisco Bay: GPS glitches in the data land in Mexico and Canada);
- ``duplicate_time``: repeats the time of an earlier valid record of the same taxi (the first
  one in file order is kept).

Files in the folder that are not named ``new_<cabid>.txt[.gz]`` are counted as ignored, with
samples. A trace file that is a folder, a broken symbolic link or a loop of links, UTF-16 text,
and a folder that cannot be listed, are errors naming the path.

The parsed records are cached as Parquet under a key made of every input file's name, size and
modification time, the loader version and the valid area, so a changed file invalidates the cache.
"""

from __future__ import annotations

import gzip
import hashlib
import logging
import os
import re
import zlib
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from tqdm import tqdm

from rhcsumo.demand.trace_files import (
    TraceFile,
    find_trace_files,
    fingerprint,
    ignored_files,
)
from rhcsumo.demand.trace_report import (
    BAD_HINTS,
    BAD_KINDS,
    SAMPLES_PER_KIND,
    TIME_RANGE_S,
    TraceReport,
)
from rhcsumo.errors import TraceError

# names other modules import from here
__all__ = [
    "BAD_KINDS",
    "BAY_AREA",
    "SAMPLES_PER_KIND",
    "TraceFile",
    "TraceReport",
    "Traces",
    "cache_path",
    "find_trace_files",
    "fingerprint",
    "load_traces",
]

log = logging.getLogger(__name__)

# Bump when parsing or validation changes: old caches then no longer match.
LOADER_VERSION = 4  # 4: ASCII decimal fields only; comma-separated and non-integer time kinds

# (lon_min, lat_min, lon_max, lat_max): the San Francisco Bay Area, generously.
BAY_AREA = (-123.5, 36.5, -121.0, 39.0)


RECORD_COLUMNS = ["taxi", "time", "lat", "lon", "occupied"]

_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1
_READ_THREADS = 2


@dataclass
class _Parsed:
    lat: np.ndarray
    lon: np.ndarray
    occupied: np.ndarray
    time: np.ndarray
    line: np.ndarray  # 1-based line number of each record in its file
    report: TraceReport


_ARROW_READ = pacsv.ReadOptions(column_names=["lat", "lon", "occupied", "time"], use_threads=False)
# No quoting: a '"' is part of its field (which then is not a number), as in the line parser.
_ARROW_PARSE = pacsv.ParseOptions(delimiter=" ", quote_char=False, ignore_empty_lines=False)
_ARROW_CONVERT = pacsv.ConvertOptions(
    column_types={
        "lat": pa.float64(),
        "lon": pa.float64(),
        "occupied": pa.float64(),
        "time": pa.int64(),
    }
)


def _read_bytes(path: Path) -> bytes:
    try:
        if path.name.endswith(".gz"):
            with gzip.open(path, "rb") as handle:
                return handle.read()
        return path.read_bytes()
    except OSError as exc:
        raise TraceError(f"{path}: cannot read the trace file ({exc.strerror or exc})") from None
    except (EOFError, zlib.error) as exc:
        raise TraceError(f"{path}: cannot read the trace file ({exc})") from None


def _parse_fast(data: bytes) -> tuple[np.ndarray, ...] | None:
    """Arrow's C parser on a well-formed file; None if any line does not parse (then go slow).

    Lines end at ``\\n`` (a ``\\r`` before it is dropped); Arrow would also end one at a lone
    ``\\r``, so a file with one goes slow, which counts lines the same way."""
    if not data.strip() or b"\r" in data.replace(b"\r\n", b"\n"):
        return None
    if data.replace(b"\r\n", b"\n").translate(
        None, _FAST_BYTES
    ):  # anything but digits, signs, dots, exponents, space
        return None
    try:
        table = pacsv.read_csv(
            pa.py_buffer(data),
            read_options=_ARROW_READ,
            parse_options=_ARROW_PARSE,
            convert_options=_ARROW_CONVERT,
        )
    except pa.ArrowException:
        return None
    if any(table.column(i).null_count for i in range(4)):
        return None
    return tuple(table.column(name).to_numpy() for name in ("lat", "lon", "occupied", "time"))


# The bytes of a file the fast parser may read: anything else (a letter, "_", "0x", "nan",
# non-ASCII digits) goes through the line parser, which has one grammar for every file.
_FAST_BYTES = b"0123456789+-.eE \n"
_DECIMAL = re.compile(r"^[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$", re.ASCII)
_INTEGER = re.compile(r"^[+-]?[0-9]+$", re.ASCII)


def _parse_slow(data: bytes, name: str, report: TraceReport) -> tuple[np.ndarray, ...]:
    """Line by line, classifying each line that does not parse (only for files that need it)."""
    lat, lon, occ, time, line = [], [], [], [], []
    bad: dict[str, list[int]] = {
        kind: [] for kind in ("blank", "header", "comma_separated", "field_count")
    }
    bad |= {"not_a_number": [], "time_not_integer": []}
    # lines end at "\n" only (str.splitlines would also split at form feeds and the like)
    lines = data.decode("utf-8", errors="replace").split("\n")
    if lines[-1] == "":
        lines.pop()  # the end of the last line, not a line
    report.lines += len(lines)
    for number, raw in enumerate(lines, start=1):
        fields = raw.split()
        if not fields:
            bad["blank"].append(number)
            continue
        if len(fields) != 4 and len(re.split(r"[,;]", raw.strip())) == 4:
            bad["comma_separated"].append(number)
            continue
        if not any(_DECIMAL.match(f) for f in fields):
            bad["header"].append(number)
            continue
        if len(fields) != 4:
            bad["field_count"].append(number)
            continue
        if not all(_DECIMAL.match(f) for f in fields):
            bad["not_a_number"].append(number)
            continue
        if not _INTEGER.match(fields[3]):
            bad["time_not_integer"].append(number)
            continue
        values = [float(f) for f in fields[:3]]
        t = int(fields[3])
        if not all(np.isfinite(values)) or not _INT64_MIN <= t <= _INT64_MAX:
            bad["not_a_number"].append(number)
            continue
        lat.append(values[0])
        lon.append(values[1])
        occ.append(values[2])
        time.append(t)
        line.append(number)
    for kind, numbers in bad.items():
        if numbers:
            report.add(kind, name, numbers, len(numbers))
    return (
        np.asarray(lat, dtype=float),
        np.asarray(lon, dtype=float),
        np.asarray(occ, dtype=float),
        np.asarray(time, dtype=np.int64),
        np.asarray(line, dtype=np.int64),
    )


def _time_kinds(time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of times that look like milliseconds or microseconds, and of the other times
    outside :data:`TIME_RANGE_S`."""
    low, high = TIME_RANGE_S
    outside = (time < low) | (time >= high)
    scaled = np.zeros(time.size, dtype=bool)
    for factor in (1_000, 1_000_000, 1_000_000_000):
        seconds = time // factor
        scaled |= outside & (seconds >= low) & (seconds < high)
    return scaled, outside & ~scaled


def parse_trace_file(path: Path, area: tuple[float, float, float, float] = BAY_AREA) -> _Parsed:
    """Parse and validate one taxi's file; records sorted by time (file order among ties)."""
    name = path.name
    report = TraceReport(folder=str(path.parent), files=1)
    data = _read_bytes(path)
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise TraceError(
            f"{path}: UTF-16 text, not the ASCII lines the format has; convert it (iconv -f "
            "UTF-16 -t ASCII)"
        )
    fast = _parse_fast(data)
    if fast is not None:
        lat, lon, occ, time = fast
        report.lines = lat.size
        line = np.arange(1, lat.size + 1, dtype=np.int64)
        finite = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(occ)
        if not finite.all():
            report.add("not_a_number", name, line[~finite], int((~finite).sum()))
            lat, lon, occ, time, line = (a[finite] for a in (lat, lon, occ, time, line))
    else:
        lat, lon, occ, time, line = _parse_slow(data, name, report)

    good = (occ == 0) | (occ == 1)
    if not good.all():
        report.add("occupancy", name, line[~good], int((~good).sum()))
    scaled, out_of_range = _time_kinds(time)
    for kind, mask in (("time_in_milliseconds", scaled), ("time_out_of_range", out_of_range)):
        mask &= good
        if mask.any():
            report.add(kind, name, line[mask], int(mask.sum()))
        good &= ~mask
    lon_min, lat_min, lon_max, lat_max = area

    def within(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        return (lat >= lat_min) & (lat <= lat_max) & (lon >= lon_min) & (lon <= lon_max)

    inside = within(lat, lon)
    swapped = good & ~inside & within(lon, lat)
    if swapped.any():
        report.add("swapped_lat_lon", name, line[swapped], int(swapped.sum()))
    outside = good & ~inside & ~swapped
    if outside.any():
        report.add("outside_area", name, line[outside], int(outside.sum()))
    keep = good & inside
    lat, lon, occ, time, line = (a[keep] for a in (lat, lon, occ, time, line))

    order = np.argsort(time, kind="stable")
    lat, lon, occ, time, line = (a[order] for a in (lat, lon, occ, time, line))
    repeated = np.zeros(time.size, dtype=bool)
    repeated[1:] = time[1:] == time[:-1]
    if repeated.any():
        report.add("duplicate_time", name, np.sort(line[repeated]), int(repeated.sum()))
        lat, lon, occ, time, line = (a[~repeated] for a in (lat, lon, occ, time, line))
    if time.size == 0:
        if not data.strip():
            what = "it is empty"
        else:
            kinds = ", ".join(
                f"{kind} {count:,}" + (f": {BAD_HINTS[kind]}" if kind in BAD_HINTS else "")
                for kind, count in report.bad.items()
                if count
            )
            what = f"all {report.lines} lines were rejected: {kinds}"
        raise TraceError(f"{path}: no valid record ({what}); fix or remove the file")
    report.records = time.size
    return _Parsed(lat, lon, occ.astype(np.int8), time, line, report)


# ----------------------------------------------------------------------------- the whole folder


@dataclass
class Traces:
    """Every valid record, sorted by taxi then time, and the report of what was rejected.

    ``records`` columns: ``taxi`` (categorical cab id), ``time`` (Unix s, int64), ``lat``,
    ``lon`` (degrees), ``occupied`` (int8, 1 with a passenger).
    """

    records: pd.DataFrame
    report: TraceReport

    @property
    def taxis(self) -> list[str]:
        return list(self.records["taxi"].cat.categories)


def _cache_key(files: list[TraceFile], area: tuple[float, ...]) -> str:
    digest = hashlib.sha256(f"v{LOADER_VERSION};area={area!r}".encode())
    for item in files:
        stat = item.path.stat()
        digest.update(f";{item.path.name}:{stat.st_size}:{stat.st_mtime_ns}".encode())
    return digest.hexdigest()


def cache_path(cache_dir: Path, folder: Path, files: list[TraceFile]) -> Path:
    """One cache file per (folder, set of taxis): a rebuild replaces it instead of adding one."""
    names = ",".join(item.taxi for item in files)
    ident = hashlib.sha256(f"{Path(folder).resolve()}|{names}".encode()).hexdigest()[:16]
    return Path(cache_dir) / f"traces-{ident}.parquet"


def _read_cache(path: Path, key: str) -> Traces | None:
    """The cached traces, or None when the cache is stale (silently) or unreadable (with a
    warning); either way the caller parses the files again and rewrites the cache."""
    try:
        meta = pq.read_schema(path).metadata or {}
    except (OSError, pa.ArrowException) as exc:
        log.warning("the trace cache %s is unreadable (%s); rebuilding it", path, _first_line(exc))
        return None
    if meta.get(b"rhcsumo.key", b"").decode(errors="replace") != key:
        return None
    try:
        records = pq.read_table(path).to_pandas()
        report = TraceReport.from_json(meta[b"rhcsumo.report"].decode())
    except (OSError, pa.ArrowException, KeyError, ValueError, TypeError) as exc:
        log.warning("the trace cache %s is unreadable (%s); rebuilding it", path, _first_line(exc))
        return None
    report.from_cache = True
    return Traces(records, report)


def _first_line(exc: BaseException) -> str:
    return next((line.strip() for line in str(exc).splitlines() if line.strip()), repr(exc))


def _write_cache(path: Path, key: str, traces: Traces) -> None:
    """Atomic: a crash leaves the old cache or none, never half a file."""
    table = pa.Table.from_pandas(traces.records, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"rhcsumo.key"] = key.encode()
    meta[b"rhcsumo.report"] = traces.report.to_json().encode()
    table = table.replace_schema_metadata(meta)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, tmp, compression="lz4")
        os.replace(tmp, path)
    except OSError as exc:
        if tmp.is_file():
            tmp.unlink()
        log.warning(
            "could not write the trace cache %s (%s); the next load parses again", path, exc
        )


def _assemble(files: list[TraceFile], parsed: list[_Parsed], folder: Path) -> Traces:
    report = TraceReport(folder=str(folder))
    for item in parsed:
        report.merge(item.report)
    sizes = np.array([p.time.size for p in parsed])
    codes = np.repeat(
        np.arange(len(files), dtype=np.int16 if len(files) < 2**15 else np.int32), sizes
    )
    records = pd.DataFrame(
        {
            "taxi": pd.Categorical.from_codes(codes, categories=[f.taxi for f in files]),
            "time": np.concatenate([p.time for p in parsed]),
            "lat": np.concatenate([p.lat for p in parsed]),
            "lon": np.concatenate([p.lon for p in parsed]),
            "occupied": np.concatenate([p.occupied for p in parsed]),
        },
        columns=RECORD_COLUMNS,
    )
    return Traces(records, report)


def load_traces(
    folder: str | Path,
    *,
    taxis: Sequence[str] | None = None,
    area: tuple[float, float, float, float] = BAY_AREA,
    cache_dir: str | Path | None = None,
    progress: bool = False,
) -> Traces:
    """Read every taxi's file of ``folder`` (or only ``taxis``), from the cache when it is current.

    Raises :class:`TraceError` for a missing or empty folder, an unreadable file, or a file with
    no valid line. Rejected lines are in ``report`` (and logged), never silently dropped.
    """
    folder = Path(folder)
    files = find_trace_files(folder, taxis)
    area = tuple(float(v) for v in area)
    key = _cache_key(files, area)
    cached_at = cache_path(Path(cache_dir), folder, files) if cache_dir is not None else None
    if cached_at is not None and cached_at.is_file():
        traces = _read_cache(cached_at, key)
        if traces is not None:
            return _reported(traces, folder)
    with ThreadPoolExecutor(_READ_THREADS) as pool:
        jobs = pool.map(lambda item: parse_trace_file(item.path, area), files)
        parsed = list(
            tqdm(jobs, total=len(files), desc="reading traces", unit="file", disable=not progress)
        )
    traces = _assemble(files, parsed, folder)
    if cached_at is not None:
        _write_cache(cached_at, key, traces)
    return _reported(traces, folder)


def _reported(traces: Traces, folder: Path) -> Traces:
    """The traces with the folder's ignored files counted, and a warning naming what was not
    used (every command that reads traces shows it: validate and learn-demand on stderr, a run
    in its log)."""
    names = ignored_files(folder)
    traces.report.ignored_files = len(names)
    traces.report.ignored_samples = names[:SAMPLES_PER_KIND]
    line = traces.report.unused_line()
    if line is not None:
        log.warning("%s", line)
    return traces
