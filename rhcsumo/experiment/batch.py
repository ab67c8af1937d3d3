"""Run every dispatcher of a scenario, each in its own process, and compare them.

libsumo allows one simulation per process, so each run gets a fresh process
(:mod:`rhcsumo.experiment.executors`); ``jobs`` of them run at once. All runs of a scenario see
identical
demand and fleet placement (they are drawn from the scenario's seed before SUMO starts).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tqdm import tqdm

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.scenario import Scenario
from rhcsumo.errors import RhcsumoError
from rhcsumo.experiment.executors import LocalExecutor, Task
from rhcsumo.experiment.trace_extras import runnable_dispatchers
from rhcsumo.network.road import generate_grid
from rhcsumo.report.comparison import write_comparison

RUN_BAR_FORMAT = (
    "{desc} {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]"
)


class BatchInterrupted(RhcsumoError):
    """Ctrl-C during a batch: each started run wrote its tables with status 'interrupted'."""

    def __init__(self, folder: Path) -> None:
        super().__init__(f"interrupted; each started run wrote what it had recorded, in {folder}")
        self.folder = folder


@dataclass(frozen=True)
class BatchResult:
    folder: Path
    summaries: dict[str, dict[str, Any]]

    @property
    def all_completed(self) -> bool:
        """Every run completed, or was skipped because it needs the traces, which are missing."""
        return all(s.get("status") in ("completed", "skipped") for s in self.summaries.values())


def new_invocation_folder(output: Path, scenario_name: str, now: datetime | None = None) -> Path:
    """``output/<scenario>/<UTC timestamp>[-k]``, created fresh; nothing existing is reused."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
    base = output / scenario_name
    base.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        candidate = base / (stamp if k == 1 else f"{stamp}-{k}")
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        return candidate
    raise FileExistsError(f"too many runs named {stamp} in {base}")


def network_file_for(scenario: Scenario, folder: Path) -> Path:
    """The scenario's network file, generating it into ``folder`` when the scenario asks for it."""
    if scenario.network.path is not None:
        return scenario.network.path
    generator = scenario.network.generator
    if generator is None:  # NetworkConfig guarantees one of the two
        raise TypeError("network has neither a path nor a generator")
    return generate_grid(generator, folder / "network.net.xml.gz")


def run_scenario(
    scenario: Scenario, jobs: int = 1, show_progress: bool = True, folder: Path | None = None
) -> BatchResult:
    """Run every listed dispatcher in its own process; write the comparison beside the runs.

    The runs go to a new timestamped folder under ``output.folder``, or to ``folder`` (which
    must not exist yet).
    """
    if folder is None:
        folder = new_invocation_folder(scenario.output.folder, scenario.name)
    else:
        folder.mkdir(parents=True, exist_ok=False)
    network_file = network_file_for(scenario, folder)
    everyone = [dispatcher_label(d) for d in scenario.dispatchers]
    scenario, skipped = runnable_dispatchers(scenario)
    labels = [dispatcher_label(d) for d in scenario.dispatchers]
    resolved = scenario.resolved()
    tasks = [Task(label, resolved, label, str(network_file), folder / label) for label in labels]
    summaries: dict[str, dict[str, Any]] = {}
    bars = {
        label: tqdm(
            total=scenario.simulation.duration_s,
            desc=f"{label:>14}",
            unit="sim s",
            position=i,
            disable=not show_progress,
            leave=True,
            bar_format=RUN_BAR_FORMAT,
        )
        for i, label in enumerate(labels)
    }

    def progress(key: str, elapsed_s: float) -> None:
        bars[key].update(elapsed_s - bars[key].n)

    def done(task: Task, summary: dict[str, Any]) -> None:
        summaries[task.label] = summary

    try:
        LocalExecutor(max(1, jobs)).run(tasks, progress, done)
    except KeyboardInterrupt:
        raise BatchInterrupted(folder) from None
    finally:
        for bar in bars.values():
            bar.close()
    for label, reason in skipped.items():
        summaries[label] = {"dispatcher": label, "status": "skipped", "reason": reason}
    summaries = {label: summaries[label] for label in everyone}
    write_comparison(folder, summaries)
    return BatchResult(folder=folder, summaries=summaries)
