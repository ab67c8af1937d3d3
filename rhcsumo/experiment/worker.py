"""The process of one dispatcher run: ``python -m rhcsumo.experiment.worker`` with a JSON spec on
stdin.

libsumo allows one simulation per process, so every run of ``run`` and ``sweep`` (local or on
a Dask worker) is a fresh Python process started by :mod:`rhcsumo.experiment.executors`. The
spec is ``{"scenario": <resolved scenario>, "label": ..., "network_file": ..., "run_dir": ...}``;
the run writes its folder (see :func:`rhcsumo.experiment.run.run_dispatcher`), ending with
``summary.json``.

Progress (simulated seconds) goes as one number per line to the file descriptor named by
``RHCSUMO_PROGRESS_FD``, since libsumo's console output owns stdout. SIGINT, SIGTERM and the
death of the parent (Linux) interrupt the run like Ctrl-C: what was recorded is written with
status ``interrupted``, and further signals are ignored until it is. The signal raises
KeyboardInterrupt where the run is, and if code there swallows it (a finalizer run by the
garbage collector prints it and goes on), the next progress report raises it again. Exit status
0 when the summary was written, 130 when interrupted.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

PROGRESS_FD = "RHCSUMO_PROGRESS_FD"
_PR_SET_PDEATHSIG = 1
_interrupted = False  # a signal arrived: the run stops at the next progress report at the latest


def _interrupt(signum: int, frame: Any) -> None:
    """The first SIGTERM or SIGINT interrupts the run; any later one is ignored, so that the
    run can write what it recorded (a dying parent can deliver its death signal twice)."""
    global _interrupted
    _interrupted = True
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _die_with_parent() -> None:
    """Ask Linux to send SIGTERM when the parent dies (a killed sweep leaves no orphans)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: orphans finish their run instead
        pass


def _progress_writer(stream: TextIO | None) -> Callable[[float], None]:
    def progress(elapsed_s: float) -> None:
        if _interrupted:  # the signal's KeyboardInterrupt was swallowed where it arrived
            raise KeyboardInterrupt
        if stream is not None:
            with contextlib.suppress(OSError):  # nobody listens any more
                stream.write(f"{elapsed_s:.0f}\n")

    return progress


def main() -> int:
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    _die_with_parent()
    spec = json.loads(sys.stdin.read())
    from rhcsumo.config.scenario import Scenario
    from rhcsumo.experiment.run import run_dispatcher

    fd = os.environ.get(PROGRESS_FD)
    progress = _progress_writer(os.fdopen(int(fd), "w", buffering=1) if fd else None)

    try:
        run_dispatcher(
            Scenario.model_validate(spec["scenario"]),
            spec["label"],
            Path(spec["network_file"]),
            Path(spec["run_dir"]),
            progress,
            capture_console=True,
        )
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
