"""Speed of the trace replay: seconds per simulated day, by method, on one weekday of the
traces (scenarios/paper.yaml: the whole city, 4 x 4 regions, t2 = 10 min, T = 2).

The day's inputs (shifts, requests, the traces' own record) are prepared once and timed; then
each method replays the whole day in this process, one after the other. Prints a Markdown
table; asserts nothing. Needs the traces (and learns the `auto` model once if it is not
cached).

    python benchmarks/replay_day.py [--date 2008-05-20] [--methods historical nearest rhc]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.demand import history
from rhcsumo.demand.learning import build_partition
from rhcsumo.demand.traces import load_traces
from rhcsumo.replay.batch import _forecast, load_replay
from rhcsumo.replay.day import replay_day
from rhcsumo.replay.run import historical_method, replay_method

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--date", default="2008-05-20")
    parser.add_argument(
        "--methods", nargs="+", default=["historical", "nearest", "rhc-no-realtime", "rhc"]
    )
    args = parser.parse_args()
    [(_, scenario)] = load_replay(SCENARIO, [f"replay.dates=[{args.date}]"])
    started = time.perf_counter()
    cfg = scenario.history
    traces = load_traces(cfg.traces, cache_dir=cfg.cache_dir)
    records = traces.records
    events = history.events(records)
    partition = build_partition(scenario, events[events["kind"] == "pickup"])
    load_s = time.perf_counter() - started
    started = time.perf_counter()
    day = replay_day(
        records, args.date, scenario.replay.begin_s, scenario.replay.end_s,
        lambda p: partition.region_of(p, clip=False), cfg.gap_s,
    )  # fmt: skip
    forecast, _ = _forecast(scenario, partition, args.date)
    day_s = time.perf_counter() - started
    print(f"traces loaded in {load_s:.1f} s; the day's inputs and forecast in {day_s:.1f} s")
    print(f"{args.date}: {len(day.cabs)} cabs, {len(day.requests)} requests\n")
    print("| method | wall time per simulated day [s] | RHC steps | mean solve [s] |")
    print("|---|---:|---:|---:|")
    by_label = {dispatcher_label(d): d for d in scenario.dispatchers}
    for label in args.methods:
        cfg_m = by_label[label]
        started = time.perf_counter()
        if cfg_m.kind == "historical":
            result = historical_method(scenario, records, day, partition, forecast)
        else:
            result = replay_method(scenario, cfg_m, day, partition, forecast)
        wall = time.perf_counter() - started
        s = result.summary
        steps = s.get("rhc_steps", "-")
        solve = f"{s['rhc_solve_mean_s']:.2f}" if "rhc_solve_mean_s" in s else "-"
        print(f"| {label} | {wall:.1f} | {steps} | {solve} |")


if __name__ == "__main__":
    main()
