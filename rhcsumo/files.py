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


def output_file(path: Path, key: str) -> Path:
    """Check that ``path`` can be a file a command writes: not a folder, in a folder that exists
    and can be written; a one-line ConfigError naming ``key`` otherwise."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{key} {clip(str(path), quote=False)}: is a folder; give a file name")
    folder = Path(os.path.abspath(path)).parent
    if not folder.is_dir():
        raise ConfigError(f"{key} {clip(str(path), quote=False)}: folder {folder} does not exist")
    output_folder(folder, key, create=False)
    return path
