"""Writing result files atomically: a crash leaves the old file or none, never half of one."""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import pandas as pd

from rhcsumo.errors import ConfigError, clip


def atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def json_safe(value: Any) -> Any:
    """NaN and infinities become null: strict JSON has no such numbers."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def write_json(path: Path, payload: dict[str, Any]) -> None:
    text = json.dumps(json_safe(payload), indent=2, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode())


def write_parquet(path: Path, frame: pd.DataFrame) -> None:
    tmp = path.with_name(path.name + ".tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def sha256_of(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, read in blocks of 1 MiB."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _nearest_existing(path: Path) -> Path:
    """The path itself or its nearest ancestor that exists (a broken link does not)."""
    while path != path.parent:
        try:
            if path.exists():
                break
        except OSError:  # e.g. a name too long to look up: it does not exist either
            pass
        path = path.parent
    return path


def output_folder(path: Path, key: str, create: bool = True) -> Path:
    """Check that ``path`` can be the folder a command writes into, and create it unless
    ``create`` is false (``validate``); a ConfigError of one line that names ``key`` and the path
    otherwise: a file in the way, a folder that cannot be created or written, a name the file
    system refuses."""
    path = Path(path)
    where = f"{key} {clip(str(path), quote=False)}"
    if "\0" in str(path):
        raise ConfigError(f"{key} {clip(str(path))}: a path cannot hold a NUL character")
    path = Path(os.path.abspath(path))
    try:
        broken = path.is_symlink() and not path.exists()
    except OSError:  # a name too long to look up: found below
        broken = False
    if broken:
        raise ConfigError(f"{where}: a broken symbolic link (to {os.readlink(path)})")
    try:
        existing = _nearest_existing(path)
        if not existing.is_dir():
            what = "is a file" if existing == path else f"is under {existing}, which is a file"
            raise ConfigError(f"{where}: {what}; give a folder")
        try:
            limit = os.pathconf(existing, "PC_NAME_MAX")
        except (OSError, ValueError):
            limit = 255
        for part in path.relative_to(existing).parts:
            if len(os.fsencode(part)) > limit:
                raise ConfigError(
                    f"{where}: the name {clip(part, 40)} is longer than the file system allows "
                    f"({limit} bytes)"
                )
        if create:
            path.mkdir(parents=True, exist_ok=True)
            existing = path
        # a file created and removed: the honest test of writing (root, read-only mounts)
        probe = existing / f".rhcsumo-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except ConfigError:
        raise
    except UnicodeEncodeError:
        raise ConfigError(f"{where}: the file system cannot store this name") from None
    except OSError as exc:
        raise ConfigError(
            f"{where}: cannot create or write the folder ({exc.strerror or exc})"
        ) from None
    return path


# The longest suffix a writer adds to a file's name while writing it (``.tmp.npz``,
# ``.partial``, ``.tmp<pid>``).
TEMPORARY_SUFFIX = 16


def cache_folder(scenario: Any, create: bool = True) -> None:
    """:func:`output_folder` for ``history.cache_dir`` when the scenario reads traces or a
    learned model (a Poisson run without an RHC never touches the cache; None: no cache)."""
    path = scenario.history.cache_dir
    if path is None:
        return
    demand = getattr(scenario, "demand", None)
    kinds = {d.kind for d in getattr(scenario, "dispatchers", [])}
    poisson = demand is not None and demand.kind == "poisson"
    if poisson and not kinds & {"rhc", "rhc-no-realtime", "rhc-oracle", "rhc-robust"}:
        return
    output_folder(path, "history.cache_dir", create=create)


def output_file(path: Path, key: str) -> Path:
    """Check that ``path`` can be a file a command writes: not a folder, with a name the file
    system takes (with a writer's temporary suffix), in a folder that exists and can be
    written; a one-line ConfigError naming ``key`` otherwise."""
    path = Path(path)
    where = f"{key} {clip(str(path), quote=False)}"
    if "\0" in str(path):
        raise ConfigError(f"{key} {clip(str(path))}: a path cannot hold a NUL character")
    folder = Path(os.path.abspath(path)).parent
    existing = _nearest_existing(folder)
    if existing != folder:
        what = "is a file" if existing.exists() and not existing.is_dir() else "does not exist"
        shown = existing if what == "is a file" else folder
        raise ConfigError(f"{where}: folder {clip(str(shown), quote=False)} {what}")
    try:
        if path.is_dir():
            raise ConfigError(f"{where}: is a folder; give a file name")
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except OSError as exc:
        raise ConfigError(f"{where}: {exc.strerror or exc}") from None
    if len(os.fsencode(path.name)) + TEMPORARY_SUFFIX > limit:
        raise ConfigError(
            f"{where}: the name is longer than the file system allows ({limit} bytes, with "
            f"{TEMPORARY_SUFFIX} for the temporary file it is written to)"
        )
    output_folder(folder, key, create=False)
    return path


# The values an array file (.npz) may hold in all: 2 GB of float64, far above a city's model.
MAX_NPZ_VALUES = 250_000_000


def npz_shapes(path: Path) -> dict[str, tuple[tuple[int, ...], str]]:
    """Each array's shape and dtype in a ``.npz`` file, read from the headers without loading
    the arrays; ValueError if the file is not a zip of ``.npy`` arrays, or if it holds more
    than :data:`MAX_NPZ_VALUES` values (a file of a few MB can unpack to many GB)."""
    import zipfile

    import numpy as np

    shapes: dict[str, tuple[tuple[int, ...], str]] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                with archive.open(info) as handle:
                    major, _ = np.lib.format.read_magic(handle)
                    read = (
                        np.lib.format.read_array_header_1_0
                        if major == 1
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read(handle)
                shapes[info.filename[: -len(".npy")]] = (tuple(shape), str(dtype))
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise ValueError(f"not a .npz file of arrays ({exc})") from None
    total = sum(math.prod(shape) for shape, _ in shapes.values())
    if total > MAX_NPZ_VALUES:
        raise ValueError(
            f"its arrays hold {total:,} values, more than the limit of {MAX_NPZ_VALUES:,}"
        )
    return shapes
