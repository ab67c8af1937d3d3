"""The trace replay's plant: taxis that move geometrically in longitude/latitude (pure numpy).

A taxi drives a *leg* from where it is to a point in a straight line at ``speed_kmh``, its
length the paper's Manhattan distance: in degrees ``|dlon| + |dlat|``, in km with a degree's
length at San Francisco (:func:`rhcsumo.demand.history.manhattan_km`). Legs are of four kinds:
``dispatch`` (to a station the RHC chose), ``pickup`` (to a request in its own region),
``pickup_across`` (to a request in another region) and ``return`` (a vacant taxi outside every
region drives back to the nearest point of the regions' box, or from farther than
``return_home_beyond_km``, such as the airport, to where its last trip began). A leg cut short
(a new order, the end of the taxi's shift, the window's end) counts the part driven. A pickup
leg ends in the traced trip: the taxi is occupied for the trip's traced duration and vacant
again at its traced drop-off. Vacant taxis that are not sent anywhere wait where they are.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from rhcsumo.demand.history import KM_PER_DEG_LAT, KM_PER_DEG_LON

OFF, VACANT, TO_PICKUP, OCCUPIED = -1, 0, 1, 2
LEG_KINDS = ("dispatch", "pickup", "pickup_across", "return")
_NONE = -1
LEG_COLUMNS = [
    "taxi",
    "kind",
    "start_s",
    "end_s",
    "deg",
    "km",
    "outcome",
    "from_region",
    "to_region",
]


def leg_lengths(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(degrees, km) of the Manhattan distance between lon/lat points ``a`` and ``b``."""
    d = np.abs(np.asarray(b, dtype=float) - np.asarray(a, dtype=float)).reshape(-1, 2)
    return d.sum(axis=1), d[:, 0] * KM_PER_DEG_LON + d[:, 1] * KM_PER_DEG_LAT


