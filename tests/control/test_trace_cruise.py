"""``trace-cruise`` with the fake plant: taxis draw a stay or a move of the learned vacant
movement, arrive and draw again, are hailed on the way, and the counts add up; the loop plans
on every matching tick only for a dispatcher that asks to."""

from __future__ import annotations

import numpy as np
import pytest

from rhcsumo.control.dispatcher import BaseDispatcher
from rhcsumo.control.trace_cruise import STEP_COLUMNS, TraceCruiseDispatcher
from rhcsumo.demand.vacant_motion import VacantMotion
from rhcsumo.sim.types import FleetSnapshot
from tests.control.test_loop import _context, _requests, _run


def _motion(dxy: list[tuple[float, float]], horizon_s: float = 60.0) -> VacantMotion:
    """Transitions at local hour 0 (the fake's clock starts at midnight), one grid cell."""
    n = len(dxy)
    return VacantMotion(
        horizon_s=horizon_s,
        cell_m=10_000.0,
        min_samples=1,
        dwell_m=50.0,
        dxy=np.array(dxy, dtype=float),
        hour=np.zeros(n, np.int64),
        cell=np.zeros(n, np.int64),
        region=np.zeros(n, np.int64),
        path_km=np.full(n, 0.3),
        duration_s=np.full(n, horizon_s),
        grid_origin=(-100.0, -100.0),
        grid_shape=(1, 1),
        n_regions=2,
        counts={"transitions": n},
    )


def test_a_taxi_moves_as_drawn_draws_again_on_arrival_and_stays_for_the_horizon():
    taxis, starts = ["a"], ["e0"]
    dispatcher = TraceCruiseDispatcher(_context(taxis, starts), _motion([(300.0, 0.0)]), 200.0)
    _, _, tables = _run(dispatcher, taxis, starts, _requests([]), end_s=300.0)
    steps = dispatcher.tables()["trace_cruise_steps"]
    assert list(steps.columns) == STEP_COLUMNS
    # ticks 30, 60, 90: moves of 300 m east (e3, e6, e9), each arriving at the next tick (10
    # m/s); at 120 the move would end at x = 1200, nearest edge e9, its own: a stay of 60 s,
    # so it draws again at 180, 240 and 300 (the tick at the window's end)
    assert steps["time_s"].tolist() == [30.0 * k for k in range(1, 11)]
    assert steps["draws"].tolist() == [1, 1, 1, 1, 0, 1, 0, 1, 0, 1]
    assert steps["moves"].tolist() == [1, 1, 1, 0, 0, 0, 0, 0, 0, 0]
    orders = tables["repositions"]
    assert orders["target_edge"].tolist() == ["e3", "e6", "e9"]
    assert orders["outcome"].tolist() == ["arrived"] * 3
    assert orders["km"].tolist() == pytest.approx([0.3, 0.3, 0.3])
    assert tables["taxis"]["vacant_km"].tolist() == pytest.approx([0.9])
    summary = dispatcher.summary()
    assert summary["trace_cruise_draws"] == 7
    assert summary["trace_cruise_moves_ordered"] == 3
    assert summary["trace_cruise_stays"] == 4
    assert summary["trace_cruise_stay_share"] == pytest.approx(4 / 7)
    # standing at 30 (before its first order) and from 150 on (it moved until it arrived at
    # e9 at 120): 7 of 10 vacant ticks
    assert summary["trace_cruise_parked_share"] == pytest.approx(7 / 10)
    assert summary["trace_cruise_vacant_taxi_hours"] == pytest.approx(10 * 30 / 3600)
    assert summary["trace_cruise_draws_by_pool"] == {"cell": 7, "region": 0, "hour": 0, "all": 0}
    assert summary["hails_total"] == 0 and summary["trace_cruise_model_transitions"] == 1


def test_a_stay_lasts_as_long_as_the_drawn_transition():
    # horizon 120 s, but the cab it was learned from picked up a passenger after 40 s: the taxi
    # stays until the first matching tick 40 s on (at 30, 90, 150, ...), not 120 s
    motion = _motion([(0.0, 0.0)], horizon_s=120.0)
    motion.duration_s[:] = 40.0
    dispatcher = TraceCruiseDispatcher(_context(["a"], ["e0"]), motion, 200.0)
    _run(dispatcher, ["a"], ["e0"], _requests([]), end_s=300.0)
    steps = dispatcher.tables()["trace_cruise_steps"]
    assert steps.loc[steps["draws"] > 0, "time_s"].tolist() == [30.0, 90.0, 150.0, 210.0, 270.0]
    assert steps["moves"].sum() == 0


