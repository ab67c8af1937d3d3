"""Executors: dispatcher runs, each in a fresh process, on this machine or on a Dask cluster.

A :class:`Task` is one dispatcher of one scenario. :class:`LocalExecutor` runs ``jobs`` of them
at once, each as ``python -m rhcsumo.experiment.worker`` (libsumo allows one simulation per
process).
:class:`DaskExecutor` sends them to a ``dask.distributed`` scheduler; a worker runs the same
process in a temporary folder and returns the run's files, which are written here. Both call
``on_progress(key, simulated_s)`` and ``on_done(task, summary)`` in the calling thread, so the
caller may write files and update progress bars without locks.

Interruption: Ctrl-C in the caller is forwarded once to every run in flight (each writes what it
recorded with status ``interrupted``), the runs not started are dropped, and KeyboardInterrupt
propagates. A killed caller takes its runs with it (see :mod:`rhcsumo.experiment.worker`).
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rhcsumo.errors import ConfigError
from rhcsumo.experiment.worker import PROGRESS_FD
from rhcsumo.files import write_json

ProgressFn = Callable[[str, float], None]
DoneFn = Callable[["Task", dict[str, Any]], None]

SUMMARY = "summary.json"
_EXCEPTION_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception)\b")


@dataclass(frozen=True)
class Task:
    """One dispatcher run: ``key`` names it in progress ("<run id>/<label>"), ``scenario`` is the
    resolved scenario, ``network_file`` None means the scenario's generated grid (made where the
    run executes), and ``run_dir`` is where the finished run's folder goes (must not exist)."""

    key: str
    scenario: dict[str, Any]
    label: str
    network_file: str | None
    run_dir: Path


def failed_summary(label: str, reason: str, **extra: Any) -> dict[str, Any]:
    return {"dispatcher": label, "status": "failed", "reason": reason, **extra}


def _exit_reason(code: int, last_words: str) -> tuple[str, dict[str, Any]]:
    """Why a run process ended without its summary, and the summary's fields that say so: a
    signal by name (``signal``), and ``failed_in: process``."""
    extra: dict[str, Any] = {"failed_in": "process", "exit_status": code}
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        extra["signal"] = name
        reason = f"run process killed by {name}"
    else:
        reason = f"run process exited with status {code}"
    return reason + (f": {last_words}" if last_words else ""), extra


def run_process(
    scenario: dict[str, Any],
    label: str,
    network_file: Path,
    run_dir: Path,
    on_progress: Callable[[float], None],
    started: Callable[[subprocess.Popen[bytes]], None] = lambda proc: None,
) -> dict[str, Any]:
    """Run one dispatcher in a fresh ``rhcsumo.experiment.worker`` process; return its summary.

    A process that ends without writing ``summary.json`` (it crashed, or was killed) gets a
    ``failed`` summary written into ``run_dir`` with the end of its output as the reason, so that
    no run folder is left that looks like anything but a failure.
    """
    spec = {
        "scenario": scenario,
        "label": label,
        "network_file": str(network_file),
        "run_dir": str(run_dir),
    }
    read_fd, write_fd = os.pipe()
    with tempfile.TemporaryFile() as output:
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "rhcsumo.experiment.worker"],
                stdin=subprocess.PIPE,
                stdout=output,
                stderr=subprocess.STDOUT,
                pass_fds=(write_fd,),
                env={**os.environ, PROGRESS_FD: str(write_fd)},
                start_new_session=True,  # Ctrl-C reaches it only through the executor, once
            )
        except BaseException:
            os.close(read_fd)
            raise
        finally:
            os.close(write_fd)
        started(proc)
        assert proc.stdin is not None
        proc.stdin.write(json.dumps(spec, default=str).encode())
        proc.stdin.close()
        with os.fdopen(read_fd, "r") as progress:
            for line in progress:
                with contextlib.suppress(ValueError):
                    on_progress(float(line))
        code = proc.wait()
        summary_file = run_dir / SUMMARY
        with contextlib.suppress(OSError, ValueError):
            if summary_file.is_file():
                return json.loads(summary_file.read_text(encoding="utf-8"))
        output.seek(0)
        last_words = _last_words(output.read().decode(errors="replace"))
    reason, extra = _exit_reason(code, last_words)
    if not run_dir.is_dir():
        reason += " (its run folder disappeared during the run)"
    summary = failed_summary(label, reason, **extra)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        write_json(summary_file, summary)
    except OSError as exc:  # the folder became unwritable: this run fails, the others go on
        summary["reason"] += f"; its summary could not be written ({exc.strerror or exc})"
    return summary


