"""Make the San Francisco demand sample of this folder from the cabspotting traces.

    python examples/sf-north-demand/make_sample.py [--traces ../shared/data/cabspotting]
        [--trips DATE OUT.csv]

- ``zones.geojson``: twelve zones over the sf-north network, the Voronoi cells of twelve
  neighbourhood centres clipped to the network's box (made here, no data in them);
- ``zone-hours.csv``: pickups and drop-offs per zone and local hour of every day of the traces
  (trips of ``rhcsumo.demand.history.trips``, gap 600 s), counts only: an aggregate, as the
  learned models in ``models/`` are;
- with ``--trips DATE OUT.csv``: that day's trace trips as trip records (not to be committed:
  the traces' terms forbid it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
import shapely

from rhcsumo.config.sections import DEFAULT_TRACES
from rhcsumo.demand import history
from rhcsumo.demand.sources.export import trip_records_of
from rhcsumo.demand.traces import BAY_AREA, load_traces
from rhcsumo.network.regions import PolygonPartition

HERE = Path(__file__).resolve().parent
BOX = (-122.4850, 37.7805, -122.3942, 37.8110)  # sf-north.osm's bounds
CENTRES = {
    "marina": (-122.4370, 37.8025),
    "cow-hollow": (-122.4330, 37.7975),
    "pacific-heights": (-122.4350, 37.7895),
    "western-addition": (-122.4330, 37.7830),
    "presidio-heights": (-122.4650, 37.7880),
    "russian-hill": (-122.4180, 37.8010),
    "nob-hill": (-122.4150, 37.7915),
    "tenderloin": (-122.4140, 37.7840),
    "north-beach": (-122.4080, 37.8030),
    "chinatown": (-122.4060, 37.7950),
    "financial-district": (-122.3990, 37.7930),
    "union-square": (-122.4060, 37.7870),
}


def zones() -> dict:
    box = shapely.box(*BOX)
    points = shapely.MultiPoint([shapely.Point(c) for c in CENTRES.values()])
    cells = shapely.get_parts(shapely.voronoi_polygons(points, extend_to=box))
    features = []
    for name, centre in CENTRES.items():
        cell = next(c for c in cells if c.contains(shapely.Point(centre)))
        ring = np.round(np.asarray(cell.intersection(box).exterior.coords), 6).tolist()
        features.append(
            {
                "type": "Feature",
                "properties": {"zone_id": name},
                "geometry": {"type": "Polygon", "coordinates": [ring]},
            }
        )
    return {"type": "FeatureCollection", "features": features}


def zone_hours(trips: pd.DataFrame, partition: PolygonPartition) -> pd.DataFrame:
    names = np.array(partition.names)
    parts = []
    for end, count in (("pickup", "pickups"), ("dropoff", "dropoffs")):
        zone = partition.region_of(trips[[f"{end}_lon", f"{end}_lat"]].to_numpy())
        local = history.local_seconds(trips[f"{end}_time"].to_numpy())
        inside = zone >= 0
        table = pd.DataFrame(
            {
                "date": [history.day_label(int(d)) for d in local[inside] // 86_400],
                "hour": (local[inside] % 86_400) // 3600,
                "zone": names[zone[inside]],
            }
        )
        parts.append(table.groupby(["date", "hour", "zone"]).size().rename(count))
    table = pd.concat(parts, axis=1).fillna(0).astype(int).reset_index()
    return table.sort_values(["date", "hour", "zone"]).reset_index(drop=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=Path, default=DEFAULT_TRACES)
    parser.add_argument("--trips", nargs=2, metavar=("DATE", "OUT"))
    args = parser.parse_args()
    (HERE / "zones.geojson").write_text(json.dumps(zones(), indent=1) + "\n")
    partition = PolygonPartition.from_file(HERE / "zones.geojson", id_field="zone_id")
    records = load_traces(args.traces, area=BAY_AREA, cache_dir=HERE.parents[1] / ".cache")
    trips = history.trips(records.records, history.DEFAULT_GAP_S)
    table = zone_hours(trips, partition)
    table.to_csv(HERE / "zone-hours.csv", index=False)
    print(f"zone-hours.csv: {len(table):,} rows, {table['pickups'].sum():,} pickups")
    if args.trips:
        date, out = args.trips
        day = history.local_day(trips["pickup_time"].to_numpy())
        chosen = trips[[history.day_label(int(d)) == date for d in day]]
        trip_records_of(chosen, history.TIME_ZONE).to_csv(out, index=False)
        print(f"{out}: {len(chosen):,} trips of {date}")


if __name__ == "__main__":
    main()
