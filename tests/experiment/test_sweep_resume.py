"""Resuming a sweep (rhcsumo.experiment.sweep.run_sweep) with a fake executor that runs nothing:
what is redone, what is moved aside (never deleted), what is reused untouched."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from rhcsumo.experiment import sweep as sweep_module
from rhcsumo.experiment.executors import Task
from rhcsumo.experiment.sweep import COMPLETE, SweepInterrupted, run_sweep
from rhcsumo.experiment.sweep_spec import Run, expand
from tests.conftest import MINIMAL

BASE = yaml.safe_load(
    MINIMAL.replace("dispatchers: [{kind: nearest}]", "dispatchers: [{kind: nearest}, {kind: rhc}]")
)
LABELS = ("nearest", "rhc")


class FakeExecutor:
    """The executor interface (``run(tasks, on_progress, on_done)``) without any simulation:
    each task's folder gets a summary.json with the given status and idle km (to tell sweeps
    apart). ``interrupt_after`` raises KeyboardInterrupt after that many tasks."""

    def __init__(
        self, status: str = "completed", idle_km: float = 1.0, interrupt_after: int | None = None
    ) -> None:
        self.status = status
        self.idle_km = idle_km
        self.interrupt_after = interrupt_after
        self.calls: list[list[str]] = []

    def run(self, tasks: Iterable[Task], on_progress, on_done) -> None:
        tasks = list(tasks)
        self.calls.append([task.key for task in tasks])
        for count, task in enumerate(tasks):
            if self.interrupt_after is not None and count == self.interrupt_after:
                raise KeyboardInterrupt
            assert not task.run_dir.exists()  # a task's folder must not exist yet
            on_progress(task.key, 150.0)
            summary: dict[str, Any] = {
                "dispatcher": task.label,
                "status": self.status,
                "idle_km": self.idle_km,
                "requests_total": 7,
            }
            if self.status != "completed":
                summary["reason"] = "made up"
            task.run_dir.mkdir(parents=True)
            (task.run_dir / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
            on_done(task, summary)


def runs(seeds: list[int]) -> list[Run]:
    return expand(BASE, {"simulation.seed": seeds})


def sweep(folder: Path, seeds: list[int], executor: FakeExecutor | None = None):
    executor = executor or FakeExecutor()
    return run_sweep(runs(seeds), folder, executor, show_progress=False), executor


def mtimes(folder: Path) -> dict[str, int]:
    """Modification time (ns) of every file under ``folder``, by relative path."""
    return {
        str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()
    }


def set_old_mtimes(folder: Path) -> None:
    """Back-date every file, so a rewrite within the same clock tick still shows."""
    for p in folder.rglob("*"):
        if p.is_file():
            os.utime(p, ns=(1_000_000_000, 1_000_000_000))


def aside(run_folder: Path, label: str) -> list[Path]:
    return sorted(run_folder.glob(f"{label}.incomplete-*"))


def test_a_fresh_sweep_runs_every_dispatcher_and_marks_each_run_complete(tmp_path: Path):
    result, executor = sweep(tmp_path, [1, 2])
    ids = [run.run_id for run in runs([1, 2])]
    assert executor.calls == [[f"{rid}/{label}" for rid in ids for label in LABELS]]
    assert (result.ran, result.reused) == (4, 0)
    for rid, seed in zip(ids, [1, 2], strict=True):
        marker = json.loads((tmp_path / rid / COMPLETE).read_text(encoding="utf-8"))
        assert marker["run_id"] == rid and marker["params"] == {"simulation.seed": seed}
        assert list(marker["summaries"]) == list(LABELS)
        params = json.loads((tmp_path / rid / "params.json").read_text(encoding="utf-8"))
        assert params == {"params": {"simulation.seed": seed}}
        assert (tmp_path / rid / "comparison.md").is_file()
    table = result.table
    assert table[["run_id", "dispatcher", "seed"]].values.tolist() == [
        [ids[0], "nearest", 1],
        [ids[0], "rhc", 1],
        [ids[1], "nearest", 2],
        [ids[1], "rhc", 2],
    ]
    assert table["folder"].tolist() == [f"{rid}/{label}" for rid in ids for label in LABELS]
    assert (tmp_path / "results.parquet").is_file() and (tmp_path / "results.csv").is_file()


def test_a_completed_sweep_is_not_redone(tmp_path: Path):
    sweep(tmp_path, [1, 2])
    set_old_mtimes(tmp_path)
    before = mtimes(tmp_path)
    result, executor = sweep(tmp_path, [1, 2], FakeExecutor(idle_km=2.0))
    assert executor.calls == [[]]
    assert (result.ran, result.reused) == (0, 4)
    after = mtimes(tmp_path)
    # every run's files are untouched; only the sweep's results table is written again
    changed = {path for path in before if after[path] != before[path]}
    assert changed == {"results.parquet", "results.csv"}
    assert result.table["idle_km"].tolist() == [1.0] * 4  # the first call's summaries


def test_a_half_written_summary_is_redone_and_the_old_folder_kept(tmp_path: Path):
    sweep(tmp_path, [1, 2])
    rid = runs([1, 2])[0].run_id
    run_folder = tmp_path / rid
    (run_folder / COMPLETE).unlink()  # the run did not finish: no marker
    half = '{"dispatcher": "nearest", "status": "compl'
    (run_folder / "nearest" / "summary.json").write_text(half, encoding="utf-8")
    (run_folder / "nearest" / "steps.parquet").write_bytes(b"partial")
    set_old_mtimes(tmp_path)
    before = mtimes(tmp_path)

    result, executor = sweep(tmp_path, [1, 2], FakeExecutor(idle_km=2.0))
    assert executor.calls == [[f"{rid}/nearest"]]
    assert (result.ran, result.reused) == (1, 3)
    # the old folder moved aside with everything in it
    [old] = aside(run_folder, "nearest")
    assert (old / "summary.json").read_text(encoding="utf-8") == half
    assert (old / "steps.parquet").read_bytes() == b"partial"
    # the new run, the marker again, and the other dispatcher not touched
    summary = json.loads((run_folder / "nearest" / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "completed" and summary["idle_km"] == 2.0
    assert json.loads((run_folder / COMPLETE).read_text(encoding="utf-8"))["summaries"]["nearest"][
        "idle_km"
    ] == pytest.approx(2.0)
    after = mtimes(tmp_path)
    assert after[f"{rid}/rhc/summary.json"] == before[f"{rid}/rhc/summary.json"]
    other = runs([1, 2])[1].run_id
    assert all(after[p] == before[p] for p in before if p.startswith(other))
    table = result.table.set_index(["run_id", "dispatcher"])
    assert table.loc[(rid, "nearest"), "idle_km"] == 2.0
    assert table.loc[(rid, "rhc"), "idle_km"] == 1.0


def test_a_folder_without_summary_is_moved_aside_and_redone(tmp_path: Path):
    sweep(tmp_path, [1])
    rid = runs([1])[0].run_id
    (tmp_path / rid / COMPLETE).unlink()
    (tmp_path / rid / "rhc" / "summary.json").unlink()  # killed before its summary
    result, executor = sweep(tmp_path, [1])
    assert executor.calls == [[f"{rid}/rhc"]]
    [old] = aside(tmp_path / rid, "rhc")
    assert list(old.iterdir()) == []
    assert result.reused == 1


def test_a_failed_run_is_redone_and_its_folder_kept(tmp_path: Path):
    result, _ = sweep(tmp_path, [1], FakeExecutor(status="failed"))
    rid = runs([1])[0].run_id
    # a run with a failed dispatcher has a comparison but no marker
    assert not (tmp_path / rid / COMPLETE).exists()
    assert (tmp_path / rid / "comparison.md").is_file()
    assert result.table["status"].tolist() == ["failed", "failed"]
    result, executor = sweep(tmp_path, [1])
    assert executor.calls == [[f"{rid}/nearest", f"{rid}/rhc"]]
    assert (result.ran, result.reused) == (2, 0)
    for label in LABELS:
        [old] = aside(tmp_path / rid, label)
        assert json.loads((old / "summary.json").read_text(encoding="utf-8"))["status"] == "failed"
    assert (tmp_path / rid / COMPLETE).is_file()
    assert result.table["status"].tolist() == ["completed", "completed"]


def test_a_changed_axis_value_is_a_new_run_and_the_old_one_is_left_alone(tmp_path: Path):
    sweep(tmp_path, [1, 2])
    old_ids = [run.run_id for run in runs([1, 2])]
    set_old_mtimes(tmp_path)
    before = mtimes(tmp_path)
    result, executor = sweep(tmp_path, [1, 3])
    new_id = runs([1, 3])[1].run_id
    assert new_id not in old_ids and runs([1, 3])[0].run_id == old_ids[0]
    assert executor.calls == [[f"{new_id}/nearest", f"{new_id}/rhc"]]
    assert (result.ran, result.reused) == (2, 2)
    after = mtimes(tmp_path)
    assert all(after[p] == before[p] for p in before if not p.startswith("results."))
    # the table is the sweep's own runs: seed 2's folder stays on disk but is not listed
    assert sorted(set(result.table["run_id"])) == sorted([old_ids[0], new_id])
    assert (tmp_path / old_ids[1] / COMPLETE).is_file()


def test_a_marker_without_the_run_folders_is_trusted(tmp_path: Path):
    """complete.json is the run's record: the sweep does not look into its folders again."""
    sweep(tmp_path, [1])
    rid = runs([1])[0].run_id
    (tmp_path / rid / "rhc" / "summary.json").unlink()
    result, executor = sweep(tmp_path, [1])
    assert executor.calls == [[]] and result.reused == 2


