"""The demand section: Poisson rates, the traces, the learned model, or records of a demand
source (trip records, zone-hour tables, OD matrices, SUMO route files: docs/demand-sources.md).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from rhcsumo.config.base import LocalDate, ScenarioPath, _Strict
from rhcsumo.config.limits import DAY_S

# requests per region and hour: far above a city's busiest zone (New York's busiest taxi zone
# sees about 2,000 pickups an hour)
MAX_RATE = 100_000
SOURCE_FORMATS = ("trip-records", "zone-hours", "od-matrix", "sumo-routes")


class PoissonDemandConfig(_Strict):
    """Synthetic Poisson requests: a rate per region per hour (times ``scale``) and a
    destination rule."""

    kind: Literal["poisson"] = "poisson"
    rate_per_region_per_hour: float | list[Annotated[float, Field(ge=0, le=MAX_RATE)]] = Field(...)
    destination: Literal["uniform", "same-region", "other-region"] = "uniform"
    min_trip_distance_m: float = Field(300.0, ge=0, le=100_000)
    max_wait_s: float = Field(900.0, gt=0, le=DAY_S)
    scale: float = Field(1.0, gt=0, le=100)

    @model_validator(mode="after")
    def _rate_non_negative(self) -> PoissonDemandConfig:
        rate = self.rate_per_region_per_hour
        if isinstance(rate, float) and rate < 0:
            raise ValueError(f"rate_per_region_per_hour must be >= 0 (got {rate:g})")
        if isinstance(rate, float) and rate > MAX_RATE:
            raise ValueError(
                f"rate_per_region_per_hour must be <= {MAX_RATE:,} requests per region and hour "
                f"(got {rate:g})"
            )
        return self

    def rates(self, n_regions: int) -> list[float]:
        rate = self.rate_per_region_per_hour
        return [r * self.scale for r in ([rate] * n_regions if isinstance(rate, float) else rate)]


class TraceDemandConfig(_Strict):
    """Requests replayed from the traces (``history``) on a local ``date``: every pickup in the
    network's area becomes a request at its trace time. The simulation clock is seconds since
    that day's local midnight. Without the traces, ``fallback: model`` draws requests from the
    learned model (``history.model``) instead; ``fallback: error`` stops.

    ``scale`` multiplies the demand: each trip becomes floor(scale) requests, and one more with
    probability frac(scale) (seeded), at its time and place; the forecast is multiplied alike."""

    kind: Literal["trace"]
    date: LocalDate
    fallback: Literal["model", "error"] = "model"
    max_snap_m: float = Field(150.0, gt=0, le=5000)
    max_wait_s: float = Field(900.0, gt=0, le=DAY_S)
    scale: float = Field(1.0, gt=0, le=100)


class ModelDemandConfig(_Strict):
    """Poisson requests from the learned model (``history.model``): r_hat per region and slot of
    the day type of ``date`` times ``scale``, destinations from C_hat. The clock is seconds since
    local midnight."""

    kind: Literal["model"]
    date: LocalDate
    max_wait_s: float = Field(900.0, gt=0, le=DAY_S)
    scale: float = Field(1.0, gt=0, le=100)


class DemandSourceConfig(_Strict):
    """A file of demand in one of the formats of docs/demand-sources.md: ``trip-records`` (CSV
    or Parquet, coordinates or zone ids), ``zone-hours`` (pickups, and drop-offs, per zone and
    slot), ``od-matrix`` (trips per slot, origin and destination zone) or ``sumo-routes``
    (persons with a taxi ``ride`` or ``personTrip``).

    ``time_zone`` (an IANA name) is the wall clock of the data; times without an offset are
    read as that clock. ``columns`` names the file's column of a field where the defaults do
    not find it. ``zone_file`` (with ``zone_id_field``) gives the polygons of zone ids.
    ``slot_s`` is the length of a count's slot. ``date`` is the day of a source whose times
    carry no date (hours of a typical day, a SUMO route file's seconds)."""

    format: Literal["trip-records", "zone-hours", "od-matrix", "sumo-routes"]
    path: ScenarioPath
    time_zone: str | None = Field(None, max_length=64)
    time_format: str | None = Field(None, min_length=1, max_length=100)
    columns: dict[Annotated[str, Field(max_length=64)], Annotated[str, Field(max_length=200)]] = (
        Field(default_factory=dict, max_length=20)
    )
    zone_file: ScenarioPath | None = None
    zone_id_field: str | None = Field(None, min_length=1, max_length=200)
    slot_s: int = Field(3600, ge=60, le=86_400)
    date: LocalDate | None = None

    @field_validator("time_zone")
    @classmethod
    def _zone(cls, value: str | None) -> str | None:
        from rhcsumo.demand.sources.tables import check_time_zone

        return None if value is None else check_time_zone(value)

    @model_validator(mode="after")
    def _needs(self) -> DemandSourceConfig:
        if self.format != "sumo-routes" and self.time_zone is None:
            raise ValueError(
                f"format {self.format} needs time_zone, the IANA name of the data's wall clock "
                "(e.g. America/New_York); times are read in it"
            )
        if self.format == "sumo-routes":
            if self.date is None:
                raise ValueError("format sumo-routes needs date, the day its seconds stand for")
            for key in ("zone_file", "time_format"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key} is not used by format sumo-routes")
        if self.format in ("zone-hours", "od-matrix") and self.zone_file is None:
            raise ValueError(f"format {self.format} needs zone_file, the zones' polygons")
        if self.zone_id_field is not None and self.zone_file is None:
            raise ValueError("zone_id_field needs zone_file")
        if 86_400 % self.slot_s:
            raise ValueError(f"slot_s must divide a day into whole slots (got {self.slot_s})")
        return self


class RecordsDemandConfig(_Strict):
    """Requests read from a demand ``source`` (docs/demand-sources.md) for the local ``date``
    (seconds since its midnight, on the source's wall clock): coordinates snap to the nearest
    taxi-usable edge within ``max_snap_m``; a zone, or a zone's count, becomes requests at points
    drawn on the zone's taxi-usable edges, weighted by length (seeded); a SUMO edge is used as
    it is. ``scale`` multiplies the requests like trace demand's."""

    kind: Literal["records"]
    date: LocalDate
    source: DemandSourceConfig
    max_snap_m: float = Field(150.0, gt=0, le=5000)
    max_wait_s: float = Field(900.0, gt=0, le=DAY_S)
    scale: float = Field(1.0, gt=0, le=100)


def _demand_kind(value: Any) -> str | None:
    """The demand's kind; a demand without one is Poisson (as before kinds were added)."""
    if isinstance(value, dict):
        return value.get("kind", "poisson")
    return getattr(value, "kind", None)


DemandConfig = Annotated[
    Annotated[PoissonDemandConfig, Tag("poisson")]
    | Annotated[TraceDemandConfig, Tag("trace")]
    | Annotated[ModelDemandConfig, Tag("model")]
    | Annotated[RecordsDemandConfig, Tag("records")],
    Discriminator(_demand_kind),
]
