"""The order gate: every order a dispatcher returns is checked before the simulator sees it (pure).

A dispatcher, built in or a user's own (``kind: custom``), hands the loop
:class:`~rhcsumo.control.dispatcher.Reposition` orders from ``plan`` and
:class:`~rhcsumo.control.dispatcher.Assignment` orders from ``match``. The loop passes both
through the gate on every matching tick: ``plan``'s repositions
(:meth:`OrderGate.check_repositions`) before ``match`` is asked, so that it is offered only
the taxis that really move, then ``match``'s assignments
(:meth:`OrderGate.check_assignments`). An order is refused, never sent, and counted under
the first reason that applies:

- ``malformed``: not a (taxi, reservation) or (taxi, edge, position), as a tuple or a list, of
  two strings, or of two strings and a number;
- ``unknown_taxi``: not a taxi of the run's fleet;
- ``second_order``: the taxi already has an order this tick (one order per taxi per tick);
- ``taxi_not_vacant``: the taxi is not vacant at this tick (occupied, driving to a pickup, not
  in service);
- ``under_way``: an assignment of a taxi driving to a station, unless interception is allowed
  (``dispatch.intercept_repositioning``). A new reposition of such a taxi is allowed: it
  supersedes the old one;
- ``unknown_edge``: not a taxi-usable edge of the run's network (non-internal, allows vClass
  ``taxi``, at least 20 m long: :func:`rhcsumo.network.road.load_network`);
- ``position_not_finite`` / ``position_outside_edge``: a position that is NaN or infinite, or
  outside 0 .. the edge's length;
- ``reservation_not_open``: not a reservation open at this tick (unknown, already assigned,
  picked up, abandoned, or given to another taxi earlier in the tick).

The simulator may still refuse an order that passed (SUMO finds no route, for example): the loop
counts that as ``refused_by_simulator``. :attr:`OrderGate.by_reason` holds the counts
(``orders_refused_by_reason`` in ``summary.json``; ``orders_refused`` is their total) and the
first :data:`LOGGED` refusals go to ``run.log`` with the dispatcher's name.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from numbers import Real
from typing import Any

from rhcsumo.control.dispatcher import Assignment, Reposition
from rhcsumo.output.summary import REFUSAL_REASONS
from rhcsumo.sim.states import TaxiState
from rhcsumo.sim.types import FleetSnapshot

log = logging.getLogger(__name__)

LOGGED = 5  # refusals written to run.log; the rest are only counted


def _orders(orders: Iterable[Any] | None) -> list[Any]:
    """A dispatcher's returned orders as a list (None is no order; anything not iterable is
    one malformed order)."""
    if orders is None:
        return []
    if isinstance(orders, (str, bytes, Mapping)):
        return [orders]
    try:
        return list(orders)
    except TypeError:
        return [orders]


def _short(order: Any) -> str:
    text = repr(order)
    return text if len(text) <= 120 else text[:117] + "..."


class OrderGate:
    """Checks one dispatcher's orders (module doc). ``taxi_ids`` is the run's fleet,
    ``edge_length_m`` maps each taxi-usable edge to its length (m); ``label`` names the
    dispatcher in the log; refusals are counted into ``by_reason`` (a new Counter, or the
    recorder's)."""

    def __init__(
        self,
        label: str,
        taxi_ids: Sequence[str],
        edge_length_m: Mapping[str, float],
        by_reason: Counter[str] | None = None,
    ) -> None:
        self.label = label
        self.taxi_index = {taxi: i for i, taxi in enumerate(taxi_ids)}
        self.edge_length_m = dict(edge_length_m)
        self.by_reason: Counter[str] = Counter() if by_reason is None else by_reason
        self._ordered: set[str] = set()  # the taxis with an order this tick

    @property
    def refused(self) -> int:
        return sum(self.by_reason.values())

    def refuse(self, now_s: float, order: Any, reason: str) -> None:
        """Count ``order`` as refused for ``reason`` (one of ``REFUSAL_REASONS``)."""
        if reason not in REFUSAL_REASONS:
            raise ValueError(f"unknown refusal reason {reason!r}")
        if self.refused < LOGGED:
            log.warning(
                "dispatcher %s: order %s at %.0f s refused: %s%s",
                self.label,
                _short(order),
                now_s,
                reason,
                f" (only the first {LOGGED} refusals are logged)"
                if self.refused == LOGGED - 1
                else "",
            )
        self.by_reason[reason] += 1

    def check_repositions(
        self, now_s: float, fleet: FleetSnapshot, repositions: Iterable[Any] | None
    ) -> list[Reposition]:
        """The repositions of ``plan`` that pass, in their order; this starts a tick.
        ``fleet`` is the tick's snapshot (in the order of the gate's ``taxi_ids``)."""
        self._ordered: set[str] = set()
        passed: list[Reposition] = []
        for order in _orders(repositions):
            reason = self._taxi(order, 3, fleet) or self._target(order)
            if reason:
                self.refuse(now_s, order, reason)
                continue
            self._ordered.add(order[0])
            passed.append(Reposition(order[0], order[1], float(order[2])))
        return passed

    def check_assignments(
        self,
        now_s: float,
        fleet: FleetSnapshot,
        assignments: Iterable[Any] | None,
        open_reservations: Iterable[str],
        under_way: Iterable[str] = (),
        intercept: bool = False,
    ) -> list[Assignment]:
        """The assignments of ``match`` that pass, in their order, after the tick's
        repositions: ``open_reservations`` are the reservation ids open at this tick,
        ``under_way`` the taxis driving to a station of an earlier order."""
        open_now = set(open_reservations)
        going = set() if intercept else set(under_way)
        passed: list[Assignment] = []
        for order in _orders(assignments):
            reason = self._taxi(order, 2, fleet)
            if not reason and order[0] in going:
                reason = "under_way"
            if not reason and order[1] not in open_now:
                reason = "reservation_not_open"
            if reason:
                self.refuse(now_s, order, reason)
                continue
            self._ordered.add(order[0])
            open_now.discard(order[1])
            passed.append(Assignment(order[0], order[1]))
        return passed

    def _taxi(self, order: Any, size: int, fleet: FleetSnapshot) -> str:
        """The reason to refuse ``order`` for its shape or its taxi ('' if none)."""
        if not isinstance(order, (tuple, list)) or len(order) != size:
            return "malformed"
        if not all(isinstance(part, str) for part in order[:2]):
            return "malformed"
        if size == 3 and (isinstance(order[2], bool) or not isinstance(order[2], Real)):
            return "malformed"
        i = self.taxi_index.get(order[0])
        if i is None:
            return "unknown_taxi"
        if order[0] in self._ordered:
            return "second_order"
        if fleet.state[i] != TaxiState.VACANT:
            return "taxi_not_vacant"
        return ""

    def _target(self, order: tuple[str, str, float]) -> str:
        length = self.edge_length_m.get(order[1])
        if length is None:
            return "unknown_edge"
        pos = float(order[2])
        if not math.isfinite(pos):
            return "position_not_finite"
        if not 0.0 <= pos <= length:
            return "position_outside_edge"
        return ""