def _last_words(output: str) -> str:
    """The line of a dead process's output that says why: its last exception line, else its
    last three lines."""
    lines = [line.strip() for line in output.strip().splitlines() if line.strip()]
    errors = [line for line in lines if _EXCEPTION_LINE.match(line)]
    return errors[-1] if errors else " / ".join(lines[-3:])


# Set by the command's SIGINT/SIGTERM handler (rhcsumo.cli): the executors' polling loops raise
# KeyboardInterrupt again if the one the signal raised was swallowed where it arrived.
SIGNALLED = threading.Event()


def _raise_if_signalled() -> None:
    if SIGNALLED.is_set():
        raise KeyboardInterrupt


def _terminate(signum: int, frame: object) -> None:
    SIGNALLED.set()
    raise KeyboardInterrupt


def interrupt_handlers() -> Callable[[], None]:
    """Make SIGTERM, and SIGINT unless it is ignored (``nohup``, ``&``), raise KeyboardInterrupt
    and set :data:`SIGNALLED`, for one command; return the function that restores the handlers
    it replaced. A flag of an earlier command in this process is cleared."""
    SIGNALLED.clear()
    previous_term = signal.signal(signal.SIGTERM, _terminate)
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, _terminate)

    def restore() -> None:
        signal.signal(signal.SIGTERM, previous_term)
        signal.signal(signal.SIGINT, previous_int)

    return restore


class LocalExecutor:
    """``jobs`` dispatcher runs at once on this machine, one fresh process each."""

    def __init__(self, jobs: int = 1) -> None:
        if jobs < 1:
            raise ConfigError(f"--jobs must be >= 1 (got {jobs})")
        self.jobs = jobs

    def run(self, tasks: Iterable[Task], on_progress: ProgressFn, on_done: DoneFn) -> None:
        tasks = list(tasks)
        updates: queue.Queue[tuple[str, float]] = queue.Queue()
        stop = threading.Event()
        live: dict[str, subprocess.Popen[bytes]] = {}
        lock = threading.Lock()

        def one(task: Task) -> dict[str, Any] | None:
            if stop.is_set():
                return None
            network = task.network_file

            def started(proc: subprocess.Popen[bytes]) -> None:
                with lock:
                    live[task.key] = proc
                if stop.is_set():  # interrupted while it was starting
                    _interrupt(proc)

            try:
                if network is None:
                    network = str(_generated_network(task.scenario, task.run_dir.parent))
                return run_process(
                    task.scenario,
                    task.label,
                    Path(network),
                    task.run_dir,
                    lambda elapsed: updates.put((task.key, elapsed)),
                    started,
                )
            except Exception as exc:  # e.g. a run folder that cannot be written: this run only
                return failed_summary(
                    task.label, f"{type(exc).__name__}: {exc}", failed_in="process"
                )
            finally:
                with lock:
                    live.pop(task.key, None)

        with ThreadPoolExecutor(max_workers=self.jobs, thread_name_prefix="run") as pool:
            futures: dict[Future[dict[str, Any] | None], Task] = {
                pool.submit(one, task): task for task in tasks
            }
            pending = set(futures)
            try:
                while pending:
                    done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                    _raise_if_signalled()
                    _drain(updates, on_progress)
                    for future in done:
                        summary = future.result()
                        if summary is not None:
                            on_done(futures[future], summary)
            except KeyboardInterrupt:
                stop.set()
                for future in pending:
                    future.cancel()
                with lock:
                    for proc in live.values():
                        _interrupt(proc)
                wait(pending)  # the runs in flight write what they recorded
                for future in pending:
                    if not future.cancelled() and future.exception() is None:
                        summary = future.result()
                        if summary is not None:
                            on_done(futures[future], summary)
                raise


def _interrupt(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):
        proc.send_signal(signal.SIGINT)


def _drain(updates: queue.Queue[tuple[str, float]], on_progress: ProgressFn) -> None:
    latest: dict[str, float] = {}
    while True:
        try:
            key, elapsed = updates.get_nowait()
        except queue.Empty:
            break
        latest[key] = elapsed
    for key, elapsed in latest.items():
        on_progress(key, elapsed)


