"""Matching open requests to vacant taxis (pure)."""

from __future__ import annotations

import numpy as np


def nearest_vacant(request_xy: np.ndarray, taxi_xy: np.ndarray) -> list[tuple[int, int]]:
    """Greedy nearest-taxi matching by straight-line distance.

    Requests are taken in the order given (oldest first); each takes the nearest taxi not taken by
    an earlier request in the same round. Returns ``(request_index, taxi_index)`` pairs; requests
    beyond the number of taxis stay unmatched. Ties go to the lower taxi index.
    """
    return _greedy_nearest(_distances(request_xy, taxi_xy), np.inf)


def nearest_within(
    request_xy: np.ndarray, taxi_xy: np.ndarray, radius_m: float
) -> list[tuple[int, int]]:
    """Street hails: greedy nearest-taxi matching within ``radius_m`` (straight line).

    Requests are taken in the order given (oldest first); each takes the nearest taxi at most
    ``radius_m`` away that no earlier request took in the same round. A request with no such taxi
    stays unmatched and takes none, so a later request may still take a taxi near it. Returns
    ``(request_index, taxi_index)`` pairs; ties go to the lower taxi index.
    """
    if not radius_m > 0:
        raise ValueError(f"radius_m must be > 0 (got {radius_m})")
    return _greedy_nearest(_distances(request_xy, taxi_xy), radius_m)


def _distances(request_xy: np.ndarray, taxi_xy: np.ndarray) -> np.ndarray:
    """(requests, taxis) straight-line distances."""
    request_xy = np.asarray(request_xy, dtype=float).reshape(-1, 2)
    taxi_xy = np.asarray(taxi_xy, dtype=float).reshape(-1, 2)
    return np.linalg.norm(request_xy[:, None, :] - taxi_xy[None, :, :], axis=2)


def _greedy_nearest(dist: np.ndarray, reach_m: float) -> list[tuple[int, int]]:
    """Each row in order takes its nearest free column at most ``reach_m`` away."""
    free = np.ones(dist.shape[1], dtype=bool)
    pairs: list[tuple[int, int]] = []
    for r in range(dist.shape[0]):
        if not free.any():
            break
        row = np.where(free, dist[r], np.inf)
        t = int(np.argmin(row))
        if row[t] > reach_m:
            continue
        free[t] = False
        pairs.append((r, t))
    return pairs


def in_region_first(
    request_xy: np.ndarray,
    request_region: np.ndarray,
    taxi_xy: np.ndarray,
    taxi_region: np.ndarray,
    across: bool = True,
) -> list[tuple[int, int]]:
    """The RHC's matching: each request, oldest first, takes the nearest free taxi of its own
    region (L1 distance, the LP's); the requests left then take the nearest free taxi anywhere
    (straight line) if ``across``. Returns ``(request_index, taxi_index)`` pairs."""
    request_xy = np.asarray(request_xy, dtype=float).reshape(-1, 2)
    taxi_xy = np.asarray(taxi_xy, dtype=float).reshape(-1, 2)
    free = np.ones(taxi_xy.shape[0], dtype=bool)
    pairs: list[tuple[int, int]] = []
    left: list[int] = []
    for r in range(request_xy.shape[0]):
        candidates = np.flatnonzero(free & (taxi_region == request_region[r]))
        if candidates.size == 0:
            left.append(r)
            continue
        d = np.abs(taxi_xy[candidates] - request_xy[r]).sum(axis=1)
        t = int(candidates[int(np.argmin(d))])
        free[t] = False
        pairs.append((r, t))
    if left and across and free.any():
        rest = np.flatnonzero(free)
        for r, t in nearest_vacant(request_xy[left], taxi_xy[rest]):
            pairs.append((left[r], int(rest[t])))
    return pairs
