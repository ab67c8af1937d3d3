"""The scenario: one typed, validated, frozen model loaded from YAML.

Every user mistake becomes a one-line :class:`~rhcsumo.errors.ConfigError` that names the file,
the key path and what was expected, for example::

    scenarios/x.yaml: simulation.end_s: must be greater than 0 (got -5)

Paths inside a scenario are relative to the scenario file. Command-line overrides
(``--set dispatch.period_s=300``) are applied to the raw mapping and validated the same way.
"""

from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Tag,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from rhcsumo.errors import ConfigError


def _resolve_path(value: Any, info: ValidationInfo) -> Any:
    """Turn a string into a Path relative to the scenario file's folder (from the context)."""
    if isinstance(value, str):
        try:
            value = Path(value).expanduser()
        except RuntimeError:  # ~name of a user that does not exist
            raise ValueError(f"cannot expand the home folder in {value!r}") from None
    if isinstance(value, Path) and not value.is_absolute():
        base = (info.context or {}).get("base_dir")
        if base is not None:
            value = (Path(base) / value).resolve()
    return value


ScenarioPath = Annotated[Path, BeforeValidator(_resolve_path)]


class _Strict(BaseModel):
    # allow_inf_nan: a .inf end time or a .nan rate is a mistake, not a value
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class SimulationConfig(_Strict):
    """The SUMO clock and process options."""

    begin_s: float = Field(0.0, ge=0)
    end_s: float = Field(gt=0)
    step_length_s: float = Field(1.0, gt=0, le=10)
    seed: int = Field(42, ge=0, lt=2**31)
    sumo_options: list[str] = Field(default_factory=list)
    gui: bool = False
    progress_interval_s: float = Field(60.0, gt=0)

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
    junctions_x: int = Field(5, ge=2, le=200)
    junctions_y: int = Field(5, ge=2, le=200)
    block_length_m: float = Field(200.0, ge=20, le=5000)
    lanes: int = Field(2, ge=1, le=6)
    speed_mps: float = Field(13.89, gt=0, le=70)


class NetworkConfig(_Strict):
    """Either an existing ``.net.xml[.gz]`` file or a generator spec (exactly one)."""

    path: ScenarioPath | None = None
    generator: GridGeneratorConfig | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> NetworkConfig:
        if (self.path is None) == (self.generator is None):
            raise ValueError("give exactly one of 'path' (a .net.xml[.gz] file) or 'generator'")
        if self.path is not None:
            if not self.path.name.endswith((".net.xml", ".net.xml.gz")):
                raise ValueError(f"path must be a .net.xml or .net.xml.gz file (got {self.path})")
            try:
                found = self.path.is_file()
            except OSError as exc:  # e.g. a name too long for the file system
                raise ValueError(f"network file {self.path}: {exc.strerror}") from None
            if not found:
                raise ValueError(f"network file not found: {self.path}")
        return self


# (lon_min, lat_min, lon_max, lat_max) of San Francisco: the box that holds the city's pickups.
SF_CITY_BOX = (-122.52, 37.70, -122.35, 37.82)
# The project folder, for defaults that the issue tracker and the data README give relative to it.
PROJECT_ROOT = Path(__file__).resolve().parents[1]


def _check_lonlat_box(box: list[float], key: str) -> None:
    lon_min, lat_min, lon_max, lat_max = box
    if not (-180 <= lon_min < lon_max <= 180 and -90 <= lat_min < lat_max <= 90):
        raise ValueError(
            f"{key} must be [lon_min, lat_min, lon_max, lat_max] with min < max in degrees "
            f"(got {box})"
        )


DEFAULT_GRID = (4, 4)  # the paper's 16 regions


