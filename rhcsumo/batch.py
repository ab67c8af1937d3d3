"""Run every dispatcher of a scenario, each in its own process, and compare them.

libsumo allows one simulation per process, so each run gets a fresh process
(:mod:`rhcsumo.executors`); ``jobs`` of them run at once. All runs of a scenario see identical
demand and fleet placement (they are drawn from the scenario's seed before SUMO starts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from rhcsumo.config import Scenario, dispatcher_label
from rhcsumo.errors import RhcsumoError
from rhcsumo.executors import LocalExecutor, Task
from rhcsumo.network import generate_grid
from rhcsumo.plots import plot_comparison, plot_dispatch_figures

RUN_BAR_FORMAT = (
    "{desc} {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]"
)

# Rows of the comparison table: (summary key, label, format).
COMPARISON_ROWS: list[tuple[str, str, str]] = [
    ("status", "status", "{}"),
    ("requests_total", "requests", "{:d}"),
    ("requests_served", "served (picked up)", "{:d}"),
    ("requests_unserved", "unserved", "{:d}"),
    ("requests_abandoned", "  of which abandoned", "{:d}"),
    ("service_rate", "service rate", "{:.1%}"),
    ("wait_mean_s", "wait mean [s]", "{:.1f}"),
    ("wait_median_s", "wait median [s]", "{:.1f}"),
    ("wait_p95_s", "wait p95 [s]", "{:.1f}"),
    ("idle_km", "idle km (empty)", "{:.1f}"),
    ("vacant_km", "  vacant/reposition km", "{:.1f}"),
    ("to_pickup_km", "  to-pickup km", "{:.1f}"),
    ("idle_km_per_taxi", "idle km per taxi", "{:.2f}"),
    ("occupied_km", "occupied km", "{:.1f}"),
    ("mismatch_mean", "supply-demand mismatch", "{:.3f}"),
    ("demand_source", "demand from", "{}"),
    ("taxis", "taxis", "{:d}"),
    ("mean_speed_mps", "mean speed, all [km/h]", "kmh"),
    ("taxi_mean_speed_mps", "  taxis [km/h]", "kmh"),
    ("background_mean_speed_mps", "  background cars [km/h]", "kmh"),
    ("background_vehicles", "background cars", "{:d}"),
    ("time_loss_total_h", "time loss, all [veh h]", "{:.2f}"),
    ("background_time_loss_per_vehicle_s", "  per background car [s]", "{:.0f}"),
    ("teleports", "teleports", "{:d}"),
    ("teleports_jam", "  of which stuck in a jam (gridlock)", "{:d}"),
    ("peak_rss_mb", "peak memory [MB]", "{:.0f}"),
    ("wall_time_s", "wall time [s]", "{:.1f}"),
    ("real_time_factor", "real-time factor", "{:.0f}x"),
]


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
        return all(s.get("status") == "completed" for s in self.summaries.values())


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
    summaries = {label: summaries[label] for label in labels}
    write_comparison(folder, summaries)
    return BatchResult(folder=folder, summaries=summaries)


def write_comparison(folder: Path, summaries: dict[str, dict[str, Any]]) -> None:
    """``comparison.csv``, ``comparison.md`` and the comparison figures beside the runs."""
    labels = list(summaries)
    comparison_table(summaries).to_csv(folder / "comparison.csv")
    (folder / "comparison.md").write_text(comparison_markdown(summaries) + "\n", encoding="utf-8")
    plot_comparison(folder, labels)
    plot_dispatch_figures(folder, labels)


def _format(value: Any, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    if fmt == "kmh":
        return f"{value * 3.6:.1f}"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def comparison_table(summaries: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """Metrics (rows) by dispatcher (columns), raw values."""
    return pd.DataFrame(
        {
            label: {key: s.get(key) for key, _, _ in COMPARISON_ROWS}
            for label, s in summaries.items()
        }
    )


def comparison_markdown(summaries: dict[str, dict[str, Any]]) -> str:
    labels = list(summaries)
    lines = ["| metric | " + " | ".join(labels) + " |", "|---|" + "---:|" * len(labels)]
    for key, name, fmt in COMPARISON_ROWS:
        cells = [_format(summaries[label].get(key), fmt) for label in labels]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    reasons = [f"- {label}: {s['reason']}" for label, s in summaries.items() if s.get("reason")]
    return "\n".join(lines + (["", *reasons] if reasons else []))
