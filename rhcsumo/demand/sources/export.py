"""Trace trips written as trip records: the layout :mod:`rhcsumo.demand.sources.trips` reads,
so that trace demand can be handed on (or checked) as ordinary trip records.

Times are written as ISO date-times with the UTC offset of ``time_zone``, coordinates with every
digit of their float64 (Python's shortest round-trip form), so reading the file back gives the
trips' times and places exactly: a scenario with ``demand.kind: records`` on that file makes
the same requests as the trace scenario it came from.
"""

from __future__ import annotations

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