class RegionsConfig(_Strict):
    """How the city is split into regions.

    - ``grid: [rows, cols]`` (the default, [4, 4]): the paper's equal-area partition. With
      Poisson demand it covers the network's x-y bounding box; otherwise ``bbox``.
    - ``geojson: FILE``: one region per polygon feature (longitude, latitude).
    - ``kmeans: k``: k regions around the k-means centres of the trace pickups in ``bbox``.

    ``bbox`` ([lon_min, lat_min, lon_max, lat_max]) bounds the grid and k-means partitions in
    longitude/latitude; pickups outside it belong to no region. Its default is the network's
    area in a run on a geo-referenced network, and the San Francisco city box for learn-demand.
    """

    grid: list[Annotated[int, Field(ge=1, le=50)]] | None = Field(None, min_length=2, max_length=2)
    bbox: list[float] | None = Field(None, min_length=4, max_length=4)
    geojson: ScenarioPath | None = None
    kmeans: int | None = Field(None, ge=2, le=500)
    _polygon_count: int = PrivateAttr(0)

    @model_validator(mode="after")
    def _one_kind(self) -> RegionsConfig:
        given = [k for k in ("grid", "geojson", "kmeans") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give only one of grid, geojson, kmeans (got {', '.join(given)})")
        if self.bbox is not None:
            _check_lonlat_box(self.bbox, "bbox")
        if self.geojson is not None:
            from rhcsumo.errors import RegionsError
            from rhcsumo.regions import PolygonPartition

            try:
                self._polygon_count = PolygonPartition.from_geojson(self.geojson).n
            except RegionsError as exc:
                raise ValueError(str(exc)) from None
        return self

    @property
    def kind(self) -> str:
        if self.geojson is not None:
            return "geojson"
        return "kmeans" if self.kmeans is not None else "grid"

    @property
    def rows(self) -> int:
        return (self.grid or DEFAULT_GRID)[0]

    @property
    def cols(self) -> int:
        return (self.grid or DEFAULT_GRID)[1]

    @property
    def n(self) -> int:
        if self.kind == "geojson":
            return self._polygon_count
        if self.kind == "kmeans":
            return self.kmeans
        return self.rows * self.cols


class FleetConfig(_Strict):
    """The taxis: how many, where they start, and their SUMO taxi-device timings.

    ``placement: trace`` (with trace demand) takes the fleet from the traces at the window's
    start; ``size`` is then the size of the uniform fleet used if the traces are missing.
    """

    size: int = Field(ge=1, le=100_000)
    placement: Literal["uniform", "per-region", "trace"] = "uniform"
    per_region: list[Annotated[int, Field(ge=0)]] | None = None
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


class PoissonDemandConfig(_Strict):
    """Synthetic Poisson requests: a rate per region per hour and a destination rule."""

    kind: Literal["poisson"] = "poisson"
    rate_per_region_per_hour: float | list[Annotated[float, Field(ge=0)]] = Field(...)
    destination: Literal["uniform", "same-region", "other-region"] = "uniform"
    min_trip_distance_m: float = Field(300.0, ge=0)
    max_wait_s: float = Field(900.0, gt=0)

    @model_validator(mode="after")
    def _rate_non_negative(self) -> PoissonDemandConfig:
        rate = self.rate_per_region_per_hour
        if isinstance(rate, float) and rate < 0:
            raise ValueError(f"rate_per_region_per_hour must be >= 0 (got {rate:g})")
        return self

    def rates(self, n_regions: int) -> list[float]:
        rate = self.rate_per_region_per_hour
        return [float(rate)] * n_regions if isinstance(rate, float) else list(rate)


def _check_date(value: str) -> str:
    import datetime

    try:
        datetime.date.fromisoformat(value)
    except ValueError:
        raise ValueError(f"must be a date YYYY-MM-DD (got {value!r})") from None
    return value


def _date_to_text(value: Any) -> Any:
    import datetime

    return value.isoformat() if isinstance(value, datetime.date) else value


# YAML reads 2008-05-20 as a date; the scenario keeps the ISO text.
LocalDate = Annotated[str, BeforeValidator(_date_to_text), AfterValidator(_check_date)]


class TraceDemandConfig(_Strict):
    """Requests replayed from the traces (``history``) on a local ``date``: every pickup in the
    network's area becomes a request at its trace time. The simulation clock is seconds since
    that day's local midnight. Without the traces, ``fallback: model`` draws requests from the
    learned model (``history.model``) instead; ``fallback: error`` stops."""

    kind: Literal["trace"]
    date: LocalDate
    fallback: Literal["model", "error"] = "model"
    max_snap_m: float = Field(150.0, gt=0, le=5000)
    max_wait_s: float = Field(900.0, gt=0)


class ModelDemandConfig(_Strict):
    """Poisson requests from the learned model (``history.model``): r_hat per region and slot of
    the day type of ``date``, destinations from C_hat. The clock is seconds since local midnight."""

    kind: Literal["model"]
    date: LocalDate
    max_wait_s: float = Field(900.0, gt=0)


def _demand_kind(value: Any) -> str | None:
    """The demand's kind; a demand without one is Poisson (as before kinds were added)."""
    if isinstance(value, dict):
        return value.get("kind", "poisson")
    return getattr(value, "kind", None)


DemandConfig = Annotated[
    Annotated[PoissonDemandConfig, Tag("poisson")]
    | Annotated[TraceDemandConfig, Tag("trace")]
    | Annotated[ModelDemandConfig, Tag("model")],
    Discriminator(_demand_kind),
]


class BackgroundConfig(_Strict):
    """Ordinary cars for congestion (SUMO's randomTrips): ``vehicles_per_hour`` at a profile
    weight of 1, times the hourly ``profile`` (24 weights from local midnight; default a generic
    weekday shape) and ``scale``. Scale 0 (the default) disables it."""

    scale: float = Field(0.0, ge=0, le=100)
    vehicles_per_hour: float = Field(2000.0, ge=0)
    profile: list[Annotated[float, Field(ge=0)]] | None = Field(None, min_length=24, max_length=24)
    min_distance_m: float = Field(300.0, ge=0)


class DispatchConfig(_Strict):
    """The two controller clocks shared by every dispatcher of a scenario.

    ``period_s`` is the paper's t2, the dispatch slot over which the supply-demand mismatch is
    measured; ``matching_period_s`` is how often open requests are matched to taxis.
    """

    period_s: float = Field(600.0, gt=0)
    matching_period_s: float = Field(30.0, gt=0)


class NoneDispatcherConfig(_Strict):
    """No rebalancing: idle taxis wait where they dropped off; nearest vacant taxi per request."""

    kind: Literal["none"]
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+$")


class SumoGreedyDispatcherConfig(_Strict):
    """SUMO's own ``device.taxi`` dispatch, measured in the same harness."""

    kind: Literal["sumo-greedy"]
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+$")
    algorithm: Literal["greedy", "greedyClosest", "greedyShared", "routeExtension"] = "greedy"
    routing_algorithm: Literal["dijkstra", "astar", "CH", "CHWrapper"] = "dijkstra"


RHC_KINDS = ("rhc", "rhc-no-realtime", "rhc-oracle", "rhc-robust")


class RhcDispatcherConfig(_Strict):
    """The paper's receding-horizon dispatch (Algorithm 1) every ``dispatch.period_s`` (t2).

    - ``rhc``: positions read from SUMO (real-time GPS) every t2;
    - ``rhc-no-realtime``: positions predicted from the previous plan and C_hat instead;
    - ``rhc-oracle``: the day's true mobility matrices from the traces instead of C_hat;
    - ``rhc-robust``: demand as the bootstrap interval r_hat +- sqrt(V_hat) (Theorem 1).

    ``horizon_steps`` is T, ``alpha_m`` the distance a taxi may be sent per step, and
    ``beta_per_km`` the weight of idle distance against the mismatch J_E. ``time_budget_s``
    (default and at most t2) is the wall time a step's solve may take: a solve that needs
    longer is stopped, counted (``rhc_slow``) and its step keeps the previous orders.
    """

    kind: Literal["rhc", "rhc-no-realtime", "rhc-oracle", "rhc-robust"]
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+$")
    horizon_steps: int = Field(2, ge=1, le=24)
    alpha_m: float = Field(3000.0, gt=0)
    beta_per_km: float = Field(0.005, ge=0)
    solver: Literal["clarabel", "highs"] = "clarabel"
    match_across_regions: bool = True
    time_budget_s: float | None = Field(None, gt=0)


class HistoricalDispatcherConfig(_Strict):
    """``historical``: no simulation; what the traces themselves show for the run's window and
    fleet (the paper's "no dispatch" reference): their idle km and supply-demand mismatch."""

    kind: Literal["historical"]
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+$")


AnyDispatcherConfig = (
    NoneDispatcherConfig
    | SumoGreedyDispatcherConfig
    | RhcDispatcherConfig
    | HistoricalDispatcherConfig
)
DispatcherConfig = Annotated[AnyDispatcherConfig, Field(discriminator="kind")]


def dispatcher_label(cfg: AnyDispatcherConfig) -> str:
    return cfg.name or cfg.kind


class OutputConfig(_Strict):
    folder: ScenarioPath = Field(default_factory=lambda: Path("results").resolve())


# The shared cabspotting copy beside the project (the data README's layout).
DEFAULT_TRACES = (PROJECT_ROOT / ".." / "shared" / "data" / "cabspotting").resolve()


def _bay_area() -> tuple[float, ...]:
    from rhcsumo.traces import BAY_AREA  # the valid area for GPS records (lazy: pyarrow)

    return BAY_AREA


class HistoryConfig(_Strict):
    """Historical taxi traces and the demand model learned from them (``learn-demand``).

    ``slot_s`` is the paper's t1 (requests and drop-offs per slot); ``mobility_slot_s`` is t2
    (the mobility matrix per slot), by default ``dispatch.period_s``. ``model`` is the model file
    written by ``learn-demand`` (default ``<output.folder>/<name>-history/demand-model.npz``), or
    ``auto``: learned from ``traces`` for the run's own regions and t2 and cached in
    ``cache_dir`` (what a sweep over regions or ``dispatch.period_s`` needs).
    """

    traces: ScenarioPath = Field(default_factory=lambda: DEFAULT_TRACES)
    taxis: list[str] | None = Field(None, min_length=1)
    cache_dir: ScenarioPath | None = Field(default_factory=lambda: PROJECT_ROOT / ".cache")
    area: list[float] = Field(default_factory=lambda: list(_bay_area()), min_length=4, max_length=4)
    gap_s: float = Field(600.0, gt=0)
    slot_s: int = Field(3600, gt=0, le=86_400)
    mobility_slot_s: int | None = Field(None, gt=0, le=86_400)
    bootstrap: int = Field(1000, ge=1, le=100_000)
    seed: int = Field(0, ge=0, lt=2**31)
    min_day_share: float = Field(0.75, ge=0, le=1)
    cross_validate: bool = True
    model: Literal["auto"] | ScenarioPath | None = None

    @model_validator(mode="after")
    def _slots(self) -> HistoryConfig:
        _check_lonlat_box(self.area, "area")
        if 86_400 % self.slot_s:
            raise ValueError(f"slot_s must divide a day into whole slots (got {self.slot_s})")
        return self


class HistoryScenario(_Strict):
    """The sections that ``learn-demand`` reads; a full :class:`Scenario` has them too."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    regions: RegionsConfig = Field(default_factory=RegionsConfig)
    dispatch: DispatchConfig = Field(default_factory=DispatchConfig)
    history: HistoryConfig = Field(default_factory=HistoryConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)

    @property
    def history_folder(self) -> Path:
        return self.output.folder / f"{self.name}-history"

    @property
    def model_path(self) -> Path:
        """The model file ``learn-demand`` writes and a run reads (``auto``: see
        :func:`rhcsumo.learn_demand.cached_model`, which a run uses instead)."""
        model = self.history.model
        return model if isinstance(model, Path) else self.history_folder / "demand-model.npz"

    def mobility_slot_s(self) -> int:
        """t2 of the mobility matrix: history.mobility_slot_s, else dispatch.period_s."""
        value = self.history.mobility_slot_s
        if value is None:
            period = self.dispatch.period_s
            if period != int(period) or 86_400 % int(period):
                raise ConfigError(
                    f"history.mobility_slot_s defaults to dispatch.period_s ({period:g} s), "
                    "which does not divide a day into whole slots; set history.mobility_slot_s"
                )
            value = int(period)
        if 86_400 % value:
            raise ConfigError(
                f"history.mobility_slot_s must divide a day into whole slots (got {value})"
            )
        return value


class Scenario(HistoryScenario):
    simulation: SimulationConfig
    network: NetworkConfig
    fleet: FleetConfig
    demand: DemandConfig
    background: BackgroundConfig = Field(default_factory=BackgroundConfig)
    dispatchers: list[DispatcherConfig] = Field(min_length=1)

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        n = self.regions.n
        rate = getattr(self.demand, "rate_per_region_per_hour", None)
        if isinstance(rate, list) and len(rate) != n:
            raise ValueError(
                f"demand.rate_per_region_per_hour has {len(rate)} values but there are {n} regions"
            )
        if self.fleet.per_region is not None and len(self.fleet.per_region) != n:
            raise ValueError(
                f"fleet.per_region has {len(self.fleet.per_region)} values but there are "
                f"{n} regions"
            )
        if any(d.kind == "historical" for d in self.dispatchers) and self.demand.kind != "trace":
            raise ValueError("the historical dispatcher needs demand.kind 'trace'")
        if self.fleet.placement == "trace" and self.demand.kind != "trace":
            raise ValueError("fleet.placement 'trace' needs demand.kind 'trace'")
        labels = [dispatcher_label(d) for d in self.dispatchers]
        duplicates = sorted({x for x in labels if labels.count(x) > 1})
        if duplicates:
            raise ValueError(
                f"dispatcher names must be unique (repeated: {', '.join(duplicates)}); "
                "give each a distinct 'name'"
            )
        step = self.simulation.step_length_s
        for key in ("period_s", "matching_period_s"):
            value = getattr(self.dispatch, key)
            if value < step:
                raise ValueError(
                    f"dispatch.{key} ({value:g} s) is shorter than simulation.step_length_s "
                    f"({step:g} s)"
                )
        for d in self.dispatchers:
            budget = getattr(d, "time_budget_s", None)
            if budget is not None and budget > self.dispatch.period_s:
                raise ValueError(
                    f"dispatcher {dispatcher_label(d)}: time_budget_s ({budget:g} s) must be at "
                    f"most dispatch.period_s ({self.dispatch.period_s:g} s), the time until the "
                    "next step"
                )
        self._check_rhc_period()
        return self

    def _check_rhc_period(self) -> None:
        """The RHC splits each demand slot t1 into whole dispatch steps t2 (H = t1 / t2): t1 is
        an hour with Poisson demand (its rates are hourly) and history.slot_s otherwise."""
        rhc = [dispatcher_label(d) for d in self.dispatchers if d.kind in RHC_KINDS]
        if not rhc:
            return
        period = self.dispatch.period_s
        if self.demand.kind == "poisson":
            t1, what = 3600, "an hour (3600 s, t1 of Poisson demand)"
        else:
            t1 = self.history.slot_s
            what = f"history.slot_s ({t1} s, t1)"
        if period == int(period) and t1 % int(period) == 0:
            return
        divisors = [d for d in range(1, t1 + 1) if t1 % d == 0]
        below = max((d for d in divisors if d < period), default=None)
        above = min((d for d in divisors if d > period), default=None)
        choices = " or ".join(str(d) for d in (below, above) if d is not None)
        raise ValueError(
            f"dispatch.period_s ({period:g} s, t2) must divide {what} for the RHC "
            f"dispatcher(s) {', '.join(rhc)}; choose for example {choices}"
        )

    def resolved(self) -> dict[str, Any]:
        """The scenario as plain data with absolute paths: what a run folder records."""
        return self.model_dump(mode="json")


# ----------------------------------------------------------------------------- loading


def _loc_str(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in _TAGGED or str(item).startswith("function-"):
            continue  # discriminated-union tags and validator names, not user keys
        else:
            key = str(item)
            key = key if key.isprintable() else repr(key)  # a key with a newline stays one line
            parts.append(("." if parts else "") + key)
    return "".join(parts) or "(top level)"


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """The field names of the model that holds the unknown key at ``loc``."""
    current: Any = model
    for item in loc[:-1]:
        if isinstance(item, int):
            continue
        if item in _TAGGED:
            current = _TAGGED[item]
            continue
        model_cls = _unwrap(current)
        if model_cls is None or item not in model_cls.model_fields:
            return None
        current = model_cls.model_fields[item].annotation
    model_cls = _unwrap(current)
    return list(model_cls.model_fields) if model_cls is not None else None


def _unwrap(annotation: Any) -> type[BaseModel] | None:
    """The one model class inside an annotation (through Optional, list, Annotated), or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    found = {m for arg in typing.get_args(annotation) if (m := _unwrap(arg)) is not None}
    return found.pop() if len(found) == 1 else None


def _kinds(union: Any) -> dict[str, type[BaseModel]]:
    """Kind -> model of a discriminated union of configs (one place to add a kind)."""
    out = {}
    for arg in typing.get_args(typing.get_args(union)[0]):
        cls = _unwrap(arg)
        for kind in typing.get_args(cls.model_fields["kind"].annotation):
            out[kind] = cls
    return out


_DISPATCHER_KINDS = _kinds(DispatcherConfig)
_DEMAND_KINDS = _kinds(DemandConfig)
# Union tags appear in error locations; they are not user keys.
_TAGGED: dict[str, type[BaseModel]] = {**_DISPATCHER_KINDS, **_DEMAND_KINDS}


_MESSAGE_REWRITES = [
    (re.compile(r"^Input should be greater than or equal to (.+)$"), r"must be >= \1"),
    (re.compile(r"^Input should be greater than (.+)$"), r"must be greater than \1"),
    (re.compile(r"^Input should be less than or equal to (.+)$"), r"must be <= \1"),
    (re.compile(r"^Input should be less than (.+)$"), r"must be less than \1"),
    (re.compile(r"^Value error, "), ""),
]


def _describe(error: dict[str, Any], model: type[BaseModel] | None = None) -> str:
    model = model or Scenario
    loc = tuple(error["loc"])
    where = _loc_str(loc)
    kind = error["type"]
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, loc)
        hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        return f"{where}: unknown key{hint}"
    if kind == "union_tag_invalid":
        tag = error.get("ctx", {}).get("tag", error.get("input"))
        what, kinds = (
            ("demand", _DEMAND_KINDS) if where == "demand" else ("dispatcher", _DISPATCHER_KINDS)
        )
        return f"{where}: unknown {what} kind {tag!r}; choose one of: {', '.join(kinds)}"
    if kind == "missing":
        return f"{where}: required key is missing"
    message = str(error["msg"])
    for pattern, replacement in _MESSAGE_REWRITES:
        message = pattern.sub(replacement, message)
    got = error.get("input")
    shown = "" if kind.startswith("value_error") or isinstance(got, dict) else f" (got {got!r})"
    if where == "(top level)":
        return f"{message}{shown}"
    return f"{where}: {message}{shown}"