class ReplayPlant:
    """``taxis`` replay taxis over regions ``region_of`` (lon/lat -> region, -1 outside) whose
    box is ``box`` (lon_min, lat_min, lon_max, lat_max)."""

    def __init__(
        self, taxis: int, region_of, box, speed_kmh: float, return_home_beyond_km: float = 3.0
    ) -> None:
        self.region_of = region_of
        self.return_home_beyond_km = float(return_home_beyond_km)
        self.box = tuple(float(v) for v in box)
        self.speed_kmh = float(speed_kmh)
        self.state = np.full(taxis, OFF, dtype=np.int8)
        self.pos = np.zeros((taxis, 2))
        self.in_service = np.zeros(taxis, dtype=bool)
        self.leg = np.full(taxis, _NONE, dtype=np.int8)  # index in LEG_KINDS while under way
        self.leg_from = np.zeros((taxis, 2))
        self.leg_to = np.zeros((taxis, 2))
        self.leg_t0 = np.zeros(taxis)
        self.leg_t1 = np.zeros(taxis)
        self.busy_until = np.full(taxis, np.inf)
        self.busy_to = np.zeros((taxis, 2))
        self.job = np.full(taxis, -1, dtype=np.int64)
        self.home = np.full((taxis, 2), np.nan)  # the pickup point of the taxi's last trip
        self.legs: list[tuple] = []
        self.pickups: list[tuple[int, int, float]] = []  # (request, taxi, pickup time)

    # ------------------------------------------------------------------ the fleet
    def enter(self, taxi: int, t: float, lonlat, occupied: bool, until: float, to) -> None:
        """A shift starts: the taxi is at ``lonlat``, occupied until ``until`` (at ``to``). A
        taxi still on a trip of its previous shift goes on with it instead."""
        was_off = self.state[taxi] == OFF
        self.in_service[taxi] = True
        if not was_off:
            return
        self.home[taxi] = np.nan  # a new shift: no trip yet
        self.pos[taxi] = lonlat
        if occupied:
            self.state[taxi] = OCCUPIED
            self.busy_until[taxi] = until
            self.busy_to[taxi] = to
        else:
            self.state[taxi] = VACANT
            self._return_if_outside(taxi, t)

    def end_shift(self, taxi: int) -> None:
        """The traces' shift is over: the taxi leaves once it is vacant (:meth:`leave`)."""
        self.in_service[taxi] = False

    def leave(self, t: float) -> None:
        """Vacant taxis whose shift is over leave service (a leg under way is cut short)."""
        for taxi in np.flatnonzero(~self.in_service & (self.state == VACANT)):
            if self.leg[taxi] != _NONE:
                self._cut(taxi, t, "left service")
            self.state[taxi] = OFF

    # ------------------------------------------------------------------ time
    def positions(self, t: float) -> np.ndarray:
        """Every taxi's lon/lat at ``t`` (under way: along its leg)."""
        pos = self.pos.copy()
        moving = np.flatnonzero(self.leg != _NONE)
        if moving.size:
            pos[moving] = self._along(moving, t)
        return pos

    def advance(self, t: float) -> None:
        """Everything that happens up to ``t``, in order: legs end (a pickup starts its trip),
        trips end (the taxi is vacant at the drop-off, and drives back if that is outside)."""
        while True:
            ended = np.flatnonzero((self.leg != _NONE) & (self.leg_t1 <= t))
            dropped = np.flatnonzero((self.state == OCCUPIED) & (self.busy_until <= t))
            if not ended.size and not dropped.size:
                return
            for taxi in ended:
                self._arrive(taxi)
            for taxi in dropped:
                self.state[taxi] = VACANT
                self.pos[taxi] = self.busy_to[taxi]
                done = self.busy_until[taxi]
                self.busy_until[taxi] = np.inf
                self._return_if_outside(taxi, done)

    def finish(self, t: float) -> None:
        """The window ends: legs under way count the part driven."""
        for taxi in np.flatnonzero(self.leg != _NONE):
            self._cut(taxi, t, "under way at end")

    # ------------------------------------------------------------------ orders
    def free(self) -> np.ndarray:
        """Vacant taxis in service and not under way: those a request may be given to."""
        return np.flatnonzero((self.state == VACANT) & (self.leg == _NONE) & self.in_service)

    def send(self, taxi: int, t: float, to) -> None:
        """A dispatch order: the taxi drives to ``to`` (a station), vacant."""
        self._start(taxi, t, to, LEG_KINDS.index("dispatch"))

    def assign(
        self, taxi: int, t: float, request: int, origin, trip_s: float, dest, across: bool
    ) -> None:
        """The taxi drives to a request's origin, then its traced trip to ``dest``."""
        self.state[taxi] = TO_PICKUP
        self.job[taxi] = request
        self.busy_until[taxi] = trip_s  # the trip's duration until the pickup, then its end
        self.busy_to[taxi] = dest
        self.home[taxi] = origin
        self._start(taxi, t, origin, LEG_KINDS.index("pickup_across" if across else "pickup"))

    def under_way(self, taxi: int) -> bool:
        """Vacant and driving to a station or back into the regions."""
        return bool(self.state[taxi] == VACANT and self.leg[taxi] != _NONE)

    def stop(self, taxi: int, t: float) -> None:
        """A vacant taxi under way stops where it has got to (a new order: stay)."""
        if self.under_way(taxi):
            self._cut(taxi, t, "superseded")

    def legs_table(self) -> pd.DataFrame:
        frame = pd.DataFrame(self.legs, columns=LEG_COLUMNS)
        frame["kind"] = pd.Categorical(frame["kind"], categories=list(LEG_KINDS))
        return frame

    # ------------------------------------------------------------------ internals
    def _start(self, taxi: int, t: float, to, kind: int) -> None:
        if self.leg[taxi] != _NONE:
            self._cut(taxi, t, "superseded")
        self.leg[taxi] = kind
        self.leg_from[taxi] = self.pos[taxi]
        self.leg_to[taxi] = to
        _, km = leg_lengths(self.pos[taxi], np.asarray(to, dtype=float))
        self.leg_t0[taxi] = t
        self.leg_t1[taxi] = t + float(km[0]) / self.speed_kmh * 3600.0

    def _along(self, taxis: np.ndarray, t: float) -> np.ndarray:
        span = self.leg_t1[taxis] - self.leg_t0[taxis]
        f = np.where(
            span > 0, np.clip((t - self.leg_t0[taxis]) / np.where(span > 0, span, 1), 0, 1), 1.0
        )
        a, b = self.leg_from[taxis], self.leg_to[taxis]
        return a + f[:, None] * (b - a)

    def _record(self, taxi: int, end_s: float, to, outcome: str) -> None:
        deg, km = leg_lengths(self.leg_from[taxi], np.asarray(to, dtype=float))
        regions = self.region_of(np.vstack([self.leg_from[taxi], to]))
        self.legs.append(
            (
                int(taxi),
                LEG_KINDS[self.leg[taxi]],
                float(self.leg_t0[taxi]),
                float(end_s),
                float(deg[0]),
                float(km[0]),
                outcome,
                int(regions[0]),
                int(regions[1]),
            )
        )

    def _cut(self, taxi: int, t: float, outcome: str) -> None:
        """A leg ends before its end: the taxi is where it got to."""
        here = self._along(np.array([taxi]), t)[0]
        self._record(taxi, t, here, outcome)
        self.pos[taxi] = here
        if self.state[taxi] == TO_PICKUP:  # a pickup is never cut but at the window's end
            self.job[taxi] = -1
        self.leg[taxi] = _NONE

    def _arrive(self, taxi: int) -> None:
        t1 = float(self.leg_t1[taxi])
        kind = LEG_KINDS[self.leg[taxi]]
        self._record(taxi, t1, self.leg_to[taxi], "arrived")
        self.pos[taxi] = self.leg_to[taxi]
        self.leg[taxi] = _NONE
        if kind.startswith("pickup"):
            self.pickups.append((int(self.job[taxi]), int(taxi), t1))
            self.state[taxi] = OCCUPIED
            self.busy_until[taxi] = t1 + self.busy_until[taxi]  # it held the trip's duration
            self.job[taxi] = -1

    def _return_if_outside(self, taxi: int, t: float) -> None:
        """A vacant taxi outside every region drives back to the nearest point of the box; from
        farther than ``return_home_beyond_km`` (the airport) back to where its last trip began,
        if it had one this shift: the box's rim nearest the airport is no-demand land where
        every cab back from the airport would otherwise pile up."""
        if self.region_of(self.pos[taxi][None, :])[0] >= 0:
            return
        lon_min, lat_min, lon_max, lat_max = self.box
        lon, lat = self.pos[taxi]
        back = (min(max(lon, lon_min), lon_max), min(max(lat, lat_min), lat_max))
        if back == (lon, lat):  # in the box but in no region (a polygon partition's gap)
            return
        home = self.home[taxi]
        _, out_km = leg_lengths(self.pos[taxi], np.asarray(back))
        far = out_km[0] > self.return_home_beyond_km
        if far and np.isfinite(home).all() and self.region_of(home[None, :])[0] >= 0:
            back = tuple(home)
        self._start(taxi, t, back, LEG_KINDS.index("return"))


