"""The run folder's plumbing: the run's log file, SUMO's console output, and writing the
recorded tables with the metrics computed from them."""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rhcsumo.errors import RhcsumoError
from rhcsumo.files import write_parquet
from rhcsumo.output.plant import plant_summary, ride_table
from rhcsumo.output.summary import summarize
from rhcsumo.sim.files import parse_tripinfo

log = logging.getLogger("rhcsumo")


class RunLog:
    """Attach a file handler for this run's log to the package logger, and remove it after."""

    def __init__(self, path: Path) -> None:
        self.handler = logging.FileHandler(path, encoding="utf-8")
        self.handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
        )

    def __enter__(self) -> None:
        logger = logging.getLogger("rhcsumo")
        logger.addHandler(self.handler)
        logger.setLevel(logging.INFO)

    def __exit__(self, *exc: object) -> None:
        logging.getLogger("rhcsumo").removeHandler(self.handler)
        self.handler.close()


def redirect_console(path: Path) -> None:
    """Point file descriptors 1 and 2 of this process at ``path`` (SUMO prints there directly)."""
    sys.stdout.flush()
    sys.stderr.flush()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)


def write_tables(
    run_dir: Path,
    tables: dict[str, Any],
    n_taxis: int,
    teleports: int,
    refusals: Mapping[str, int],
    distances: str = "odometer",
    moving: tuple[Any, Any] = (None, None),
) -> dict[str, Any]:
    """Write every recorded table as ``NAME.parquet`` and return the metrics computed from them
    and from SUMO's tripinfo in ``run_dir``.

    ``distances: tripinfo`` (SUMO's mesoscopic model, whose ``vehicle.getDistance`` overcounts:
    1,174.8 m reported on a 724.8 m route in SUMO 1.28) takes each taxi's kilometres from
    tripinfo instead: occupied from the taxi device's ``occupiedDistance``, idle as the route
    length minus it; the split of idle into vacant and to-pickup, and the running totals of
    ``steps``, are then not measured (NaN).

    ``moving`` is SUMO's and the traces' :class:`~rhcsumo.output.plant.MovingSpeed` of the run
    (either None): with them and the requests' traced twins, the plant check
    (:func:`~rhcsumo.output.plant.plant_summary`) is added to the metrics, and its rides are
    written as ``plant_rides.parquet``."""
    try:
        tripinfo = parse_tripinfo(run_dir / "tripinfo.xml")
    except RhcsumoError as exc:
        log.warning("%s", exc)
        tripinfo = {"vehicles": {}, "rides": {}}
    if distances == "tripinfo":
        tables = {**tables, **_tripinfo_distances(tables, tripinfo)}
    rides = ride_table(tables["requests"], tripinfo["rides"])
    if not rides.empty:
        tables = {**tables, "plant_rides": rides}
    for name, frame in tables.items():
        write_parquet(run_dir / f"{name}.parquet", frame)
    return {
        **summarize(tables, tripinfo, n_taxis, teleports, refusals),
        **plant_summary(rides, *moving),
    }


def _tripinfo_distances(tables: dict[str, Any], tripinfo: dict[str, Any]) -> dict[str, Any]:
    vehicles = tripinfo["vehicles"]
    taxis = tables["taxis"].copy()
    occupied = [
        vehicles.get(t, {}).get("occupied_distance_m", float("nan")) for t in taxis["taxi_id"]
    ]
    total = [vehicles.get(t, {}).get("route_length_m", float("nan")) for t in taxis["taxi_id"]]
    taxis["occupied_km"] = [o / 1000 for o in occupied]
    taxis["idle_km"] = [(t - o) / 1000 for t, o in zip(total, occupied, strict=True)]
    taxis["vacant_km"] = float("nan")
    taxis["to_pickup_km"] = float("nan")
    steps = tables["steps"].copy()
    for column in ("idle_km_total", "occupied_km_total"):
        if column in steps:
            steps[column] = float("nan")
    return {"taxis": taxis, "steps": steps}