def test_a_corrupt_marker_counts_as_missing(tmp_path: Path):
    sweep(tmp_path, [1])
    rid = runs([1])[0].run_id
    (tmp_path / rid / COMPLETE).write_text('{"run_id": "', encoding="utf-8")
    before = mtimes(tmp_path / rid)
    result, executor = sweep(tmp_path, [1])
    # the dispatcher runs completed: found by their summaries, not redone, nothing deleted
    assert executor.calls == [[]] and result.reused == 2
    after = mtimes(tmp_path / rid)
    assert after[f"rhc{os.sep}summary.json"] == before[f"rhc{os.sep}summary.json"]


def test_two_failures_in_one_second_are_both_kept(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(sweep_module, "_stamp", lambda: "20080520T170000Z")
    rid = runs([1])[0].run_id
    for _ in range(3):  # fails, is moved aside and fails again, is moved aside again
        sweep(tmp_path, [1], FakeExecutor(status="failed"))
    assert len(aside(tmp_path / rid, "nearest")) == 2


def test_an_interrupted_sweep_keeps_what_finished_and_writes_the_table(tmp_path: Path):
    with pytest.raises(SweepInterrupted):
        sweep(tmp_path, [1, 2], FakeExecutor(interrupt_after=3))
    ids = [run.run_id for run in runs([1, 2])]
    assert (tmp_path / ids[0] / COMPLETE).is_file()
    assert not (tmp_path / ids[1] / COMPLETE).exists()
    written = pd.read_csv(tmp_path / "results.csv")
    assert written["folder"].tolist() == [f"{ids[0]}/nearest", f"{ids[0]}/rhc", f"{ids[1]}/nearest"]
    result, executor = sweep(tmp_path, [1, 2])
    assert executor.calls == [[f"{ids[1]}/rhc"]]
    assert (result.ran, result.reused) == (1, 3)
