"""Shared building blocks of the scenario model: strict models, paths relative to the scenario file,
dates and lon/lat boxes.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    ValidationInfo,
)

from rhcsumo.errors import clip


def _resolve_path(value: Any, info: ValidationInfo) -> Any:
    """Turn a string into a Path relative to the scenario file's folder (from the context)."""
    if isinstance(value, str) and "\0" in value:
        raise ValueError("a path cannot hold a NUL character")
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


# (lon_min, lat_min, lon_max, lat_max) of San Francisco: the box that holds the city's pickups.
SF_CITY_BOX = (-122.52, 37.70, -122.35, 37.82)
# The project folder, for defaults that the issue tracker and the data README give relative to it.
PROJECT_ROOT = Path(__file__).resolve().parents[2]


def _check_lonlat_box(box: list[float], key: str) -> None:
    lon_min, lat_min, lon_max, lat_max = box
    if not (-180 <= lon_min < lon_max <= 180 and -90 <= lat_min < lat_max <= 90):
        raise ValueError(
            f"{key} must be [lon_min, lat_min, lon_max, lat_max] with min < max in degrees "
            f"(got {box})"
        )


_ISO_DATE = re.compile(r"^[0-9]{4}-[0-9]{2}-[0-9]{2}$")


def _check_date(value: str) -> str:
    """The date as YYYY-MM-DD, exactly (Python also reads 20080520 and 2008-W21-2, which would
    defeat every comparison of dates as text)."""
    import datetime

    try:
        if not _ISO_DATE.match(value):
            raise ValueError
        datetime.date.fromisoformat(value)
    except ValueError:
        raise ValueError(f"must be a date YYYY-MM-DD (got {clip(value)})") from None
    return value


def _date_to_text(value: Any) -> Any:
    import datetime

    if isinstance(value, datetime.datetime):
        raise ValueError(f"must be a date YYYY-MM-DD, without a time (got {clip(str(value))})")
    if isinstance(value, int | float) and not isinstance(value, bool):
        raise ValueError(f"must be a date YYYY-MM-DD (got {clip(value)})")
    return value.isoformat() if isinstance(value, datetime.date) else value


# YAML reads 2008-05-20 as a date; the scenario keeps the ISO text.
LocalDate = Annotated[str, BeforeValidator(_date_to_text), AfterValidator(_check_date)]
