"""The sections of a scenario file: simulation, network, regions, fleet, demand, background,
dispatch clocks, history and output.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from rhcsumo.config.base import (
    PROJECT_ROOT,
    SF_CITY_BOX,
    LocalDate,
    ScenarioPath,
    _check_lonlat_box,
    _Strict,
)
from rhcsumo.config.demand import (  # noqa: F401  (re-exported: the demand section)
    MAX_RATE,
    DemandConfig,
    DemandSourceConfig,
    ModelDemandConfig,
    PoissonDemandConfig,
    RecordsDemandConfig,
    TraceDemandConfig,
)
from rhcsumo.config.limits import DAY_S, MAX_RUNS, MAX_SIMULATED_S


class SimulationConfig(_Strict):
    """The SUMO clock and process options.

    ``sumo_options`` are further SUMO options, e.g. ``["--time-to-teleport", "300"]``; a
    relative path in them is relative to the folder the command runs in. Options rhcsumo sets
    itself (the clock, seed, network, routes, outputs, dispatch algorithm, ``--mesosim``) or that
    make SUMO do something else (``--help``, a configuration file) are refused; SUMO checks the
    others before any run. ``gui: true`` needs a display. ``model``: ``micro`` (the default) or
    ``meso`` (docs/scale.md), which cannot reposition idle taxis: ``rhc*`` and ``mcf`` refuse it.
    """

    begin_s: float = Field(0.0, ge=0, le=MAX_SIMULATED_S)
    end_s: float = Field(gt=0, le=MAX_SIMULATED_S)
    step_length_s: float = Field(1.0, gt=0, le=10)
    seed: int = Field(42, ge=0, lt=2**31)
    sumo_options: list[Annotated[str, Field(max_length=1000)]] = Field(
        default_factory=list, max_length=200
    )
    gui: bool = False
    model: Literal["micro", "meso"] = "micro"
    progress_interval_s: float = Field(60.0, gt=0, le=MAX_SIMULATED_S)

    @model_validator(mode="after")
    def _end_after_begin(self) -> SimulationConfig:
        if self.end_s <= self.begin_s:
            raise ValueError(
                f"end_s must be after begin_s (got begin_s={self.begin_s:g}, end_s={self.end_s:g})"
            )
        return self

    @property
    def duration_s(self) -> float:
        return self.end_s - self.begin_s


class GridGeneratorConfig(_Strict):
    """A rectangular grid made with SUMO's netgenerate."""

    kind: Literal["grid"] = "grid"
    junctions_x: int = Field(5, ge=2, le=100)  # 100 x 100: 40,000 edges, 45 s to read
    junctions_y: int = Field(5, ge=2, le=100)
    block_length_m: float = Field(200.0, ge=20, le=5000)
    lanes: int = Field(2, ge=1, le=6)
    speed_mps: float = Field(13.89, gt=0, le=70)


class NetworkConfig(_Strict):
    """Either an existing ``.net.xml[.gz]`` file or a generator spec (exactly one).

    The plant's corrections (docs/calibration.md) are applied to it before a run, into the
    cache, with the same edges, junctions and lights: ``speed_limits: us-ca`` gives the roads
    that OpenStreetMap has no ``maxspeed`` for California's 25 mph (motorways 65 mph) instead of
    SUMO's 50-100 km/h, and ``all_way_stops: minor`` makes the unsignalled crossings of minor
    streets all-way stops. ``tls_cycle_s`` rebuilds every traffic light's program with that
    cycle (netconvert's ``--tls.rebuild --tls.cycle.time``; the file's lights have netconvert's
    90 s). Unset (or ``none``): the file as it is."""

    path: ScenarioPath | None = None
    generator: GridGeneratorConfig | None = None
    speed_limits: Literal["none", "us-ca"] | None = Field(None, exclude_if=lambda v: v is None)
    all_way_stops: Literal["none", "minor"] | None = Field(None, exclude_if=lambda v: v is None)
    tls_cycle_s: float | None = Field(None, ge=20, le=300, exclude_if=lambda v: v is None)

    @model_validator(mode="after")
    def _exactly_one(self) -> NetworkConfig:
        if (self.path is None) == (self.generator is None):
            raise ValueError("give exactly one of 'path' (a .net.xml[.gz] file) or 'generator'")
        if self.path is not None:
            if not self.path.name.endswith((".net.xml", ".net.xml.gz")):
                raise ValueError(f"path must be a .net.xml or .net.xml.gz file (got {self.path})")
            try:
                found = self.path.is_file()
                folder = self.path.is_dir()
            except OSError as exc:  # e.g. a name too long for the file system
                raise ValueError(f"network file {self.path}: {exc.strerror}") from None
            if folder:
                raise ValueError(f"path {self.path} is a folder; give the network file")
            if not found:
                raise ValueError(f"network file not found: {self.path}")
        return self


