"""City scale: the harness's cost against fleet size, with SUMO alone as the reference, and the
RHC's step time against N for both methods.

    python benchmarks/scale.py                          # 150, 1,000 and 3,000 taxis (minutes)
    python benchmarks/scale.py --fleets 500 --minutes 5
    python benchmarks/scale.py --rhc                    # also the RHC step times

Harness: ``scenarios/sf-north-short.yaml`` (sf-north, 17:00 for ``--minutes``, trace demand or
the model's without the traces) with a uniform fleet of each size, no background cars, run by
``python -m rhcsumo run`` once per dispatcher (``nearest``, ``mcf``, ``rhc`` with
``method: exact`` and with ``method: scalable``). Reported per run: the wall time of the whole
command, of the simulation loop alone (the last ``resources.parquet`` row: the loop's wall time
from its start), per simulated second, per taxi and simulated second, and the peak memory.

SUMO alone: the nearest run's SUMO command (its fleet, network and seed) stepped through libsumo
with the same requests added as persons at their times and the same dispatches replayed at their
times (the taxi of each ride from ``tripinfo.xml``): the simulation the harness drives, without
the harness. ``loop / SUMO`` is the harness's factor over it. Prints Markdown; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "sf-north-short.yaml"
DISPATCHERS = {
    "nearest": "{kind: nearest}",
    "mcf": "{kind: mcf}",
    "rhc exact": "{kind: rhc, name: rhc-exact, method: exact}",
    "rhc scalable": "{kind: rhc, name: rhc-scalable, method: scalable}",
}

SUMO_ALONE = r"""
import json, sys, time
from pathlib import Path
import pandas as pd
import libsumo
from rhcsumo.sim.files import parse_tripinfo
from rhcsumo.sim.sumo_home import ensure_sumo_home

run, scratch = sys.argv[1], sys.argv[2]
ensure_sumo_home()
command = json.load(open(f"{run}/manifest.json"))["sumo_command"]
outputs = {"--tripinfo-output": "tripinfo.xml", "--log": "sumo.log"}
for option, name in outputs.items():
    command[command.index(option) + 1] = f"{scratch}/{name}"
requests = pd.read_parquet(f"{run}/requests.parquet").sort_values("time_s", kind="stable")
rides = parse_tripinfo(Path(run) / "tripinfo.xml")["rides"]
served = requests.dropna(subset=["assigned_s"])
orders = sorted(
    (float(r.assigned_s), rides[r.request_id]["vehicle"], str(int(r.reservation_id)))
    for r in served.itertuples() if rides.get(r.request_id, {}).get("vehicle")
)
columns = ["request_id", "time_s", "origin_edge", "origin_pos_m", "destination_edge"]
rows = list(requests[columns].itertuples(index=False))
libsumo.start(command)
end = float(command[command.index("--end") + 1])
step = float(command[command.index("--step-length") + 1])
start = time.perf_counter()
now, pending, next_order = libsumo.simulation.getTime(), 0, 0
while now < end - 1e-9:
    while pending < len(rows) and rows[pending][1] < now + step - 1e-6:
        rid, t, edge, pos, dest = rows[pending]
        libsumo.person.add(rid, edge, float(pos), depart=max(float(t), now))
        libsumo.person.appendDrivingStage(rid, dest, lines="taxi")
        pending += 1
    libsumo.simulationStep()
    now = libsumo.simulation.getTime()
    while next_order < len(orders) and orders[next_order][0] <= now + 1e-6:
        _, taxi, reservation = orders[next_order]
        try:
            libsumo.vehicle.dispatchTaxi(taxi, [reservation])
        except libsumo.TraCIException:
            pass
        next_order += 1
print(json.dumps({"sumo_alone_s": time.perf_counter() - start, "orders": len(orders)}))
libsumo.close()
"""


def run(fleet: int, minutes: float, label: str, out: Path) -> tuple[dict, Path]:
    overrides = [
        f"fleet.size={fleet}",
        "fleet.placement=uniform",
        "background.scale=0",
        f"simulation.end_s={61200 + 60 * minutes:g}",
        f"dispatchers=[{DISPATCHERS[label]}]",
        f"output.folder={out}",
    ]
    command = [sys.executable, "-m", "rhcsumo", "run", str(BASE), "--no-progress"]
    for o in overrides:
        command += ["--set", o]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{label} with {fleet} taxis failed: {done.stderr[-2000:]}")
    folder = next(p for p in out.glob("sf-north-short/*/*") if (p / "summary.json").is_file())
    summary = json.loads((folder / "summary.json").read_text())
    resources = pd.read_parquet(folder / "resources.parquet")
    return {
        "command_s": wall,
        "loop_s": float(resources["wall_s"].iloc[-1]),
        "rss_mb": float(summary["peak_rss_mb"]),
        "solve_mean_s": summary.get("rhc_solve_mean_s"),
    }, folder


def sumo_alone(folder: Path) -> float:
    with tempfile.TemporaryDirectory() as scratch:
        done = subprocess.run(
            [sys.executable, "-c", SUMO_ALONE, str(folder), scratch],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
    if done.returncode != 0:
        raise SystemExit(f"SUMO alone failed: {done.stderr[-2000:]}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["sumo_alone_s"])


def harness(fleets: list[int], minutes: float, labels: list[str]) -> None:
    seconds = 60 * minutes
    print(f"sf-north from 17:00 for {minutes:g} simulated minutes, no background cars\n")
    print(
        "| taxis | dispatcher | command s | loop s | loop ms per sim s | us per taxi and sim s "
        "| peak RSS MB | SUMO alone s | loop / SUMO alone | loop / nearest's |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for fleet in fleets:
        reference: dict[str, float] = {}
        for label in labels:
            with tempfile.TemporaryDirectory() as tmp:
                measured, folder = run(fleet, minutes, label, Path(tmp))
                if label == "nearest":
                    reference = {"sumo": sumo_alone(folder), "loop": measured["loop_s"]}
            loop = measured["loop_s"]
            alone = reference.get("sumo", float("nan"))
            versus = loop / reference["loop"] if reference else float("nan")
            extra = (
                f" (solve {measured['solve_mean_s']:.2f} s)"
                if measured["solve_mean_s"] is not None
                else ""
            )
            print(
                f"| {fleet:,} | {label}{extra} | {measured['command_s']:.1f} | {loop:.1f} "
                f"| {1000 * loop / seconds:.2f} | {1e6 * loop / seconds / fleet:.2f} "
                f"| {measured['rss_mb']:.0f} | {alone:.2f} | {loop / alone:.2f} | {versus:.2f} |",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fleets", type=int, nargs="+", default=[150, 1000, 3000])
    parser.add_argument("--minutes", type=float, default=15.0)
    parser.add_argument("--dispatchers", nargs="+", default=list(DISPATCHERS), choices=DISPATCHERS)
    parser.add_argument("--rhc", action="store_true", help="also the RHC step times against N")
    args = parser.parse_args()
    harness(args.fleets, args.minutes, args.dispatchers)
    if args.rhc:
        from rhc_methods import times

        print()
        times(
            [(500, 16, 4), (2000, 16, 4), (1000, 100, 4), (3000, 100, 4), (10000, 100, 4)],
            repeats=3,
            exact_max_vars=130_000,
        )


if __name__ == "__main__":
    main()
