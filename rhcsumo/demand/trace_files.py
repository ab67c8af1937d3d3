"""The files of a trace folder: ``new_<cabid>.txt[.gz]`` per taxi, the other files (counted as
ignored), and the folder's fingerprint; a folder or file that cannot be one is a TraceError
naming the path."""

from __future__ import annotations

import errno
import hashlib
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rhcsumo.errors import TraceError, TracesMissingError

_FILE_NAME = re.compile(r"^new_(?P<cab>.+)\.txt(?P<gz>\.gz)?$")


@dataclass(frozen=True)
class TraceFile:
    taxi: str
    path: Path


def _entries(folder: Path) -> list[Path]:
    """The folder's entries, sorted; TraceError naming it when it cannot be listed."""
    try:
        if folder.exists() and not folder.is_dir():
            raise TraceError(
                f"history.traces {folder} is a file; give the folder that holds the "
                "new_<cabid>.txt[.gz] files"
            )
        if not folder.is_dir():
            raise TracesMissingError(
                f"trace folder not found: {folder} (the cabspotting traces, CRAWDAD "
                "epfl/mobility, do not ship with rhcsumo: get them and set history.traces to "
                "the folder that holds their new_<cabid>.txt[.gz] files)"
            )
        return sorted(folder.iterdir())
    except OSError as exc:
        raise TraceError(f"{folder}: cannot list the trace folder ({exc.strerror})") from None


def _check_trace_entry(path: Path) -> None:
    """TraceError naming a trace file's path when it is not a readable regular file."""
    try:
        if path.is_symlink() and not path.exists():
            try:
                path.resolve(strict=True)
            except RuntimeError:
                raise TraceError(f"{path}: a loop of symbolic links, not a trace file") from None
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise TraceError(
                        f"{path}: a loop of symbolic links, not a trace file"
                    ) from None
            raise TraceError(f"{path}: a broken symbolic link (to {os.readlink(path)})")
        if path.is_dir():
            raise TraceError(f"{path}: a folder, not a trace file; rename or remove it")
        if not path.is_file():
            raise TraceError(f"{path}: not a regular file (a device or pipe); remove it")
    except OSError as exc:
        raise TraceError(f"{path}: cannot read the trace file ({exc.strerror})") from None


def find_trace_files(folder: Path, taxis: Sequence[str] | None = None) -> list[TraceFile]:
    """The ``new_<cabid>.txt[.gz]`` files of a folder, by taxi id; other files are ignored
    (:func:`ignored_files` counts them)."""
    folder = Path(folder)
    found: dict[str, Path] = {}
    for path in _entries(folder):
        match = _FILE_NAME.match(path.name)
        if match is None:
            continue
        _check_trace_entry(path)
        cab = match["cab"]
        if cab in found:
            raise TraceError(
                f"taxi {cab!r} has two trace files in {folder}: {found[cab].name} and "
                f"{path.name}; keep one"
            )
        found[cab] = path
    if not found:
        raise TracesMissingError(
            f"no trace files (new_<cabid>.txt or new_<cabid>.txt.gz) in {folder}"
        )
    if taxis is not None:
        missing = [t for t in taxis if t not in found]
        if missing:
            raise TraceError(f"no trace file for taxi(s) {', '.join(missing[:5])} in {folder}")
        found = {t: found[t] for t in taxis}
    return [TraceFile(cab, path) for cab, path in sorted(found.items())]


def ignored_files(folder: Path) -> list[str]:
    """The names of the folder's entries that are not trace files."""
    return [p.name for p in _entries(Path(folder)) if _FILE_NAME.match(p.name) is None]


def fingerprint(folder: Path) -> dict[str, Any]:
    """The trace files of ``folder`` by name, size and modification time: ``files``, ``bytes``
    and ``sha256`` of that list, as the trace cache is keyed (hashing the content instead reads
    all 95 MB of the cabspotting files, 0.14 s from the page cache). What a learned-model cache
    key and a run's manifest record; TraceError if there are no traces."""
    stats = [(f.path.name, f.path.stat()) for f in find_trace_files(folder)]
    text = ";".join(f"{name}:{st.st_size}:{st.st_mtime_ns}" for name, st in stats)
    return {
        "files": len(stats),
        "bytes": sum(st.st_size for _, st in stats),
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
    }


# ----------------------------------------------------------------------------- parsing one file
