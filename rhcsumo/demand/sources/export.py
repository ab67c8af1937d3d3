"""Demand handed on in the formats the readers read: trace trips as trip records
(:func:`trip_records_of`), and a run's requests as a SUMO route file of taxi persons
(:func:`write_sumo_persons`).

Times are written as ISO date-times with the UTC offset of ``time_zone``, coordinates with every
digit of their float64 (Python's shortest round-trip form), so reading the file back gives the
trips' times and places exactly: a scenario with ``demand.kind: records`` on that file makes
the same requests as the trace scenario it came from. The route file holds each request's
edges and positions with every digit, so it, too, reads back to the same requests.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd


def trip_records_of(trips: pd.DataFrame, time_zone: str) -> pd.DataFrame:
    """The trips (of :func:`rhcsumo.demand.history.trips`) as trip records, in their order."""

    def stamp(unix: pd.Series) -> pd.Series:
        times = pd.to_datetime(unix.to_numpy(dtype=np.int64), unit="s", utc=True)
        return pd.Series(times.tz_convert(time_zone).strftime("%Y-%m-%dT%H:%M:%S%z"))

    return pd.DataFrame(
        {
            "pickup_time": stamp(trips["pickup_time"]),
            "dropoff_time": stamp(trips["dropoff_time"]),
            "pickup_lon": trips["pickup_lon"].to_numpy(dtype=float),
            "pickup_lat": trips["pickup_lat"].to_numpy(dtype=float),
            "dropoff_lon": trips["dropoff_lon"].to_numpy(dtype=float),
            "dropoff_lat": trips["dropoff_lat"].to_numpy(dtype=float),
            "taxi": trips["taxi"].astype(str).to_numpy(),
        }
    )


def write_sumo_persons(requests: pd.DataFrame, path: Path) -> None:
    """A run's requests (``requests.parquet``'s columns) as SUMO persons, each a ``<ride>`` by
    taxi from its origin edge and position to its destination edge and position, departing at
    its time (seconds since the run's local midnight), in time order."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    rows = requests.sort_values("time_s", kind="stable")
    for row in rows.itertuples(index=False):
        lines.append(
            f'    <person id={quoteattr(str(row.request_id))} depart="{row.time_s!r}" '
            f'departPos="{float(row.origin_pos_m)!r}">'
        )
        lines.append(
            f"        <ride from={quoteattr(str(row.origin_edge))} "
            f"to={quoteattr(str(row.destination_edge))} "
            f'arrivalPos="{float(row.destination_pos_m)!r}" lines="taxi"/>'
        )
        lines.append("    </person>")
    lines.append("</routes>")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