def match_in_regions(
    taxi_xy: np.ndarray,
    taxi_region: np.ndarray,
    req_xy: np.ndarray,
    req_region: np.ndarray,
    across: bool,
) -> list[tuple[int, int, bool]]:
    """(taxi, request, across) pairs: in each region, the nearest free taxi and open request
    (Manhattan degrees) are paired first, then the next nearest, and so on (each vacant taxi
    takes the nearest request in its region, the paper's rule); with ``across``, the requests
    left are then paired with the taxis left anywhere, nearest first. Indices are positions in
    the arrays given."""
    pairs: list[tuple[int, int, bool]] = []
    free_t = np.ones(len(taxi_xy), dtype=bool)
    free_r = np.ones(len(req_xy), dtype=bool)

    def greedy(t_idx: np.ndarray, r_idx: np.ndarray, crossed: bool) -> None:
        if not t_idx.size or not r_idx.size:
            return
        d = np.abs(taxi_xy[t_idx, None, :] - req_xy[None, r_idx, :]).sum(axis=2)
        for _ in range(min(t_idx.size, r_idx.size)):
            i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            pairs.append((int(t_idx[i]), int(r_idx[j]), crossed))
            free_t[t_idx[i]] = free_r[r_idx[j]] = False
            d[i, :] = np.inf
            d[:, j] = np.inf

    for region in np.unique(req_region):
        if region < 0:
            continue
        greedy(
            np.flatnonzero(free_t & (taxi_region == region)),
            np.flatnonzero(free_r & (req_region == region)),
            False,
        )
    if across:
        greedy(np.flatnonzero(free_t), np.flatnonzero(free_r), True)
    return pairs
