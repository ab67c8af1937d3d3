"""The requests a run can replay, counted for ``learn-demand``; the model's consistency check.

For a scenario with a geo-referenced network and trace demand (``network.path`` and
``demand.max_snap_m``), the model is learned from exactly the requests a run of that scenario
replays. Each learning day's trace trips go through the run's own request builder,
:func:`rhcsumo.demand.replay.trace_requests`, over the whole day, so the one snapping rule
(:func:`rhcsumo.demand.replay.place_points`) decides what is inside the network, and a trip
whose two edges coincide is dropped as in a run. Then the run's regions apply: a request's
region is its edge's, and a request whose origin edge is in no region is not replayed. Of the
replayed requests:

- pickups (r_hat) are counted by pickup time and origin region;
- drop-offs (pd) by drop-off time and destination region, only those inside the network: a
  drop-off outside the network is no supply in any region;
- trips (C_hat) by pickup t2 slot, origin and destination region; a trip whose drop-off is
  outside the network has no destination region and does not count.

A day's replayed requests are cached (``<cache_dir>/replayed-<key>/<date>.npz``), keyed on the
traces (their fingerprint, ``taxis``, ``area``, ``gap_s``), the network file's SHA-256,
``max_snap_m`` and the source of the run's rule (``demand/replay.py``, ``network/geo.py``) and
of this module: replaying a whole day takes seconds, and every leave-day-out model reuses it.

:func:`consistency` compares a model's r_hat with the mean over the model's own days of the
counted pickups, per region and t1 slot.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import logging
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from rhcsumo.demand import history
from rhcsumo.demand.model import DAY_TYPES, DemandModel, LearnInputs, daily_counts
from rhcsumo.demand.replay import local_midnight, trace_requests
from rhcsumo.files import sha256_of

log = logging.getLogger(__name__)

REPLAY_CACHE_VERSION = 1
# Relative gaps are reported over the cells the model's days have at least this many pickups in.
MIN_RATE_FOR_RELATIVE = 1.0
_COUNTS = (
    "trace_pickups_in_window",
    "pickups_outside_network",
    "same_edge_dropped",
    "dropoffs_outside_network",
    "requests",
)


def _rule_source() -> str:
    """SHA-256 of the source of the run's request rule and of this module: a change to either
    is a new cache."""
    import sys

    from rhcsumo.demand import replay
    from rhcsumo.network import geo

    modules = (replay, geo, sys.modules[__name__])
    text = "".join(inspect.getsource(module) for module in modules)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def replay_key(scenario: Any) -> dict[str, Any] | None:
    """What decides which trips a run of ``scenario`` replays, for cache keys: the network
    file's name and SHA-256, ``max_snap_m`` and the rule's source; None when the scenario has
    no network file or no trace demand (its model counts the pickups in the regions)."""
    path = getattr(getattr(scenario, "network", None), "path", None)
    max_snap_m = getattr(getattr(scenario, "demand", None), "max_snap_m", None)
    if path is None or max_snap_m is None:
        return None
    return {
        "network": Path(path).name,
        "network_sha256": sha256_of(path),
        "max_snap_m": float(max_snap_m),
        "rule": _rule_source(),
    }


@dataclass(frozen=True)
class ReplayArea:
    """The network a run replays trips on, and the rule's parameters."""

    geo: Any  # rhcsumo.network.geo.GeoNetwork
    key: dict[str, Any]

    def describe(self) -> dict[str, Any]:
        """How a model learned on it was learned: what its file records."""
        return {
            "replayable": True,
            "network": self.key["network"],
            "network_sha256": self.key["network_sha256"],
            "network_lonlat_bbox": [round(v, 6) for v in self.geo.lonlat_bbox],
            "max_snap_m": self.key["max_snap_m"],
        }


def replay_area(scenario: Any) -> ReplayArea | None:
    """The scenario's replay area, or None (see :func:`replay_key`); a network without a
    geo-projection is a NetworkError, as in a run."""
    key = replay_key(scenario)
    if key is None:
        return None
    from rhcsumo.network.geo import GeoNetwork
    from rhcsumo.network.road import load_network

    return ReplayArea(GeoNetwork(load_network(scenario.network.path)), key)


def _day_length_s(date: str) -> int:
    following = str(np.datetime64(date, "D") + 1)
    return local_midnight(following) - local_midnight(date)


