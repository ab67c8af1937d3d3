"""Request life cycles from successive reservation polls (pure: no SUMO here).

A request is *served* once it is picked up, *delivered* once its reservation disappears after the
pickup, *abandoned* when the harness removes it after waiting too long for its pickup (assigned
to a taxi or not: ``abandoned_assigned`` says which), and *open* at the end otherwise. Times
are the simulation times of the polls that first saw each change.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rhcsumo.sim.states import ReservationState
from rhcsumo.sim.types import Reservation

_ASSIGNED_OR_PICKED_UP = int(ReservationState.ASSIGNED | ReservationState.PICKED_UP)
_PICKED_UP = int(ReservationState.PICKED_UP)


@dataclass
class RequestLife:
    reservation_id: str = ""
    seen_s: float = math.nan
    assigned_s: float = math.nan
    pickup_s: float = math.nan
    dropoff_s: float = math.nan
    abandoned_s: float = math.nan
    abandoned_assigned: bool = False


class RequestTracker:
    def __init__(self, request_ids: Iterable[str]) -> None:
        self.lives: dict[str, RequestLife] = {rid: RequestLife() for rid in request_ids}
        self._active: set[str] = set()
        self.picked_up = 0  # running counts, so that per-period records need no scan
        self.delivered = 0

    def update(self, now_s: float, reservations: list[Reservation]) -> None:
        """Fold one poll of all open reservations into the life cycles."""
        present: set[str] = set()
        for res in reservations:
            life = self.lives.get(res.person)
            if life is None:
                continue  # a person that is not one of our requests
            present.add(res.person)
            if math.isnan(life.seen_s):
                life.seen_s = now_s
                life.reservation_id = res.id
            if res.state & _ASSIGNED_OR_PICKED_UP and math.isnan(life.assigned_s):
                life.assigned_s = now_s
            if res.state & _PICKED_UP and math.isnan(life.pickup_s):
                life.pickup_s = now_s
                self.picked_up += 1
        for person in self._active - present:
            life = self.lives[person]
            if not math.isnan(life.pickup_s) and math.isnan(life.dropoff_s):
                life.dropoff_s = now_s
                self.delivered += 1
        self._active = present

    def abandon(self, person: str, now_s: float, assigned: bool = False) -> None:
        self.lives[person].abandoned_s = now_s
        self.lives[person].abandoned_assigned = assigned
        self._active.discard(person)

    def table(self, requests: pd.DataFrame) -> pd.DataFrame:
        """The requests with their life-cycle times, waits and outcome, one row per request."""
        lives = [self.lives[rid] for rid in requests["request_id"]]
        out = requests.copy()
        out["reservation_id"] = [life.reservation_id for life in lives]
        for column in ("assigned_s", "pickup_s", "dropoff_s", "abandoned_s"):
            out[column] = np.array([getattr(life, column) for life in lives], dtype=float)
        out["abandoned_assigned"] = np.array([life.abandoned_assigned for life in lives], bool)
        out["wait_s"] = out["pickup_s"] - out["time_s"]
        outcome = np.full(len(out), "open", dtype=object)
        outcome[out["abandoned_s"].notna().to_numpy()] = "abandoned"
        outcome[out["pickup_s"].notna().to_numpy()] = "onboard"
        outcome[out["dropoff_s"].notna().to_numpy()] = "delivered"
        out["outcome"] = pd.Series(outcome, index=out.index, dtype="string")
        return out
