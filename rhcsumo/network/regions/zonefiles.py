"""Zone files (shapefile, GeoPackage, GeoJSON) read with pyogrio into lon/lat regions.

One region per feature of the file's first layer, each a Polygon or MultiPolygon. A file in
another coordinate reference system is reprojected to longitude/latitude (EPSG:4326) with
geopandas; a file without one must already be in longitude/latitude.
"""

from __future__ import annotations

import json
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from rhcsumo.errors import RegionsError
from rhcsumo.network.regions.polygons import Rings, check_ring

log = logging.getLogger(__name__)

FORMATS = "a shapefile (.shp), GeoPackage (.gpkg) or GeoJSON file"
NAME_FIELD = "name"  # the attribute that names the regions when no id field is given
LONLAT = "EPSG:4326"


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _gdal_message(exc: BaseException, path: Path) -> str:
    """GDAL's message on one line, without the path it repeats or its hint about drivers."""
    text = _one_line(exc).replace(f"'{path}' ", "").replace(f"{path}: ", "")
    return text.split("; It might help")[0].rstrip(".")


def _why_unreadable(exc: BaseException, path: Path) -> str:
    """GDAL's reason, or for a .json/.geojson file what is wrong with its JSON."""
    if path.suffix.lower() in (".json", ".geojson"):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as err:
            return f"not valid JSON: {err.msg} at line {err.lineno}, column {err.colno}"
        except (OSError, UnicodeDecodeError):
            return "not UTF-8 text"
        kind = data.get("type") if isinstance(data, dict) else f"a JSON {type(data).__name__}"
        return (
            f"expected a GeoJSON FeatureCollection, Feature, Polygon or MultiPolygon (got {kind!r})"
        )
    return _gdal_message(exc, path)


def _read_frame(path: Path) -> Any:
    """The first layer of the file as a GeoDataFrame (GDAL's warnings are logged)."""
    import pyogrio
    from pyogrio.errors import DataLayerError, DataSourceError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            layers = pyogrio.list_layers(path)
            if len(layers) == 0:
                raise RegionsError(f"{path}: the file has no layers; expected {FORMATS}")
            if len(layers) > 1:
                log.info("%s: %d layers; reading the first, %r", path, len(layers), layers[0][0])
            frame = pyogrio.read_dataframe(path, layer=0, on_invalid="fix")
        except (DataSourceError, DataLayerError) as exc:
            raise RegionsError(
                f"{path}: cannot be read as a zone file ({_why_unreadable(exc, path)}); "
                f"expected {FORMATS}"
            ) from None
    for warning in caught:
        log.debug("%s: %s", path, warning.message)
    return frame


def _to_lonlat(frame: Any, path: Path) -> Any:
    """The frame in longitude/latitude (EPSG:4326), reprojected if it has another CRS."""
    if frame.crs is None:
        bounds = frame.geometry.total_bounds
        inside = bool(np.isfinite(bounds).all()) and (
            -180 <= bounds[0] and bounds[2] <= 180 and -90 <= bounds[1] and bounds[3] <= 90
        )
        if len(frame) and frame.geometry.notna().any() and not inside:
            raise RegionsError(
                f"{path}: has no coordinate reference system and its coordinates "
                f"(x {bounds[0]:g}..{bounds[2]:g}, y {bounds[1]:g}..{bounds[3]:g}) are not "
                "longitude/latitude; give the file its CRS (a .prj next to a shapefile, or "
                f"ogr2ogr -a_srs EPSG:...) or reproject it to {LONLAT}"
            )
        return frame
    if frame.crs.equals(LONLAT) or frame.crs.equals("OGC:CRS84"):
        return frame
    from pyproj.exceptions import CRSError, ProjError

    name = frame.crs.name
    try:
        out = frame.to_crs(LONLAT)
    except (CRSError, ProjError, ValueError) as exc:
        raise RegionsError(
            f"{path}: cannot convert its CRS ({name}) to longitude/latitude {LONLAT} "
            f"({_one_line(exc)}); reproject the file, e.g. ogr2ogr -t_srs {LONLAT}"
        ) from None
    coords = shapely.get_coordinates(out.geometry.to_numpy())
    if not np.isfinite(coords).all():
        raise RegionsError(
            f"{path}: converting its CRS ({name}) to longitude/latitude {LONLAT} gives "
            "non-finite coordinates (is the CRS right for the data?); reproject the file, "
            f"e.g. ogr2ogr -t_srs {LONLAT}"
        )
    return out