def replay_day(trips: pd.DataFrame, area: ReplayArea, date: str) -> dict[str, Any]:
    """One day's replayed requests, as a run of that whole day builds them (over the span of
    the day's trips, which gives the same requests without the warning a run gives for a
    window only partly inside the traces): pickup time (the run's clock), origin and
    destination edge indices, ``dropoff_outside``, the drop-off's Unix time, and the
    builder's counts."""
    geo = area.geo
    net = geo.network
    midnight, length = local_midnight(date), _day_length_s(date)
    times = trips["pickup_time"].to_numpy() - midnight
    times = times[(times >= 0) & (times < length)]
    if times.size == 0:  # no trip that day: nothing to replay
        empty = np.zeros(0, dtype=np.int64)
        return {
            "time_s": np.zeros(0),
            "origin": empty,
            "destination": empty,
            "dropoff_outside": np.zeros(0, dtype=bool),
            "dropoff_time": empty,
            "counts": dict.fromkeys(_COUNTS, 0),
        }
    # the regions are applied afterwards: the cache is per network, not per partition
    no_regions = np.zeros(len(net.edge_ids), dtype=np.int64)
    window = trace_requests(
        trips, geo, no_regions, date, int(times.min()), int(times.max()) + 1, area.key["max_snap_m"]
    )
    frame = window.requests
    edges = pd.Index(net.edge_ids)
    ends = trips[["taxi", "pickup_time", "dropoff_time"]].assign(taxi=trips["taxi"].astype(str))
    keys = pd.DataFrame(
        {
            "taxi": frame["trace_taxi"].astype(str),
            "pickup_time": np.round(frame["time_s"].to_numpy()).astype(np.int64) + midnight,
        }
    )
    matched = keys.merge(ends, on=["taxi", "pickup_time"], how="left", validate="one_to_one")
    return {
        "time_s": frame["time_s"].to_numpy(dtype=float),
        "origin": edges.get_indexer(frame["origin_edge"]).astype(np.int64),
        "destination": edges.get_indexer(frame["destination_edge"]).astype(np.int64),
        "dropoff_outside": frame["dropoff_outside"].to_numpy(dtype=bool),
        "dropoff_time": matched["dropoff_time"].to_numpy(dtype=np.int64),
        "counts": {k: int(window.counts.get(k, 0)) for k in _COUNTS},
    }


def _cache_folder(cache_dir: Path | None, traces_key: dict[str, Any], area: ReplayArea) -> Any:
    if cache_dir is None:
        return None
    text = json.dumps({**traces_key, **area.key, "v": REPLAY_CACHE_VERSION}, sort_keys=True)
    return Path(cache_dir) / f"replayed-{hashlib.sha256(text.encode()).hexdigest()[:16]}"


def _read_day(path: Path) -> dict[str, Any] | None:
    try:
        with path.open("rb") as handle, np.load(handle, allow_pickle=False) as data:
            day = {k: data[k] for k in ("time_s", "origin", "destination", "dropoff_time")}
            day["dropoff_outside"] = data["dropoff_outside"].astype(bool)
            day["counts"] = json.loads(str(data["counts"]))
        return day
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def _write_day(path: Path, day: dict[str, Any]) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        arrays = {k: v for k, v in day.items() if k != "counts"}
        np.savez_compressed(tmp, counts=np.array(json.dumps(day["counts"])), **arrays)
        tmp.replace(path)
    except OSError as exc:
        log.warning("could not cache the replayed requests in %s (%s)", path, exc)


def replay_days(
    trips: pd.DataFrame,
    area: ReplayArea,
    dates: list[str],
    cache_dir: Path | None,
    traces_key: dict[str, Any],
    progress: bool = False,
) -> dict[str, dict[str, Any]]:
    """:func:`replay_day` for each date, from the cache where it has the day."""
    folder = _cache_folder(cache_dir, traces_key, area)
    out: dict[str, dict[str, Any]] = {}
    for date in tqdm(dates, desc="replaying days", unit="day", disable=not progress):
        path = folder / f"{date}.npz" if folder is not None else None
        day = _read_day(path) if path is not None and path.is_file() else None
        if day is None:
            day = replay_day(trips, area, date)
            if path is not None:
                _write_day(path, day)
        out[date] = day
    return out


