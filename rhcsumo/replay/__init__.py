"""The paper's own evaluation: a trace-driven replay without SUMO (``python -m rhcsumo replay``).

The controller is the SUMO loop's (:class:`rhcsumo.control.rhc.planner.RhcPlanner`, the same
forecast, bookkeeping and LP); the plant is the traces: their shifts and requests, taxis that
move geometrically (docs/paper-replay.md).

- ``day.py``: what the replay takes from one day of the traces (shifts, requests, the traces'
  own record).
- ``plant.py``: the plant: legs, traced trips, the in-region matching.
- ``run.py``: one replayed day of one method, and the traces' own record of it.
- ``batch.py``: every method on every day (and every variant of a sweep), written to a folder.
- ``report.py``: the comparison over days (means, intervals, paired changes).
- ``paper.py``: the paper's claims beside the replay's figures and the road's.
"""
