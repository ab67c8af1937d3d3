"""Shared fixtures. Tests that need SUMO run it in a fresh spawned process (libsumo allows one
simulation per process); everything else is tested on plain arrays."""

from __future__ import annotations

import multiprocessing as mp
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
GRID_NET = ROOT / "networks" / "grid" / "grid.net.xml.gz"
SMOKE = ROOT / "scenarios" / "grid-smoke.yaml"


def in_fresh_process(fn: Any, *args: Any) -> Any:
    """Call ``fn(*args)`` in a new spawned process and return its result."""
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(fn, *args).result(timeout=600)


def run_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rhcsumo", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        check=False,
    )


@pytest.fixture
def grid_net() -> Path:
    return GRID_NET


def write_scenario(folder: Path, text: str, name: str = "s.yaml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


MINIMAL = f"""
name: t
simulation: {{end_s: 600, seed: 3}}
network: {{path: {GRID_NET}}}
regions: {{grid: [2, 2]}}
fleet: {{size: 10}}
demand: {{rate_per_region_per_hour: 60}}
dispatchers: [{{kind: none}}]
"""