def _generated_network(scenario: dict[str, Any], folder: Path) -> Path:
    """The scenario's generated grid network in ``folder`` (made once; same file every time)."""
    from rhcsumo.config.scenario import Scenario
    from rhcsumo.network.road import generate_grid

    generator = Scenario.model_validate(scenario).network.generator
    if generator is None:
        raise ConfigError("the scenario has neither network.path nor network.generator")
    target = folder / "network.net.xml.gz"
    if not target.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        partial = folder / f".network-{uuid.uuid4().hex}.net.xml.gz"
        generate_grid(generator, partial)
        partial.replace(target)
    return target


# ----------------------------------------------------------------------------- Dask

PROGRESS_TOPIC = "rhcsumo-progress"
_PROGRESS_INTERVAL_S = 2.0


def remote_run(spec: dict[str, Any], topic: str) -> dict[str, Any]:
    """The Dask task: one dispatcher run in a fresh process in a temporary folder on the worker.

    Returns ``{"summary": ..., "files": {relative path: bytes}}``: the whole run folder travels
    back, so workers need no shared file system (only the scenario's input files, at the same
    paths as on the machine that submits the sweep).
    """
    from distributed import get_worker

    worker = get_worker()
    last = [0.0]

    def progress(elapsed: float) -> None:
        now = time.monotonic()
        if now - last[0] >= _PROGRESS_INTERVAL_S:
            last[0] = now
            worker.log_event(topic, {"key": spec["key"], "elapsed": elapsed})

    with tempfile.TemporaryDirectory(prefix="rhcsumo-") as tmp:
        folder = Path(tmp)
        network = spec["network_file"]
        if network is None:
            network = str(_generated_network(spec["scenario"], folder))
        run_dir = folder / spec["label"]
        summary = run_process(spec["scenario"], spec["label"], Path(network), run_dir, progress)
        files = {
            str(path.relative_to(run_dir)): path.read_bytes()
            for path in sorted(run_dir.rglob("*"))
            if path.is_file()
        }
    return {"summary": summary, "files": files}


def unpack_run(files: dict[str, bytes], run_dir: Path) -> None:
    """Write a returned run folder: into a hidden temporary folder beside it, then one rename."""
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f".{run_dir.name}.", dir=run_dir.parent))
    try:
        for relative, data in files.items():
            target = partial / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        partial.rename(run_dir)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise


class DaskExecutor:
    """Dispatcher runs on a ``dask.distributed`` cluster (``--executor dask --scheduler ADDR``).

    Each worker thread runs one dispatcher process at a time, so start workers with
    ``--nthreads`` equal to the cores to use on that machine (see the README).
    """

    def __init__(self, scheduler: str, connect_timeout_s: float = 30.0) -> None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ConfigError(
                "--executor dask needs dask.distributed: pip install 'rhcsumo[dask]'"
            ) from None
        self.scheduler = scheduler
        self.connect_timeout_s = connect_timeout_s

    def run(self, tasks: Iterable[Task], on_progress: ProgressFn, on_done: DoneFn) -> None:
        from distributed import Client
        from distributed import wait as dask_wait

        tasks = list(tasks)
        try:
            client = Client(self.scheduler, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {self.scheduler}: {exc}"
            ) from None
        updates: queue.Queue[tuple[str, float]] = queue.Queue()
        topic = f"{PROGRESS_TOPIC}-{uuid.uuid4().hex[:8]}"
        with client:
            client.subscribe_topic(
                topic, lambda event: updates.put((event[1]["key"], event[1]["elapsed"]))
            )
            futures = {
                client.submit(
                    remote_run,
                    {
                        "key": task.key,
                        "scenario": task.scenario,
                        "label": task.label,
                        "network_file": task.network_file,
                    },
                    topic,
                    key=f"rhcsumo-{task.key}-{uuid.uuid4().hex[:8]}",
                    pure=False,
                ): task
                for task in tasks
            }
            pending = set(futures)
            try:
                while pending:
                    try:
                        done, pending = dask_wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    except TimeoutError:
                        done = set()
                    _raise_if_signalled()
                    _drain(updates, on_progress)
                    for future in done:
                        task = futures[future]
                        try:
                            payload = future.result()
                        except Exception as exc:  # the task itself failed on the worker
                            summary = failed_summary(task.label, f"Dask task failed: {exc!r}")
                            unpack_run({SUMMARY: json.dumps(summary).encode()}, task.run_dir)
                        else:
                            summary = payload["summary"]
                            unpack_run(payload["files"], task.run_dir)
                        on_done(task, summary)
            except KeyboardInterrupt:
                client.cancel(list(pending))
                raise
