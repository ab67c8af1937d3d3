"""Shared fixtures. Tests that need SUMO run it in a fresh spawned process (libsumo allows one
simulation per process); everything else is tested on plain arrays."""

from __future__ import annotations

import multiprocessing as mp
import signal
import subprocess
import sys
import time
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


def _default_sigint() -> None:
    # a test suite started in the background by a shell inherits SIGINT ignored, and Python
    # keeps an ignored SIGINT ignored: give the command the Ctrl-C a terminal would deliver
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_cli(*args: str) -> subprocess.Popen[str]:
    """``python -m rhcsumo ARGS`` started in the background (to be signalled or killed)."""
    return subprocess.Popen(
        [sys.executable, "-m", "rhcsumo", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def wait_for(folder: Path, pattern: str, count: int = 1, timeout_s: float = 120) -> bool:
    """Poll until ``folder`` holds ``count`` paths matching ``pattern``; False on timeout."""
    deadline = time.monotonic() + timeout_s
    while len(list(folder.glob(pattern))) < count:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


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
dispatchers: [{{kind: nearest}}]
"""

# An RHC run on the grid: every taxi starts in region 3, every request arises in region 0.
GRID_RHC = f"""
name: grid-rhc
simulation: {{end_s: 1200, seed: 3}}
network: {{path: {GRID_NET}}}
regions: {{grid: [2, 2]}}
fleet: {{size: 12, placement: per-region, per_region: [0, 0, 0, 12]}}
demand: {{rate_per_region_per_hour: [30, 0, 0, 0], destination: same-region}}
dispatch: {{period_s: 300, matching_period_s: 30}}
dispatchers: [{{kind: rhc, alpha_m: 3000, beta_per_km: 0.001}}]
"""
