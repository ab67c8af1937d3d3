"""The order gate (pure, and in the loop with the fake plant): every order a dispatcher returns
is checked before the simulator sees it, a bad one is refused under the first reason that
applies, counted, and never sent."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rhcsumo.control.dispatcher import Assignment, Reposition
from rhcsumo.control.gate import LOGGED, OrderGate
from rhcsumo.output.summary import REFUSAL_REASONS
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot
from tests.control.test_loop import Scripted, _context, _requests, _run

TAXIS = ("a", "b", "c", "d")
STATES = (TaxiState.VACANT, TaxiState.VACANT, TaxiState.OCCUPIED, TaxiState.NOT_INSERTED)
EDGES = {"e0": 100.0, "e1": 40.0}
OPEN = {"res0", "res1"}


def _fleet(states=STATES) -> FleetSnapshot:
    n = len(TAXIS)
    return FleetSnapshot(
        0.0,
        TAXIS,
        np.array(states, np.int8),
        ("e0",) * n,
        np.zeros((n, 2)),
        np.zeros(n),
        np.zeros(n),
    )


def _gate() -> OrderGate:
    return OrderGate("probe", TAXIS, EDGES)


def test_each_reason_is_given_for_the_first_rule_an_order_breaks():
    gate = _gate()
    fleet = _fleet()
    passed = gate.check_repositions(
        10.0,
        fleet,
        [
            Reposition("a", "e0", 50.0),  # passes
            Reposition("a", "e1", 5.0),  # a second order for a
            Reposition("zz", "e0", 1.0),  # unknown taxi
            Reposition("c", "e0", 1.0),  # occupied
            Reposition("d", "e0", 1.0),  # not in service
            Reposition("b", "e9", 1.0),  # unknown edge
            Reposition("b", "e1", float("nan")),
            Reposition("b", "e1", math.inf),
            Reposition("b", "e1", 40.5),  # beyond the edge's 40 m
            Reposition("b", "e1", -1.0),
            ("b", "e1"),  # too short
            {"taxi": "b"},
            ("b", "e1", "5"),  # a position that is not a number
            ("b", "e1", True),
        ],
    )
    assert passed == [Reposition("a", "e0", 50.0)]
    assigned = gate.check_assignments(
        10.0,
        fleet,
        [
            Assignment("a", "res0"),  # a was sent this tick
            Assignment("b", "res9"),  # not open
            Assignment("b", "res0"),  # passes
            Assignment("b", "res1"),  # a second order for b
            (1, "res1"),
        ],
        OPEN,
    )
    assert assigned == [Assignment("b", "res0")]
    assert dict(gate.by_reason) == {
        "second_order": 3,
        "unknown_taxi": 1,
        "taxi_not_vacant": 2,
        "unknown_edge": 1,
        "position_not_finite": 2,
        "position_outside_edge": 2,
        "malformed": 5,
        "reservation_not_open": 1,
    }
    assert gate.refused == 17


def test_a_taxi_under_way_is_assigned_only_when_interception_is_allowed():
    gate = _gate()
    fleet = _fleet()
    gate.check_repositions(0.0, fleet, [])
    order = [Assignment("a", "res0")]
    assert gate.check_assignments(0.0, fleet, order, OPEN, under_way={"a"}) == []
    assert gate.by_reason == {"under_way": 1}
    gate.check_repositions(30.0, fleet, [])  # a new tick: a has no order yet
    assert gate.check_assignments(30.0, fleet, order, OPEN, {"a"}, intercept=True) == order
    # a new reposition of a taxi under way supersedes its order: it passes
    assert gate.check_repositions(60.0, fleet, [Reposition("a", "e1", 1.0)]) != []


def test_no_orders_and_orders_that_are_not_a_list_are_handled():
    gate = _gate()
    fleet = _fleet()
    assert gate.check_repositions(0.0, fleet, None) == []
    assert gate.check_assignments(0.0, fleet, None, OPEN) == []
    assert gate.check_repositions(0.0, fleet, 42) == []  # not iterable: one malformed order
    assert gate.check_assignments(0.0, fleet, iter([("a", "res0")]), OPEN) == [("a", "res0")]
    gate.check_repositions(30.0, fleet, [])
    assert gate.check_repositions(30.0, fleet, [["b", "e0", 5]]) == [Reposition("b", "e0", 5.0)]
    assert gate.by_reason == {"malformed": 1}
    with pytest.raises(ValueError, match="unknown refusal reason"):
        gate.refuse(0.0, None, "because")


# mostly plausible orders, so that the rules meet the near misses (a position just past the
# edge's end, a taxi that became occupied), with every kind of garbage among them
_taxi = (
    st.sampled_from(TAXIS) | st.sampled_from(TAXIS) | st.sampled_from(["zz", ""]) | st.integers()
)
_edge = st.sampled_from(list(EDGES)) | st.sampled_from(list(EDGES)) | st.sampled_from(["e9"])
_pos = (
    st.floats(-10.0, 150.0)
    | st.floats(-10.0, 150.0)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.just("x")
)
_reposition = (
    st.tuples(_taxi, _edge, _pos)
    | st.tuples(_taxi, _edge, _pos)
    | st.tuples(_taxi, _edge)
    | st.just(None)
)
_assignment = (
    st.tuples(_taxi, st.sampled_from([*OPEN, "res9"]))
    | st.tuples(_taxi, st.sampled_from([*OPEN, "res9"]))
    | st.tuples(_taxi)
)
_state = st.sampled_from([TaxiState.VACANT] * 3 + list(TaxiState))


@settings(max_examples=300, deadline=None)
@given(
    repositions=st.lists(_reposition, max_size=8),
    assignments=st.lists(_assignment, max_size=8),
    states=st.lists(_state, min_size=4, max_size=4),
    under_way=st.sets(st.sampled_from(TAXIS)),
    intercept=st.booleans(),
)
def test_what_passes_is_valid_and_every_order_is_either_passed_or_counted(
    repositions, assignments, states, under_way, intercept
):
    gate = _gate()
    fleet = _fleet(states)
    moved = gate.check_repositions(0.0, fleet, repositions)
    assigned = gate.check_assignments(0.0, fleet, assignments, OPEN, under_way, intercept)
    assert len(moved) + len(assigned) + gate.refused == len(repositions) + len(assignments)
    assert set(gate.by_reason) <= set(REFUSAL_REASONS)
    taxis = [o.taxi for o in moved] + [o.taxi for o in assigned]
    assert len(taxis) == len(set(taxis))  # one order per taxi
    for taxi in taxis:
        assert fleet.state[TAXIS.index(taxi)] == TaxiState.VACANT
    for order in moved:
        assert order.edge in EDGES and 0 <= order.pos_m <= EDGES[order.edge]
    for order in assigned:
        assert order.reservation_id in OPEN
        assert intercept or order.taxi not in under_way
    assert len({o.reservation_id for o in assigned}) == len(assigned)


class _Recording:
    """Wraps the fake plant's order calls to see what reaches it."""

    def __init__(self, sim):
        self.sent: list[tuple] = []
        dispatch, reposition = sim.dispatch, sim.reposition

        def recording_dispatch(taxi, reservation):
            self.sent.append((taxi, reservation))
            return dispatch(taxi, reservation)

        def recording_reposition(taxi, edge, pos):
            self.sent.append((taxi, edge, pos))
            return reposition(taxi, edge, pos)

        sim.dispatch, sim.reposition = recording_dispatch, recording_reposition


