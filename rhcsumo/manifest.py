"""What a run folder records so that the run can be repeated: versions, seed, inputs, host."""

from __future__ import annotations

import hashlib
import platform
import subprocess
import sys
from datetime import datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from rhcsumo.config import Scenario

PACKAGES = (
    "rhcsumo",
    "eclipse-sumo",
    "libsumo",
    "sumolib",
    "cvxpy",
    "clarabel",
    "numpy",
    "pandas",
    "pyarrow",
    "matplotlib",
    "pydantic",
    "pyyaml",
    "tqdm",
)


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def git_state(folder: Path) -> dict[str, Any]:
    """The commit of the source tree the package runs from, and whether it had local changes."""

    def git(*args: str) -> str:
        done = subprocess.run(
            ["git", "-C", str(folder), *args],
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        )
        return done.stdout.strip() if done.returncode == 0 else ""

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no")) if commit else None
    except (OSError, subprocess.TimeoutExpired):
        commit, dirty = "", None
    return {"commit": commit or "unknown", "dirty": dirty}


def build_manifest(
    scenario: Scenario, network_file: Path, sumo_command: list[str], started_at: datetime
) -> dict[str, Any]:
    from rhcsumo.sim import SumoAdapter

    try:
        sumo_version = SumoAdapter.version()
    except Exception as exc:  # the manifest must be written even when SUMO is broken
        sumo_version = f"unknown ({exc})"
    return {
        "scenario": scenario.name,
        "seed": scenario.simulation.seed,
        "sumo_version": sumo_version,
        "sumo_command": sumo_command,
        "python": sys.version.split()[0],
        "packages": package_versions(),
        "git": git_state(Path(__file__).resolve().parent),
        "host": platform.node(),
        "platform": platform.platform(),
        "inputs": {"network": {"path": str(network_file), "sha256": sha256_of(network_file)}},
        "started_at": started_at.isoformat(timespec="seconds"),
    }
