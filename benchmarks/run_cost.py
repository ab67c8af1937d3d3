"""What `make run` costs, this checkout against an older commit, side by side.

    python benchmarks/run_cost.py --ref 0249530 [--repeats 1] [--scenario scenarios/sf-north.yaml]

Each side is a clean copy of the project (``git archive`` of HEAD, and of ``--ref``) in a
temporary folder beside this checkout's ``../shared``, so that each starts with a cold model
and trace cache, as a fresh clone's first ``make run`` does; both use this virtual
environment's Python (the set-up of ``make run`` is the same for both and not timed). The
sides alternate, ``--repeats`` times each, and the wall time of every ``python -m rhcsumo run``
is printed, with the ratio of the medians. Needs the traces beside the project.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _export(ref: str, target: Path) -> None:
    """A clean copy of the project at ``ref`` in ``target``."""
    target.mkdir(parents=True)
    archive = target.with_suffix(".tar")
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), ref], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(target, filter="data")
    archive.unlink()


def _time_run(project: Path, scenario: str) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "rhcsumo", "run", scenario, "--no-progress"],
        cwd=project,
        capture_output=True,
        text=True,
        check=False,
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{project}: run failed ({done.returncode}): {done.stderr[-2000:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", required=True, help="the older commit")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--scenario", default="scenarios/sf-north.yaml")
    args = parser.parse_args()
    shared = ROOT.parent / "shared"
    if not (shared / "data" / "cabspotting").is_dir():
        raise SystemExit(f"the traces are needed beside the project ({shared})")
    if args.ref == "HEAD":
        raise SystemExit("--ref must name an older commit than HEAD")
    times: dict[str, list[float]] = {"HEAD": [], args.ref: []}
    with tempfile.TemporaryDirectory(dir=ROOT.parent, prefix=".run-cost-") as tmp:
        for k in range(args.repeats):
            for ref in times:
                project = Path(tmp) / f"{k}-{ref}" / "main"
                _export(ref, project)
                (project.parent / "shared").symlink_to(shared)  # ../shared, as for a clone
                elapsed = _time_run(project, args.scenario)
                times[ref].append(elapsed)
                print(f"{ref}: {elapsed:.1f} s (cold cache, run {k + 1})", flush=True)
    new, old = (statistics.median(times[r]) for r in times)
    print(f"median: HEAD {new:.1f} s, {args.ref} {old:.1f} s; HEAD / {args.ref} = {new / old:.2f}")


if __name__ == "__main__":
    main()
