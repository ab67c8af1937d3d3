"""Demand from the data people have: trip records, zone-hour tables, OD matrices and SUMO route
files, read into one schema (docs/demand-sources.md).

- ``schema.py``: the schema (:class:`~rhcsumo.demand.sources.schema.DemandRecords`) and the
  report of the rows not used, by reason with samples;
- ``tables.py``: reading CSV/Parquet, finding columns, parsing times in a time zone;
- ``trips.py``: trip records; ``counts.py``: zone-hour tables and OD matrices;
  ``sumo_routes.py``: SUMO route files with taxi persons;
- ``placement.py``: a source's requests on the road network for a run's window;
- ``learning.py``: the learning inputs of ``learn-demand`` from a source.

:func:`read_source` reads a source of a scenario (``demand.source`` or ``history.source``).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from rhcsumo.demand.sources.schema import DemandRecords

log = logging.getLogger(__name__)


def zone_partition(cfg: Any) -> Any:
    """The polygons of the source's zone file (a PolygonPartition), or None without one."""
    if cfg.zone_file is None:
        return None
    from rhcsumo.network.regions import PolygonPartition

    return PolygonPartition.from_file(cfg.zone_file, id_field=cfg.zone_id_field)


def read_source(
    cfg: Any,
    rng: np.random.Generator,
    days: tuple[int, int] | None = None,
    zones: Any = None,
) -> DemandRecords:
    """The requests of a ``DemandSourceConfig`` in the schema; counts are drawn with ``rng``;
    ``days`` (first, last local day number) limits what count tables expand; ``zones`` is the
    zone partition when the caller has it. Logs what was not used."""
    zones = zones if zones is not None else zone_partition(cfg)
    names = tuple(zones.names) if zones is not None else None
    if cfg.format == "trip-records":
        from rhcsumo.demand.sources.trips import read_trip_records

        records = read_trip_records(cfg.path, cfg.time_zone, cfg.columns, names, cfg.time_format)
    elif cfg.format in ("zone-hours", "od-matrix"):
        from rhcsumo.demand.sources.counts import read_od_matrix, read_zone_hours

        reader = read_zone_hours if cfg.format == "zone-hours" else read_od_matrix
        records = reader(
            cfg.path,
            rng,
            names,
            cfg.time_zone,
            float(cfg.slot_s),
            cfg.columns,
            cfg.time_format,
            cfg.date,
            days,
        )
    else:
        from rhcsumo.demand.sources.sumo_routes import read_sumo_routes

        records = read_sumo_routes(cfg.path, cfg.date)
    if records.report.first_day is None:  # a reader that filters no day: its rows' days
        records.report.span(records.days)
    for line in records.report.summary_lines():
        log.info("%s", line)
    return records
