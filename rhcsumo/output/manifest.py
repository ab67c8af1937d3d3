"""What a run folder records so that the run can be repeated: versions, seed, inputs, host."""

from __future__ import annotations

import contextlib
import hashlib
import json
import platform
import subprocess
import sys
from datetime import datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from rhcsumo.config.scenario import Scenario
from rhcsumo.errors import TraceError
from rhcsumo.files import sha256_of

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
    from rhcsumo.sim.adapter import SumoAdapter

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
        "scenario_sha256": hashlib.sha256(
            json.dumps(scenario.resolved(), sort_keys=True).encode()
        ).hexdigest(),
        "inputs": input_checksums(scenario, network_file, sumo_command),
        "started_at": started_at.isoformat(timespec="seconds"),
    }


def _file_entry(path: Path) -> dict[str, Any]:
    return {"path": str(path), "sha256": sha256_of(path), "bytes": path.stat().st_size}


def input_checksums(
    scenario: Scenario, network_file: Path, sumo_command: list[str]
) -> dict[str, Any]:
    """SHA-256 of every input file a run read: the network, the learned model, the regions' zone
    file (a shapefile with its sidecar files), the route files handed to SUMO (fleet and
    background, written by the run), and a fingerprint of the traces. Files that do not exist (a
    run that failed early) are left out."""
    inputs: dict[str, Any] = {"network": _file_entry(network_file)}
    model = scenario.history.model
    if isinstance(model, Path) and model.is_file():
        inputs["model"] = _file_entry(model)
    zone_file = scenario.regions.zone_file
    if zone_file is not None and zone_file.is_file():
        # a shapefile is several files: its geometry, attributes, index and projection
        sidecars = (".shp", ".dbf", ".shx", ".prj", ".cpg")
        siblings = (
            [zone_file.with_suffix(s) for s in sidecars] if zone_file.suffix == ".shp" else []
        )
        for path in [zone_file, *(p for p in siblings if p != zone_file and p.is_file())]:
            key = "regions_zone_file" if path == zone_file else f"regions_zone_file{path.suffix}"
            inputs[key] = _file_entry(path)
    source = getattr(scenario.demand, "source", None) or scenario.history.source
    for key in ("path", "zone_file"):
        path = getattr(source, key, None)
        if path is not None and path.is_file():
            inputs[f"demand_source_{key}"] = _file_entry(path)
    from rhcsumo.demand.traces import fingerprint  # lazy: pyarrow

    traces = scenario.history.traces
    if scenario.demand.kind == "trace" and traces.is_dir():
        with contextlib.suppress(OSError, TraceError):
            inputs["traces"] = {"path": str(traces), **fingerprint(traces)}
    if "--route-files" in sumo_command:
        routes = sumo_command[sumo_command.index("--route-files") + 1]
        inputs["routes"] = [_file_entry(Path(f)) for f in routes.split(",") if Path(f).is_file()]
    return inputs