DEFAULT_GRID = (4, 4)  # the paper's 16 regions
REGION_KINDS = ("grid", "geojson", "kmeans", "zones", "h3")
H3_RESOLUTIONS = (4, 10)  # about 1,770 km^2 to 0.015 km^2 a hexagon


def _unset(value: Any) -> bool:
    """``exclude_if`` of keys added after the first scenarios: left out of dumps while unset,
    so that the resolved scenario of an older file (and the run ids and model cache keys made
    from it) stays the same."""
    return value is None


class RegionsConfig(_Strict):
    """How the city is split into regions (give at most one of the kinds below).

    - ``grid: [rows, cols]`` (the default, [4, 4]): the paper's equal-area partition. With
      Poisson demand it covers the network's x-y bounding box; otherwise ``bbox``.
    - ``zones: FILE``: one region per polygon feature of a shapefile, GeoPackage or GeoJSON
      file, reprojected to longitude/latitude if the file has another CRS. A region is named
      by its ``zone_id_field`` attribute, else its ``name`` attribute, else its index.
    - ``geojson: FILE``: the same for a GeoJSON file (the older key; ``zones`` reads it too).
    - ``kmeans: k``: k regions around the k-means centres of the trace pickups in ``bbox``.
    - ``h3: RESOLUTION`` (4..10): the H3 hexagons of that resolution that cover ``bbox``, at
      most 2,000 of them.

    ``bbox`` ([lon_min, lat_min, lon_max, lat_max]) bounds the grid, k-means and H3 partitions
    in longitude/latitude; pickups outside it belong to no region. Its default is the network's
    area on a geo-referenced network (in a run and in learn-demand), else the San Francisco
    city box (and for ``n`` of an H3 partition before a run fills in the network's box).
    """

    grid: list[Annotated[int, Field(ge=1, le=50)]] | None = Field(None, min_length=2, max_length=2)
    bbox: list[float] | None = Field(None, min_length=4, max_length=4)
    geojson: ScenarioPath | None = None
    zones: ScenarioPath | None = Field(None, exclude_if=_unset)
    zone_id_field: str | None = Field(None, min_length=1, exclude_if=_unset)
    kmeans: int | None = Field(None, ge=2, le=500)
    h3: int | None = Field(None, ge=H3_RESOLUTIONS[0], le=H3_RESOLUTIONS[1], exclude_if=_unset)
    _polygon_count: int = PrivateAttr(0)

    @field_validator("bbox")
    @classmethod
    def _lonlat_box(cls, value: list[float] | None) -> list[float] | None:
        if value is not None:
            _check_lonlat_box(value, "bbox")
        return value

    @field_validator("h3")
    @classmethod
    def _few_hexagons(cls, value: int | None, info: ValidationInfo) -> int | None:
        from rhcsumo.errors import RegionsError

        if value is not None:
            try:
                _h3_count(info.data.get("bbox"), value)
            except RegionsError as exc:
                raise ValueError(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _one_kind(self) -> RegionsConfig:
        given = [k for k in REGION_KINDS if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give only one of {', '.join(REGION_KINDS)} (got {', '.join(given)})")
        if self.zone_id_field is not None and self.kind not in ("zones", "geojson"):
            raise ValueError(
                "zone_id_field names the attribute that names each zone of a zone file; "
                "give it with zones (or geojson), or leave it out"
            )
        if self.kind in ("zones", "geojson"):
            self._polygon_count = _zone_partition(self.kind, self.zone_file, self.zone_id_field).n
        return self

    @property
    def kind(self) -> str:
        for kind in ("geojson", "zones", "kmeans", "h3"):
            if getattr(self, kind) is not None:
                return kind
        return "grid"

    @property
    def zone_file(self) -> Path | None:
        """The file of a zones or geojson partition, else None."""
        return self.zones if self.zones is not None else self.geojson

    @property
    def rows(self) -> int:
        return (self.grid or DEFAULT_GRID)[0]

    @property
    def cols(self) -> int:
        return (self.grid or DEFAULT_GRID)[1]

    @property
    def n(self) -> int:
        if self.kind in ("geojson", "zones"):
            return self._polygon_count
        if self.kind == "kmeans":
            return self.kmeans
        if self.kind == "h3":
            return _h3_count(self.bbox, self.h3)
        return self.rows * self.cols


def _zone_partition(key: str, path: Path, id_field: str | None) -> Any:
    """The zone file's partition (a ValueError naming the key if the file is bad)."""
    from rhcsumo.errors import RegionsError
    from rhcsumo.network.regions import PolygonPartition

    try:
        return PolygonPartition.from_file(path, id_field=id_field)
    except RegionsError as exc:
        raise ValueError(f"{key}: {exc}") from None


def _h3_count(bbox: list[float] | None, resolution: int) -> int:
    """How many H3 cells of the resolution cover bbox (the SF city box without one); a
    RegionsError past the limit of regions."""
    from rhcsumo.network.regions.hexagons import covering_cells

    return len(covering_cells(tuple(bbox) if bbox is not None else SF_CITY_BOX, resolution))


class FleetConfig(_Strict):
    """The taxis: how many, where they start, and their SUMO taxi-device timings.

    ``placement: trace`` (with trace demand) takes the fleet from the traces at the window's
    start; ``size`` is then the size of the uniform fleet used if the traces are missing.
    """

    size: int = Field(ge=1, le=100_000)
    placement: Literal["uniform", "per-region", "trace"] = "uniform"
    per_region: list[Annotated[int, Field(ge=0, le=100_000)]] | None = None
    person_capacity: int = Field(4, ge=1, le=20)
    pickup_duration_s: float = Field(10.0, ge=0, le=3600)
    dropoff_duration_s: float = Field(30.0, ge=0, le=3600)

    @model_validator(mode="after")
    def _per_region_consistent(self) -> FleetConfig:
        if self.placement == "per-region":
            if self.per_region is None:
                raise ValueError("placement 'per-region' needs a 'per_region' list of counts")
            if sum(self.per_region) != self.size:
                raise ValueError(
                    f"per_region counts add up to {sum(self.per_region)}, not size={self.size}"
                )
        elif self.per_region is not None:
            raise ValueError("'per_region' is only used with placement: per-region")
        return self


class BackgroundConfig(_Strict):
    """Ordinary cars for congestion (SUMO's randomTrips): ``vehicles_per_hour`` at a profile
    weight of 1, times the hourly ``profile`` (24 weights from local midnight; default a generic
    weekday shape) and ``scale``. Scale 0 (the default) disables it. ``routes: traced`` starts
    and ends them where the traced cabs drove (docs/calibration.md) instead of uniformly."""

    scale: float = Field(0.0, ge=0, le=100)
    vehicles_per_hour: float = Field(2000.0, ge=0, le=1_000_000)
    profile: list[Annotated[float, Field(ge=0, le=100)]] | None = Field(
        None, min_length=24, max_length=24
    )
    min_distance_m: float = Field(300.0, ge=0, le=100_000)
    # where the cars start and end: uniform over the edges (randomTrips' default, when unset),
    # or ``traced``: weighted by where the traced cabs were in the window's hours on other
    # weekdays (rhcsumo.demand.background_weights); needs trace demand
    routes: Literal["uniform", "traced"] | None = Field(None, exclude_if=_unset)


class VehicleTypeConfig(_Strict):
    """SUMO vType attributes of one kind of vehicle; a key left out keeps SUMO's default
    (speedFactor 1 with speedDev 0.1 for cars, sigma 0.5, tau 1 s, accel 2.6, decel 4.5 m/s2).

    ``speed_factor`` is the mean of the vehicles' factors on the lanes' speed limits,
    ``speed_dev`` their spread (SUMO's ``speedFactor`` and ``speedDev``)."""

    speed_factor: float | None = Field(None, gt=0, le=3)
    speed_dev: float | None = Field(None, ge=0, le=1)
    sigma: float | None = Field(None, ge=0, le=1)
    tau: float | None = Field(None, gt=0, le=10)
    accel: float | None = Field(None, gt=0, le=20)
    decel: float | None = Field(None, gt=0, le=20)

    # scenario key -> SUMO vType attribute
    SUMO_ATTRIBUTES: ClassVar[dict[str, str]] = {
        "speed_factor": "speedFactor",
        "speed_dev": "speedDev",
        "sigma": "sigma",
        "tau": "tau",
        "accel": "accel",
        "decel": "decel",
    }

    def sumo_attributes(self) -> dict[str, str]:
        """The attributes to write into the vType, as SUMO spells them (only those set)."""
        return {
            sumo: f"{getattr(self, key):g}"
            for key, sumo in self.SUMO_ATTRIBUTES.items()
            if getattr(self, key) is not None
        }


class VehicleTypesConfig(_Strict):
    """The plant's drivers: the taxis' and the background cars' vType attributes
    (docs/calibration.md); by default SUMO's own."""

    taxi: VehicleTypeConfig = Field(default_factory=VehicleTypeConfig)
    background: VehicleTypeConfig = Field(default_factory=VehicleTypeConfig)


class DispatchConfig(_Strict):
    """The two controller clocks shared by every dispatcher of a scenario.

    ``period_s`` is the paper's t2, the dispatch slot over which the supply-demand mismatch is
    measured; ``matching_period_s`` is how often open requests are matched to taxis.
    """

    period_s: float = Field(600.0, gt=0, le=DAY_S)
    matching_period_s: float = Field(30.0, gt=0, le=DAY_S)
    # The paper's assumption: a repositioned taxi follows its order. It is not matched to a
    # request until it reaches its station, unless this is true (interceptions are counted
    # either way: ``repositions.parquet``).
    intercept_repositioning: bool = False


class OutputConfig(_Strict):
    folder: ScenarioPath = Field(default_factory=lambda: Path("results").resolve())


class ReplicationsConfig(_Strict):
    """Replications of the comparison: every dispatcher on each of ``dates`` (days to replay;
    default: just ``demand.date``) with ``seeds`` seeds each (``simulation.seed``, seed + 1,
    ..., seed + seeds - 1). ``baseline`` names the dispatcher that the others' paired
    differences are taken against; default ``nearest`` if there is one, else the first
    dispatcher that is not ``historical``. One date and one seed is a single run."""

    dates: list[LocalDate] | None = Field(None, min_length=1, max_length=MAX_RUNS)
    seeds: int = Field(1, ge=1, le=1000)
    baseline: str | None = Field(None, min_length=1)

    @field_validator("dates")
    @classmethod
    def _unique_dates(cls, value: list[str] | None) -> list[str] | None:
        repeated = sorted({d for d in value or [] if value.count(d) > 1})
        if repeated:
            raise ValueError(f"lists {', '.join(repeated)} more than once; each date is a day")
        return value

    @property
    def count(self) -> int:
        """Replications per dispatcher: dates times seeds (one date when none are listed)."""
        return len(self.dates or [None]) * self.seeds


# The shared cabspotting copy beside the project (the data README's layout).
# (normalised, not resolved: a shared/ that is a symbolic link keeps its name beside the project)
DEFAULT_TRACES = Path(os.path.normpath(PROJECT_ROOT / ".." / "shared" / "data" / "cabspotting"))


def _bay_area() -> tuple[float, ...]:
    from rhcsumo.demand.traces import BAY_AREA  # the valid area for GPS records (lazy: pyarrow)

    return BAY_AREA


MODEL_KINDS = ("auto", "leave-day-out")  # history.model values that learn (and cache) a model


class HistoryConfig(_Strict):
    """Historical taxi traces and the demand model learned from them (``learn-demand``).

    ``slot_s`` is the paper's t1 (requests and drop-offs per slot); ``mobility_slot_s`` is t2
    (the mobility matrix per slot), by default ``dispatch.period_s``. For a scenario with a
    geo-referenced network and trace demand, the model counts only the requests a run of it
    replays (docs/history-model.md). ``exclude_dates`` are days left out of learning.

    ``model`` is the model a run reads: a file written by ``learn-demand`` (default
    ``<output.folder>/<name>-history/demand-model.npz``); ``auto``: learned from ``traces`` for
    the run's own regions and t2 and cached in ``cache_dir`` (what a sweep over regions or
    ``dispatch.period_s`` needs); or ``leave-day-out``: the same, learned without the run's own
    ``demand.date`` (a run refuses a model whose days include it). Without the traces, ``auto``
    and ``leave-day-out`` use ``fallback_model`` (a committed file), else they are an error.
    ``learn-demand`` writes ``model`` when it is a file, else ``fallback_model`` when given.

    ``source`` learns from a demand source (trip records, a zone-hour table, an OD matrix or a
    SUMO route file: docs/demand-sources.md) instead of the traces.
    """

    traces: ScenarioPath = Field(default_factory=lambda: DEFAULT_TRACES)
    source: DemandSourceConfig | None = Field(None, exclude_if=_unset)
    taxis: list[str] | None = Field(None, min_length=1, max_length=100_000)
    cache_dir: ScenarioPath | None = Field(default_factory=lambda: PROJECT_ROOT / ".cache")
    area: list[float] = Field(default_factory=lambda: list(_bay_area()), min_length=4, max_length=4)
    gap_s: float = Field(600.0, ge=30, le=DAY_S)  # the traces record about once a minute
    slot_s: int = Field(3600, ge=60, le=86_400)
    mobility_slot_s: int | None = Field(None, ge=60, le=86_400)
    bootstrap: int = Field(1000, ge=1, le=100_000)
    seed: int = Field(0, ge=0, lt=2**31)
    min_day_share: float = Field(0.75, ge=0, le=1)
    cross_validate: bool = True
    exclude_dates: list[LocalDate] | None = Field(
        None, min_length=1, max_length=10_000, exclude_if=_unset
    )
    model: Literal["auto", "leave-day-out"] | ScenarioPath | None = None
    fallback_model: ScenarioPath | None = Field(None, exclude_if=_unset)

    @model_validator(mode="after")
    def _slots(self) -> HistoryConfig:
        _check_lonlat_box(self.area, "area")
        if 86_400 % self.slot_s:
            raise ValueError(f"slot_s must divide a day into whole slots (got {self.slot_s})")
        for key in ("model", "fallback_model"):
            value = getattr(self, key)
            if isinstance(value, Path) and value.suffix != ".npz":
                choices = "auto, leave-day-out or " if key == "model" else ""
                raise ValueError(
                    f"{key} must be {choices}a model file ending in .npz (got {value.name!r})"
                )
        dates = self.exclude_dates or []
        repeated = sorted({d for d in dates if dates.count(d) > 1})
        if repeated:
            raise ValueError(f"exclude_dates lists {', '.join(repeated)} more than once")
        return self