def _polygons(geometry: Any, where: str) -> list[Rings]:
    """A Polygon or MultiPolygon as a list of polygons of checked rings."""
    if geometry is None or geometry.is_empty:
        raise RegionsError(f"{where}: has no geometry; expected a Polygon or MultiPolygon")
    kind = geometry.geom_type
    if kind not in ("Polygon", "MultiPolygon"):
        raise RegionsError(
            f"{where}: geometry type {kind!r} is not a polygon; expected Polygon or MultiPolygon"
        )
    parts = [geometry] if kind == "Polygon" else list(geometry.geoms)
    out = []
    for p, part in enumerate(parts):
        at = where if kind == "Polygon" else f"{where} polygon {p}"
        rings = [part.exterior, *part.interiors]
        out.append(
            [
                check_ring(shapely.get_coordinates(ring), f"{at} ring {r}")
                for r, ring in enumerate(rings)
            ]
        )
    return out


def _name(value: Any, field: str, index: int, where: str) -> str | None:
    """A region name from an attribute value: text as it is, integers (also integral floats,
    as pandas stores an integer column with gaps) as integers; None for a missing value."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, bool | np.bool_):
        raise RegionsError(f"{where}: {field} is {value!r}; expected a string or a number")
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return str(int(value)) if float(value).is_integer() else str(float(value))
    if isinstance(value, str):
        return value
    raise RegionsError(f"{where}: {field} is {value!r}; expected a string or a number")


# At most as many regions as an H3 partition may have; a file of that many detailed polygons is
# a few tens of MB (New York's 263 taxi zones are 1 MB as GeoJSON).
MAX_ZONES = 2000
MAX_ZONE_FILE_BYTES = 100_000_000


def read_zones(
    path: str | Path, id_field: str | None = None
) -> tuple[list[list[Rings]], list[str]]:
    """Regions (lists of polygons of lon/lat rings) and their names from a zone file.

    A region's name is its ``id_field`` attribute, which every feature must have, or without
    ``id_field`` its ``name`` attribute if present, else the feature's index. Names must be
    unique. Anything else raises a one-line RegionsError naming the file and the feature.
    """
    path = Path(path)
    if not path.exists():
        raise RegionsError(f"regions file {path} does not exist; expected {FORMATS}")
    if path.is_dir():
        raise RegionsError(f"regions file {path} is a folder; expected {FORMATS}")
    size = path.stat().st_size
    if size > MAX_ZONE_FILE_BYTES:
        raise RegionsError(
            f"{path}: {size / 1e6:.0f} MB, more than the {MAX_ZONE_FILE_BYTES / 1e6:.0f} MB of a "
            f"zone file of at most {MAX_ZONES:,} regions; simplify or merge its polygons"
        )
    frame = _read_frame(path)
    if len(frame) > MAX_ZONES:
        raise RegionsError(
            f"{path}: {len(frame):,} features, more than the limit of {MAX_ZONES:,} regions"
        )
    fields = [str(c) for c in frame.columns if c != frame.geometry.name]
    if id_field is not None and id_field not in fields:
        available = ", ".join(fields) if fields else "none"
        raise RegionsError(
            f"{path}: zone_id_field {id_field!r} is not an attribute of the file; "
            f"choose one of: {available}"
        )
    kinds = sorted({g.geom_type for g in frame.geometry if g is not None and not g.is_empty})
    if len(frame) == 0 or (kinds and not {"Polygon", "MultiPolygon"} & set(kinds)):
        count = f"{len(frame)} feature{'s' if len(frame) > 1 else ''}"
        found = f" (it has {count} of type {', '.join(kinds)})" if len(frame) else ""
        raise RegionsError(
            f"{path}: no Polygon or MultiPolygon features{found}; "
            "expected one polygon feature per region"
        )
    frame = _to_lonlat(frame, path)
    field = id_field or (NAME_FIELD if NAME_FIELD in fields else None)
    values = frame[field].tolist() if field is not None else [None] * len(frame)
    regions: list[list[Rings]] = []
    names: list[str] = []
    seen: dict[str, int] = {}
    for i, (geometry, value) in enumerate(zip(frame.geometry, values, strict=True)):
        where = f"{path} feature {i}"
        polygons = _polygons(geometry, where)
        name = _name(value, field or NAME_FIELD, i, where)
        if name is None:
            if id_field is not None:
                raise RegionsError(
                    f"{where}: has no {id_field!r} value; every feature needs one to name its "
                    "region (or choose another zone_id_field)"
                )
            name = str(i)
        if name in seen:
            raise RegionsError(
                f"{where}: name {name!r} is already used by feature {seen[name]}; "
                "region names must be unique (merge those features or choose another "
                "zone_id_field)"
            )
        seen[name] = i
        regions.append(polygons)
        names.append(name)
    return regions, names
