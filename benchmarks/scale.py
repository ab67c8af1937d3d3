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

SUMO alone, for every run: its SUMO command (fleet, network, seed) stepped through the adapter
with the run's requests added at their times and its orders replayed at their times (each
ride's taxi from ``tripinfo.xml``, each reposition from ``repositions.parquet``): the simulation
the harness drove, without the harness (no snapshots, no dispatcher). ``loop / SUMO alone`` is
the harness's own factor; ``loop / nearest's`` also holds the extra driving a dispatcher's
orders cause. Prints Markdown; asserts nothing.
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
from rhcsumo.sim.adapter import SumoAdapter
from rhcsumo.sim.files import parse_tripinfo

run, scratch = Path(sys.argv[1]), sys.argv[2]
command = json.loads((run / "manifest.json").read_text())["sumo_command"]
outputs = {"--tripinfo-output": "tripinfo.xml", "--log": "sumo.log"}
for option, name in outputs.items():
    command[command.index(option) + 1] = f"{scratch}/{name}"
requests = pd.read_parquet(run / "requests.parquet").sort_values("time_s", kind="stable")
rides = parse_tripinfo(run / "tripinfo.xml")["rides"]
taxis = pd.read_parquet(run / "taxis.parquet")["taxi_id"].tolist()
orders = [
    (float(r.assigned_s), 0, rides[r.request_id]["vehicle"], str(int(r.reservation_id)))
    for r in requests.dropna(subset=["assigned_s"]).itertuples()
    if rides.get(r.request_id, {}).get("vehicle")
]
moves = pd.read_parquet(run / "repositions.parquet")
orders += [(float(m.ordered_s), 1, m.taxi_id, m.target_edge) for m in moves.itertuples()]
orders.sort()
columns = ["request_id", "time_s", "origin_edge", "origin_pos_m", "destination_edge"]
rows = list(requests[columns].itertuples(index=False))
end = float(command[command.index("--end") + 1])
step = float(command[command.index("--step-length") + 1])
with SumoAdapter(command, taxis) as sim:
    api = sim.api
    lengths = {}
    start = time.perf_counter()
    now, pending, k = sim.time_s, 0, 0
    while now < end - 1e-9:
        while pending < len(rows) and rows[pending][1] < now + step - 1e-6:
            rid, t, edge, pos, dest = rows[pending]
            sim.add_request(rid, edge, float(pos), dest, max(float(t), now))
            pending += 1
        sim.step()
        now = sim.time_s
        while k < len(orders) and orders[k][0] <= now + 1e-6:
            _, kind, taxi, what = orders[k]
            if kind == 0:
                sim.dispatch(taxi, what)
            else:
                if what not in lengths:
                    lengths[what] = api.lane.getLength(what + "_0")
                sim.reposition(taxi, what, lengths[what] / 2)
            k += 1
    alone = time.perf_counter() - start
print(json.dumps({"sumo_alone_s": alone, "orders": len(orders)}))
"""


def run(
    fleet: int, minutes: float, label: str, out: Path, model: str = "micro"
) -> tuple[dict, Path]:
    overrides = [
        f"simulation.model={model}",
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
        "summary": summary,
    }, folder


def models(fleets: list[int], minutes: float) -> None:
    """``nearest`` under the microscopic and the mesoscopic model, same scenario."""
    print(f"\nmicro against meso: nearest, sf-north from 17:00 for {minutes:g} minutes\n")
    keys = [
        ("requests_served", "served", "{:.0f}"),
        ("wait_mean_s", "wait mean s", "{:.1f}"),
        ("idle_km", "idle km", "{:.1f}"),
        ("occupied_km", "occupied km", "{:.1f}"),
        ("mismatch_plan_predicted", "mismatch (plan vs r^1)", "{:.3f}"),
        ("mismatch_mean_realised", "mismatch (slot mean vs realised)", "{:.3f}"),
        ("taxi_mean_speed_mps", "taxi speed m/s", "{:.2f}"),
    ]
    print("| taxis | model | loop s | " + " | ".join(k[1] for k in keys) + " |")
    print("|---|---|---|" + "---|" * len(keys))
    for fleet in fleets:
        for model in ("micro", "meso"):
            with tempfile.TemporaryDirectory() as tmp:
                measured, _ = run(fleet, minutes, "nearest", Path(tmp), model)
            values = [
                fmt.format(measured["summary"].get(key) or float("nan")) for key, _, fmt in keys
            ]
            print(
                f"| {fleet:,} | {model} | {measured['loop_s']:.1f} | " + " | ".join(values) + " |",
                flush=True,
            )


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
        nearest_loop = float("nan")
        for label in labels:
            with tempfile.TemporaryDirectory() as tmp:
                measured, folder = run(fleet, minutes, label, Path(tmp))
                alone = sumo_alone(folder)
            loop = measured["loop_s"]
            if label == "nearest":
                nearest_loop = loop
            versus = loop / nearest_loop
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
    parser.add_argument("--meso", action="store_true", help="only nearest under micro against meso")
    args = parser.parse_args()
    if args.meso:
        models(args.fleets, args.minutes)
        return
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
