"""Greedy nearest-vacant-taxi matching, central (``nearest``) and within a radius (``cruise``)."""

from __future__ import annotations

import numpy as np
import pytest

from rhcsumo.control.matching import nearest_vacant, nearest_within


def test_nearest_vacant_is_greedy_in_request_order() -> None:
    taxis = np.array([[0.0, 0.0], [10.0, 0.0], [100.0, 0.0]])
    requests = np.array([[9.0, 0.0], [8.0, 0.0], [1.0, 0.0], [50.0, 0.0]])
    # request 0 takes taxi 1, request 1 then the nearest free (taxi 0), request 2 taxi 2
    assert nearest_vacant(requests, taxis) == [(0, 1), (1, 0), (2, 2)]
    assert nearest_vacant(requests, np.empty((0, 2))) == []


def test_nearest_within_hails_only_taxis_in_reach() -> None:
    taxis = np.array([[0.0, 0.0], [300.0, 0.0]])
    # r0 (x=550): taxi 1 is 250 m away, out of reach: r0 waits and leaves taxi 1 free;
    # r1 (x=350) takes taxi 1 (50 m), r2 (x=120) taxi 0 (120 m); r3 (x=10) finds both taken
    requests = np.array([[550.0, 0.0], [350.0, 0.0], [120.0, 0.0], [10.0, 0.0]])
    assert nearest_within(requests, taxis, 200.0) == [(1, 1), (2, 0)]
    # the central matching gives every request a taxi, however far
    assert nearest_vacant(requests, taxis) == [(0, 1), (1, 0)]


def test_nearest_within_counts_the_radius_in_and_refuses_no_radius() -> None:
    taxis = np.array([[0.0, 0.0], [0.0, 200.0]])
    # straight line: (120, 160) is 200 m from taxi 0 and sqrt(120^2 + 40^2) = 126.5 m from
    # taxi 1, which is nearer; (120, -160) is exactly 200 m from taxi 0, and in reach
    assert nearest_within(np.array([[120.0, 160.0]]), taxis, 200.0) == [(0, 1)]
    assert nearest_within(np.array([[120.0, -160.0]]), taxis, 200.0) == [(0, 0)]
    assert nearest_within(np.array([[120.0, -160.1]]), taxis, 200.0) == []
    assert nearest_within(np.empty((0, 2)), taxis, 200.0) == []
    assert nearest_within(np.array([[0.0, 0.0]]), np.empty((0, 2)), 200.0) == []
    for radius in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="radius_m must be > 0"):
            nearest_within(np.array([[0.0, 0.0]]), taxis, radius)


def test_nearest_within_an_unbounded_radius_is_the_central_matching() -> None:
    rng = np.random.default_rng(5)
    for n_requests, n_taxis in [(5, 12), (12, 5), (30, 30)]:
        requests = rng.uniform(0, 1000, (n_requests, 2))
        taxis = rng.uniform(0, 1000, (n_taxis, 2))
        assert nearest_within(requests, taxis, 1e9) == nearest_vacant(requests, taxis)