def replayed_inputs(days: dict[str, dict[str, Any]], edge_region: np.ndarray) -> LearnInputs:
    """The learning inputs of the replayed requests (see the module docstring)."""
    parts: dict[str, list[np.ndarray]] = {name: [] for name in LearnInputs.__dataclass_fields__}
    for date, day in days.items():
        origin = edge_region[day["origin"]]
        replayed = origin >= 0
        destination = np.where(day["dropoff_outside"], -1, edge_region[day["destination"]])
        origin, destination = origin[replayed], destination[replayed]
        seconds = np.floor(day["time_s"][replayed]).astype(np.int64)
        local = history.local_seconds(day["dropoff_time"][replayed])
        number = np.full(seconds.size, history.day_number(date), dtype=np.int64)
        for name, values in (
            ("pickup_day", number),
            ("pickup_second", seconds),
            ("pickup_region", origin),
            ("dropoff_day", local // history.SECONDS_PER_DAY),
            ("dropoff_second", local % history.SECONDS_PER_DAY),
            ("dropoff_region", destination),
            ("trip_day", number),
            ("trip_second", seconds),
            ("trip_origin", origin),
            ("trip_destination", destination),
        ):
            parts[name].append(values)
    return LearnInputs(
        **{k: np.concatenate(v) if v else np.zeros(0, np.int64) for k, v in parts.items()}
    )


def replay_counts(days: dict[str, dict[str, Any]], edge_region: np.ndarray) -> dict[str, int]:
    """The builder's counts summed over the days, with the requests in no region and the
    replayed requests whose drop-off is outside the network."""
    total = {k: sum(day["counts"][k] for day in days.values()) for k in _COUNTS}
    outside_regions = sum(int((edge_region[d["origin"]] < 0).sum()) for d in days.values())
    total["requests_outside_regions"] = outside_regions
    total["replayed"] = total["requests"] - outside_regions
    total["replayed_dropoffs_outside_network"] = sum(
        int((d["dropoff_outside"] & (edge_region[d["origin"]] >= 0)).sum()) for d in days.values()
    )
    return total


# ----------------------------------------------------------------------------- consistency


def consistency(model: DemandModel, inputs: LearnInputs) -> dict[str, Any]:
    """r_hat against the mean over the model's own days of the counted pickups (``inputs``),
    per day type, region and t1 slot: the worst absolute gap, the worst relative gap over the
    cells with at least :data:`MIN_RATE_FOR_RELATIVE` pickups per slot on average, and the
    worst gap in standard errors of the bootstrap mean, ``sqrt(V_hat / B)`` (r_hat is the mean
    of B resample means, so it differs from the days' mean by about that much)."""
    slots = history.SECONDS_PER_DAY // model.slot_s
    out: dict[str, Any] = {}
    for t, name in enumerate(DAY_TYPES):
        days = np.array(
            sorted(history.day_number(d) for d in model.days.get(name, [])), dtype=np.int64
        )
        if days.size == 0:
            continue
        counts = daily_counts(
            inputs.pickup_day,
            inputs.pickup_second // model.slot_s,
            inputs.pickup_region,
            days,
            slots,
            model.n,
        )
        mean = counts.mean(axis=0)
        r = np.nan_to_num(model.r_mean[t])
        gap = np.abs(r - mean)
        h, j = np.unravel_index(int(np.argmax(gap)), gap.shape)
        entry: dict[str, Any] = {
            "days": int(days.size),
            "worst_abs": _cell(r, mean, h, j),
            "total_per_slot": {"model": r.sum(axis=1).tolist(), "counted": mean.sum(1).tolist()},
        }
        # the bootstrap's own Monte Carlo error: r_hat is a mean of B resample means
        se = np.sqrt(np.nan_to_num(model.r_var[t]) / model.bootstrap)
        scaled = np.divide(gap, se, out=np.where(gap > 1e-9, np.inf, 0.0), where=se > 0)
        entry["worst_se"] = float(scaled.max())
        busy = mean >= MIN_RATE_FOR_RELATIVE
        if busy.any():
            relative = np.where(busy, gap / np.where(busy, mean, 1.0), -1.0)
            h, j = np.unravel_index(int(np.argmax(relative)), relative.shape)
            entry["worst_rel"] = {**_cell(r, mean, h, j), "relative": float(relative[h, j])}
        out[name] = entry
    return {"slot_s": model.slot_s, "min_rate": MIN_RATE_FOR_RELATIVE, "day_types": out}


def _cell(r: np.ndarray, mean: np.ndarray, h: int, j: int) -> dict[str, Any]:
    return {
        "slot": int(h),
        "region": int(j),
        "model": float(r[h, j]),
        "counted": float(mean[h, j]),
        "gap": float(abs(r[h, j] - mean[h, j])),
    }


def consistency_line(check: dict[str, Any], replayable: bool) -> str:
    """The line learn-demand prints for :func:`consistency`."""
    slot_s = check["slot_s"]
    what = "the replayable requests" if replayable else "the pickups in the regions"
    unit = "requests/h" if slot_s == 3600 else f"requests per {slot_s} s slot"
    parts = []
    for name, entry in check["day_types"].items():
        worst = entry["worst_abs"]
        days = f"{entry['days']} day" + ("" if entry["days"] == 1 else "s")
        text = (
            f"{name}s ({days}) worst gap {worst['gap']:.2f} {unit} "
            f"(region {worst['region']} at {_slot_clock(worst['slot'], slot_s)}: "
            f"{worst['model']:.2f} against {worst['counted']:.2f})"
        )
        rel = entry.get("worst_rel")
        if rel is not None:
            text += (
                f", worst relative {rel['relative']:.1%} (region {rel['region']} at "
                f"{_slot_clock(rel['slot'], slot_s)})"
            )
        text += f", at most {entry['worst_se']:.1f} bootstrap standard errors"
        parts.append(text)
    return (
        f"consistency: r_hat against {what} of the model's own days (mean per region and slot; "
        f"relative over cells of >= {check['min_rate']:g}): " + "; ".join(parts or ["no day"])
    )


def _slot_clock(slot: int, slot_s: int) -> str:
    second = slot * slot_s
    return f"{second // 3600:02d}:{second % 3600 // 60:02d}"
