"""Reading demand sources at the size of real data: a month of New York yellow-cab trip records
(about 3 million rows, TLC layout, zone ids) as Parquet and as CSV, and a year of zone-hour
counts, read and then placed on sf-north for one evening.

The files are synthetic (uniform times over January 2024, zone ids 1-265 like the TLC's, 2 % of
them 264/265, the TLC's "Unknown"), made in a temporary folder, so no data is needed.

    python benchmarks/demand_sources.py [--rows 3000000]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from rhcsumo.demand.sources.counts import read_zone_hours
from rhcsumo.demand.sources.trips import read_trip_records

ROOT = Path(__file__).resolve().parents[1]


def _trips(rows: int, rng: np.random.Generator) -> pd.DataFrame:
    start = pd.Timestamp("2024-01-01").value // 10**9
    pickup = start + rng.integers(0, 31 * 86_400, size=rows)
    zones = rng.integers(1, 264, size=rows)
    zones[rng.uniform(size=rows) < 0.02] = 264
    return pd.DataFrame(
        {
            "VendorID": 2,
            "tpep_pickup_datetime": pd.to_datetime(pickup, unit="s"),
            "tpep_dropoff_datetime": pd.to_datetime(
                pickup + rng.integers(60, 3600, rows), unit="s"
            ),
            "passenger_count": rng.integers(0, 5, size=rows).astype(float),
            "trip_distance": rng.uniform(0, 10, size=rows),
            "PULocationID": zones,
            "DOLocationID": rng.integers(1, 266, size=rows),
        }
    )


def _timed(fn, *args, **kwargs):
    started = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - started


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=3_000_000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    zones = tuple(str(z) for z in range(1, 264))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        table = _trips(args.rows, rng)
        table.to_parquet(folder / "trips.parquet")
        table.to_csv(folder / "trips.csv", index=False)
        for name in ("trips.parquet", "trips.csv"):
            path = folder / name
            records, seconds = _timed(read_trip_records, path, "America/New_York", zones=zones)
            print(
                f"trip records, {name}: {args.rows:,} rows ({path.stat().st_size / 1e6:.0f} MB) "
                f"in {seconds:.1f} s ({args.rows / seconds / 1e6:.2f} M rows/s), "
                f"{len(records.requests):,} used, not used {records.report.bad}; "
                f"peak memory so far {_peak_mb():,.0f} MB"
            )
        hours = pd.date_range("2024-01-01", periods=366 * 24, freq="h")
        grid = pd.DataFrame(
            {
                "time": np.repeat(hours.strftime("%Y-%m-%d %H:%M"), 12),
                "zone": np.tile([f"z{i}" for i in range(12)], len(hours)),
                "pickups": rng.poisson(40, size=len(hours) * 12),
            }
        )
        grid.to_csv(folder / "zone-hours.csv", index=False)
        z = tuple(f"z{i}" for i in range(12))
        records, seconds = _timed(
            read_zone_hours, folder / "zone-hours.csv", rng, z, "America/Los_Angeles"
        )
        print(
            f"zone-hours: {len(grid):,} rows, {len(records.requests):,} requests drawn in "
            f"{seconds:.1f} s; peak memory so far {_peak_mb():,.0f} MB"
        )


if __name__ == "__main__":
    main()