def format_validation_error(
    source: str, exc: ValidationError, model: type[BaseModel] | None = None
) -> str:
    """One line: the source, then each problem as ``key.path: what was expected``."""
    seen: list[str] = []
    for error in exc.errors(include_url=False):
        text = _describe(dict(error), model or Scenario)
        if text not in seen:
            seen.append(text)
    text = f"{source}: " + "; ".join(seen)
    return " ".join(text.splitlines())  # values quoted in a message may hold line breaks


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """Split ``a.b.0.c=VALUE`` into its key path and a YAML-parsed value."""
    if "=" not in text:
        raise ConfigError(
            f"--set {text!r}: expected KEY.PATH=VALUE, for example dispatch.period_s=300"
        )
    key, raw = text.split("=", 1)
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {text!r}: empty key in the path {key!r}")
    try:
        value = load_yaml_text(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        problem = yaml_problem(exc, raw)
        raise ConfigError(f"--set {text!r}: the value is not valid YAML {problem}") from None
    path: list[str | int] = [int(p) if p.isdigit() else p for p in key.split(".")]
    return path, value


def apply_override(data: dict[str, Any], text: str) -> dict[str, Any]:
    """Return a copy of the raw scenario mapping with one ``--set`` override applied."""
    path, value = parse_override(text)
    return set_value(data, path, value, f"--set {text!r}")


def set_value(
    data: dict[str, Any], path: list[str | int], value: Any, source: str
) -> dict[str, Any]:
    """A copy of a raw scenario mapping with ``value`` at the key path (dict keys and list
    indices); errors start with ``source`` (the override or sweep axis that asked)."""
    import copy

    result = copy.deepcopy(data)
    node: Any = result
    for depth, part in enumerate(path[:-1]):
        where = ".".join(str(p) for p in path[: depth + 1])
        if isinstance(node, list):
            if not isinstance(part, int) or not 0 <= part < len(node):
                raise ConfigError(f"{source}: {where} is not an index of a list of {len(node)}")
            node = node[part]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ConfigError(f"{source}: {where} is not a section")
    last = path[-1]
    if isinstance(node, list):
        if not isinstance(last, int) or not 0 <= last < len(node):
            raise ConfigError(f"{source}: {last} is not an index of a list of {len(node)}")
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError(f"{source}: cannot set a key inside a value")
    return result


class _ScenarioLoader(yaml.SafeLoader):
    """YAML's safe loader, except that a date-like scalar that is no date (``2008-13-01``)
    stays text, so that validation names its key instead of the parser failing."""


def _timestamp_or_text(loader: yaml.SafeLoader, node: yaml.Node) -> Any:
    try:
        return yaml.SafeLoader.construct_yaml_timestamp(loader, node)
    except ValueError:
        return loader.construct_scalar(node)


_ScenarioLoader.add_constructor("tag:yaml.org,2002:timestamp", _timestamp_or_text)


def load_yaml_text(text: str) -> Any:
    """Parse YAML text as a scenario reads it (safe; impossible dates stay text)."""
    return yaml.load(text, Loader=_ScenarioLoader)


def yaml_problem(exc: yaml.YAMLError, text: str = "") -> str:
    """A YAML error on one line: ``at line L, column C: what`` where the parser knows it."""
    if isinstance(exc, yaml.reader.ReaderError):  # a character YAML does not allow
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        position = exc.position
        line = text.count("\n", 0, position) + 1
        column = position - text.rfind("\n", 0, position)
        return f"at line {line}, column {column}: {exc.reason} (#x{code:04x})"
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None)
    if mark is not None and problem:
        return f"at line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return "(" + " ".join(str(exc).split()) + ")"


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping; syntax errors name the line and column."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: scenario file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the scenario file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    try:
        data = load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML {yaml_problem(exc, text)}") from None
    except RecursionError:
        raise ConfigError(f"{path}: invalid YAML: nested too deeply") from None
    if not isinstance(data, dict):
        kind = "empty" if data is None else f"a {type(data).__name__}"
        raise ConfigError(
            f"{path}: a scenario must be a mapping of sections, but the file is {kind}"
        )
    return data


def validate_scenario(data: dict[str, Any], source: str, base_dir: Path) -> Scenario:
    try:
        return Scenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from None


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load, override and validate a scenario file; raise ConfigError with one line on failure."""
    path = Path(path)
    data = read_yaml(path)
    for text in overrides:
        data = apply_override(data, text)
    source = str(path) + (" (with --set overrides)" if overrides else "")
    return validate_scenario(data, source, path.resolve().parent)


# Sections only a SUMO run needs; a file with none of them is read as a HistoryScenario.
_RUN_SECTIONS = ("simulation", "network", "fleet", "demand", "dispatchers")


def load_history_scenario(
    path: str | Path, overrides: list[str] | tuple[str, ...] = ()
) -> HistoryScenario:
    """Load a scenario for ``learn-demand``: a full scenario, or one with only the sections it
    reads (name, regions, dispatch, history, output)."""
    path = Path(path)
    data = read_yaml(path)
    for text in overrides:
        data = apply_override(data, text)
    source = str(path) + (" (with --set overrides)" if overrides else "")
    model = Scenario if any(key in data for key in _RUN_SECTIONS) else HistoryScenario
    try:
        return model.model_validate(data, context={"base_dir": path.resolve().parent})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, model)) from None