def test_in_the_loop_bad_orders_never_reach_the_simulator_and_are_logged(caplog, monkeypatch):
    from rhcsumo.sim import fake

    seen: list[_Recording] = []
    real_init = fake.FakeSimulator.__init__

    def init(self, *args, **kwargs):
        real_init(self, *args, **kwargs)
        seen.append(_Recording(self))

    monkeypatch.setattr(fake.FakeSimulator, "__init__", init)
    taxis, starts = ["a", "b"], ["e0", "e1"]
    d = Scripted(
        _context(taxis, starts),
        plans={
            30.0: [
                Reposition("a", "e9", float("nan")),
                Reposition("a", "e8", float("inf")),
                Reposition("ghost", "e8", 10.0),
                Reposition("b", "e8", 500.0),  # beyond its 100 m
                Reposition("b", "nowhere", 10.0),
                Reposition("b", "e8", 10.0),  # passes
            ]
        },
        matches={30.0: [("b", "r0")], 60.0: [("a", "no-such-reservation")]},
    )
    d.label = "probe"
    with caplog.at_level(logging.WARNING, logger="rhcsumo.control.gate"):
        _, rec, tables = _run(d, taxis, starts, _requests([(10.0, 3, 4)]))
    sent = seen[0].sent
    assert sent == [("b", "e8", 10.0)]
    # a: NaN and inf positions; ghost: unknown; b: 500 m on a 100 m edge, an unknown edge; the
    # assignment of b (sent at 30 s) is a second order; no-such-reservation is not open
    assert rec.refusals == {
        "position_not_finite": 2,
        "unknown_taxi": 1,
        "position_outside_edge": 1,
        "unknown_edge": 1,
        "second_order": 1,
        "reservation_not_open": 1,
    }
    assert rec.orders_refused == 7
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == LOGGED
    assert all(line.startswith("dispatcher probe: order ") for line in lines)
    assert "only the first 5 refusals are logged" in lines[-1]
    assert tables["repositions"]["taxi_id"].tolist() == ["b"]


def test_an_order_that_passes_but_the_simulator_refuses_is_counted_apart(monkeypatch):
    from rhcsumo.sim import fake

    monkeypatch.setattr(fake.FakeSimulator, "dispatch", lambda self, taxi, reservation: False)
    d = Scripted(_context(["a"], ["e0"]), matches={30.0: [("a", "r0")]})
    _, rec, _ = _run(d, ["a"], ["e0"], _requests([(10.0, 3, 4)]), end_s=30.0)
    assert rec.refusals == {"refused_by_simulator": 1}