def test_a_taxi_near_an_open_request_draws_nothing_and_is_hailed():
    taxis, starts = ["a", "b"], ["e0", "e6"]
    dispatcher = TraceCruiseDispatcher(_context(taxis, starts), _motion([(900.0, 0.0)]), 200.0)
    # r0 at e6 from 10 s: at 30 s b stands on it and is not sent away (the loop would not let
    # it be matched in the tick it is sent): it is hailed; a is sent east
    _, _, tables = _run(dispatcher, taxis, starts, _requests([(10.0, 6, 0)]), end_s=30.0)
    hails = dispatcher.tables()["hails"]
    assert hails[["time_s", "taxi", "request_id"]].values.tolist() == [[30.0, "b", "r0"]]
    steps = dispatcher.tables()["trace_cruise_steps"]
    assert steps[["draws", "moves", "near_hail"]].values.tolist() == [[1, 1, 1]]
    assert tables["repositions"]["taxi_id"].tolist() == ["a"]


def test_a_taxi_sent_away_is_hailed_on_its_way():
    taxis, starts = ["a"], ["e0"]
    dispatcher = TraceCruiseDispatcher(_context(taxis, starts), _motion([(900.0, 0.0)]), 200.0)
    requests = _requests([(45.0, 6, 0)])  # at x = 600; a passes it at 90 s
    _, recorder, tables = _run(dispatcher, taxis, starts, requests, end_s=120.0)
    assert dispatcher.tables()["hails"]["time_s"].tolist() == [90.0]
    orders = tables["repositions"]
    assert orders[["target_edge", "outcome"]].values.tolist() == [["e9", "intercepted"]]
    assert recorder.orders_refused == 0


def test_a_move_not_arrived_after_three_horizons_is_drawn_again():
    context = _context(["a"], ["e0"])
    dispatcher = TraceCruiseDispatcher(context, _motion([(900.0, 0.0)]), 200.0)

    def fleet(now_s: float) -> FleetSnapshot:  # a never leaves e0 (its order was refused)
        return FleetSnapshot(
            now_s, ("a",), np.zeros(1, np.int8), ("e0",), np.zeros((1, 2)), np.zeros(1), np.zeros(1)
        )

    sent = [len(dispatcher.plan(t, fleet(t), [])) for t in (30.0, 60.0, 180.0, 210.0)]
    assert sent == [1, 0, 0, 1]  # under way until 30 + 3 x 60 s
    assert dispatcher.summary()["trace_cruise_stale_moves"] == 1


def test_the_horizon_must_be_whole_matching_periods_and_the_model_present():
    context = _context(["a"], ["e0"])
    with pytest.raises(ValueError, match=r"move_horizon_s \(45\) must be a whole number"):
        TraceCruiseDispatcher(context, _motion([(1.0, 0.0)], 45.0), 200.0)
    with pytest.raises(ValueError, match="learns its taxis' movement from the traces"):
        TraceCruiseDispatcher(context, None, 200.0)


def test_the_loop_plans_on_every_matching_tick_only_when_asked():
    class EveryTick(BaseDispatcher):
        plan_every_match = True

        def __init__(self, context):
            super().__init__(context)
            self.plans: list[float] = []

        def plan(self, now_s, fleet, open_requests):
            self.plans.append(now_s)
            return []

    class OnT2(EveryTick):
        plan_every_match = False

    every, t2 = (cls(_context(["a"], ["e0"])) for cls in (EveryTick, OnT2))
    _, _, tables_every = _run(every, ["a"], ["e0"], _requests([]), end_s=600.0)
    _, _, tables_t2 = _run(t2, ["a"], ["e0"], _requests([]), end_s=600.0)
    assert every.plans == [30.0 * k for k in range(1, 21)]
    assert t2.plans == [30.0, 300.0]
    # the plan is measured on dispatch ticks alike: its clock restarts at 30 s and 300 s only
    assert tables_every["slots"].equals(tables_t2["slots"])
    since = tables_every["steps"]["since_plan_s"].tolist()
    assert since == tables_t2["steps"]["since_plan_s"].tolist()
    assert since.count(0.0) == 2 and max(since) == 300.0
