"""The loop's one clock: the SUMO step, the matching period and the dispatch period t2.

Three periods, named by what they are, and validated once in the scenario
(:class:`rhcsumo.config.scenario.Scenario`): the matching period is a whole number of simulation
steps, and t2 a whole number of matching periods. After every simulation step the clock says
which ticks fall on it:

- ``slot``: the first step of a dispatch slot [begin + k t2, begin + (k+1) t2): the slot's
  vacant taxis are counted (``slots.parquet``);
- ``match``: a matching tick, every ``matching_period_s`` from begin (the first one after the
  first period): open requests are matched;
- ``plan``: the first matching tick at or after the start of a dispatch slot, before the
  window's end: the dispatcher plans (the paper's "every t2");
- ``progress``: every ``progress_interval_s``: memory and progress are recorded.
"""

from __future__ import annotations

from dataclasses import dataclass

_EPS = 1e-6


@dataclass(frozen=True)
class Ticks:
    """What happens at one step; ``slot`` is the index of the slot that starts, else None."""

    slot: int | None
    match: bool
    plan: bool
    progress: bool

    @property
    def any(self) -> bool:
        """Whether anything happens at this step (then the loop reads every taxi)."""
        return self.slot is not None or self.match or self.plan or self.progress


class Clock:
    """Which ticks fall on each simulation step of a run from ``begin_s`` to ``end_s``."""

    def __init__(
        self,
        begin_s: float,
        end_s: float,
        step_length_s: float,
        matching_period_s: float,
        dispatch_period_s: float,
        progress_interval_s: float,
    ) -> None:
        self.begin_s = begin_s
        self.end_s = end_s
        self.step_length_s = step_length_s
        self.matching_period_s = matching_period_s
        self.dispatch_period_s = dispatch_period_s
        self.progress_interval_s = progress_interval_s
        self._next_match = begin_s + matching_period_s
        self._next_slot = begin_s
        self._next_plan = begin_s
        self._next_progress = begin_s + progress_interval_s
        self._slots = 0

    def running(self, now_s: float) -> bool:
        """Whether another step is due before the end."""
        return now_s < self.end_s - _EPS

    def slot_start_s(self, slot: int) -> float:
        return self.begin_s + slot * self.dispatch_period_s

    def ticks(self, now_s: float) -> Ticks:
        """The ticks of the step that has just reached ``now_s`` (call once per step)."""
        slot = None
        if now_s >= self._next_slot - _EPS and self._next_slot < self.end_s - _EPS:
            slot = self._slots
            self._slots += 1
            self._next_slot += self.dispatch_period_s
        match = now_s >= self._next_match - _EPS
        if match:
            self._next_match += self.matching_period_s
        # no plan at the window's end: its orders could never be carried out
        plan = match and now_s >= self._next_plan - _EPS and self.running(now_s)
        if plan:
            while self._next_plan <= now_s + _EPS:
                self._next_plan += self.dispatch_period_s
        progress = now_s >= self._next_progress - _EPS
        if progress:
            self._next_progress += self.progress_interval_s
        return Ticks(slot=slot, match=match, plan=plan, progress=progress)
