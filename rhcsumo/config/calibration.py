"""A calibration file (``python -m rhcsumo calibrate FILE``): a base scenario, the plant before,
the levers in the order they are applied, the days to fit on and the days to judge on
(docs/calibration.md)::

    base: sf-north-calibration.yaml     # a scenario, relative to this file
    start: {network.speed_limits: none} # the plant before (optional overrides)
    fit_dates: [2008-05-19, ...]
    judge_dates: [2008-05-20, ...]
    target: [0.9, 1.1]                  # the median ride-time ratio of each hour
    levers:
      - name: speed limits
        set: {network.speed_limits: us-ca}
      - name: drivers
        search: {keys: [vehicle_types.taxi.speed_factor], low: 0.5, high: 1.0, first: 0.85}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, model_validator

from rhcsumo.config.base import LocalDate, _Strict
from rhcsumo.config.loading import based_on, format_validation_error, read_yaml
from rhcsumo.errors import ConfigError


class SearchConfig(_Strict):
    """A value fitted to the traces: the same value for every key, sought by the secant method
    on the pooled median ride-time ratio, from ``before`` (the value the keys had, with the
    ratio of the step before) and ``first``, until the ratio is within ``tolerance`` of 1 or
    after ``max_evaluations``; values are kept in ``[low, high]`` and rounded to ``digits``."""

    keys: list[str] = Field(min_length=1, max_length=10)
    low: float
    high: float
    before: float
    first: float
    tolerance: float = Field(0.015, gt=0, le=0.5)
    max_evaluations: int = Field(4, ge=1, le=10)
    digits: int = Field(2, ge=0, le=6)

    @model_validator(mode="after")
    def _bounds(self) -> SearchConfig:
        if not self.low < self.high:
            raise ValueError(f"low must be below high (got {self.low}, {self.high})")
        if not self.low <= self.first <= self.high:
            raise ValueError(f"first must be within [low, high] (got {self.first})")
        if self.first == self.before:
            raise ValueError("first must differ from before (the secant needs two points)")
        return self


class LeverConfig(_Strict):
    """One lever: fixed values (``set``) or a value fitted to the traces (``search``)."""

    name: str = Field(min_length=1, max_length=100)
    about: str = Field("", max_length=300)  # one line for the table
    set: dict[str, Any] | None = None
    search: SearchConfig | None = None

    @model_validator(mode="after")
    def _one(self) -> LeverConfig:
        if (self.set is None) == (self.search is None):
            raise ValueError(f"lever {self.name!r}: give exactly one of set or search")
        return self


class ExtraWindowConfig(_Strict):
    """A window judged on the calibrated plant only (another hour a shipped scenario uses)."""

    name: str = Field(min_length=1, max_length=100)
    set: dict[str, Any] = Field(default_factory=dict)
    dates: list[LocalDate] = Field(min_length=1, max_length=31)


class CalibrationConfig(_Strict):
    base: str = Field(min_length=1)
    name: str | None = Field(None, min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    set: dict[str, Any] = Field(default_factory=dict)  # for every run (the window, say)
    start: dict[str, Any] = Field(default_factory=dict)  # the plant before the levers
    fit_dates: list[LocalDate] = Field(min_length=1, max_length=31)
    judge_dates: list[LocalDate] = Field(default_factory=list, max_length=31)
    target: list[float] = Field(default_factory=lambda: [0.9, 1.1], min_length=2, max_length=2)
    levers: list[LeverConfig] = Field(min_length=1, max_length=20)
    extra_windows: list[ExtraWindowConfig] = Field(default_factory=list, max_length=10)

    @model_validator(mode="after")
    def _checks(self) -> CalibrationConfig:
        names = [lever.name for lever in self.levers]
        if len(set(names)) != len(names):
            raise ValueError(f"lever names must be unique (got {names})")
        if set(self.fit_dates) & set(self.judge_dates):
            both = sorted(set(self.fit_dates) & set(self.judge_dates))
            raise ValueError(f"a date is both fitted and judged on: {', '.join(both)}")
        if not self.target[0] < 1 < self.target[1]:
            raise ValueError(f"target must hold 1 (got {list(self.target)})")
        return self


def load_calibration(path: str | Path) -> tuple[CalibrationConfig, dict[str, Any], Path]:
    """The calibration file, the base scenario as a mapping with ``set`` applied, and the
    folder the base's paths are relative to; ConfigError (one line) on a bad file."""
    path = Path(path)
    data = read_yaml(path)
    if "levers" not in data and any(k in data for k in ("simulation", "axes", "replay")):
        raise ConfigError(
            f"{path}: this is a scenario or a sweep, not a calibration file; calibrate takes a "
            "file with base, fit_dates and levers (scenarios/calibrate-sf-north.yaml)"
        )
    try:
        spec = CalibrationConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(str(path), exc, CalibrationConfig)) from None
    base, base_dir = based_on(path, spec.base, spec.set)
    return spec, base, base_dir
