"""The checks of a learned demand model file: every array's shape, dtype and domain, and the
meta's slots, days and regions, so that a model that loads never fails a run
(:func:`check_model`, called by :meth:`rhcsumo.demand.model.DemandModel.load`)."""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rhcsumo.demand import history
from rhcsumo.errors import ModelError, clip

if TYPE_CHECKING:
    from rhcsumo.demand.model import DemandModel

DAY_TYPES = ("weekday", "weekend")
_ARRAYS = ("r_mean", "r_var", "r_lo", "r_hi", "dp_mean", "dp_var", "pd", "C", "C_no_trips")

# Tolerances of the checks below: the learned arrays are sums and quotients of float64 counts.
_SUM_TOLERANCE = 1e-6
_MAX_PER_SLOT = 1e7  # requests or drop-offs per region and slot: far above any city


def check_model(model: DemandModel, path: Path) -> None:
    """ModelError naming the array, the first bad index and the value, unless every array has
    its shape, a real dtype and its domain, so that a model that loads never fails a run:

    - every array (2, S1, n) or (2, S2, n[, n]); n >= 1; the meta's slots divide a day;
    - a day type that has days is finite everywhere; one without days is NaN (C identity);
    - ``r_mean``, ``r_var``, ``dp_mean``, ``dp_var`` >= 0 and at most 1e7 a slot;
      ``r_lo <= r_mean <= r_hi``, ``r_lo >= 0``;
    - ``pd`` in [0, 1], summing over regions to 1 (or 0 in a slot without drop-offs);
    - ``C`` in [0, 1] with rows summing to 1; ``C_no_trips`` true or false.
    """
    n = model.r_mean.shape[-1] if model.r_mean.ndim == 3 else 0
    for key, value in (("slot_s", model.slot_s), ("mobility_slot_s", model.mobility_slot_s)):
        if not 1 <= value <= history.SECONDS_PER_DAY or history.SECONDS_PER_DAY % value:
            raise ModelError(f"{path}: its {key} {value} does not divide a day into whole slots")
    s1 = history.SECONDS_PER_DAY // model.slot_s
    s2 = history.SECONDS_PER_DAY // model.mobility_slot_s
    if model.bootstrap < 1:
        raise ModelError(f"{path}: its bootstrap count is {model.bootstrap}, not >= 1")
    shapes = {name: (2, s1, n) for name in _ARRAYS[:7]}
    shapes.update({"C": (2, s2, n, n), "C_no_trips": (2, s2, n)})
    for name, shape in shapes.items():
        array = getattr(model, name)
        if array.shape != shape or n < 1:
            raise ModelError(f"{path}: {name} has shape {array.shape}, expected {shape}")
        if name == "C_no_trips":
            if array.dtype != bool and not (
                np.issubdtype(array.dtype, np.number) and np.isin(array, (0, 1)).all()
            ):
                raise ModelError(f"{path}: C_no_trips must hold true or false")
        elif not (
            np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)
        ):
            raise ModelError(f"{path}: {name} holds {array.dtype} values, not real numbers")
    if not isinstance(model.days, dict) or set(model.days) != set(DAY_TYPES):
        raise ModelError(f"{path}: its days must list {' and '.join(DAY_TYPES)} dates")
    for day_type, dates in model.days.items():
        for date in dates if isinstance(dates, list) else [dates]:
            try:
                datetime.date.fromisoformat(date)
            except (TypeError, ValueError):
                raise ModelError(
                    f"{path}: its {day_type} days hold {clip(date)}, not a date YYYY-MM-DD"
                ) from None
    for t, day_type in enumerate(DAY_TYPES):
        has_days = len(model.days[day_type]) > 0
        for name in _ARRAYS[:7]:
            part = getattr(model, name)[t]
            bad = ~np.isfinite(part) if has_days else ~np.isnan(part)
            if bad.any():
                what = "not finite" if has_days else "not NaN (the model has no such day)"
                _fail(path, f"{name}[{day_type}]", bad, part, what)
    known = np.array([len(model.days[d]) > 0 for d in DAY_TYPES])
    if not known.any():
        raise ModelError(f"{path}: the model was learned on no day")

    def check(name: str, bad: np.ndarray, what: str) -> None:
        bad = bad & known.reshape((2,) + (1,) * (bad.ndim - 1))
        if bad.any():
            _fail(path, name, bad, getattr(model, name), what)

    with np.errstate(invalid="ignore"):
        for name in ("r_mean", "r_var", "dp_mean", "dp_var", "r_lo"):
            value = getattr(model, name)
            check(name, value < 0, "negative")
            check(name, value > _MAX_PER_SLOT, f"more than {_MAX_PER_SLOT:g} a slot")
        tol = _SUM_TOLERANCE * np.maximum(1.0, np.abs(model.r_mean))
        check("r_lo", model.r_lo > model.r_mean + tol, "above r_mean")
        check("r_hi", model.r_hi < model.r_mean - tol, "below r_mean")
        check("pd", (model.pd < 0) | (model.pd > 1), "outside [0, 1]")
        sums = model.pd.sum(axis=-1)
        rows = ~(np.isclose(sums, 1, atol=_SUM_TOLERANCE) | np.isclose(sums, 0))
        if (rows & known[:, None]).any():
            t, h = np.argwhere(rows & known[:, None])[0]
            raise ModelError(
                f"{path}: pd[{DAY_TYPES[t]}, slot {h}] sums to {sums[t, h]:.6g} over the regions, "
                "not 1 (or 0 in a slot without drop-offs)"
            )
    C = model.C
    if not np.isfinite(C).all():
        _fail(path, "C", ~np.isfinite(C), C, "not finite")
    _bad_c = (C < 0) | (C > 1 + _SUM_TOLERANCE)
    if _bad_c.any():
        _fail(path, "C", _bad_c, C, "outside [0, 1]")
    sums = C.sum(axis=-1)
    rows = ~np.isclose(sums, 1, atol=_SUM_TOLERANCE)
    if rows.any():
        t, h, i = np.argwhere(rows)[0]
        raise ModelError(
            f"{path}: row {i} of C[{DAY_TYPES[t]}, slot {h}] sums to {sums[t, h, i]:.6g}, not 1 "
            "(a mobility matrix's rows are shares of the trips out of a region)"
        )
    try:
        regions = model.regions()
    except Exception as exc:  # a partition dict of any shape: its own errors vary
        raise ModelError(f"{path}: its regions cannot be read ({_short(exc)})") from None
    if regions.n != n:
        raise ModelError(f"{path}: its regions have {regions.n} regions but its arrays {n}")


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200] or type(exc).__name__


def _fail(path: Path, name: str, bad: np.ndarray, values: np.ndarray, what: str) -> None:
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    raise ModelError(
        f"{path}: {name} is {what} at index {list(index)} (value {float(values[index]):g}, "
        f"{int(bad.sum()):,} such values); learn the model again with python -m rhcsumo "
        "learn-demand"
    )
