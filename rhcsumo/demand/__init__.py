"""Demand (stage 3): the cabspotting traces (:mod:`~rhcsumo.demand.traces`) and the tables made
from them (:mod:`~rhcsumo.demand.history`), the learned bootstrap model
(:mod:`~rhcsumo.demand.model`, learned by :mod:`~rhcsumo.demand.learning` on the days of
:mod:`~rhcsumo.demand.days`, from the requests a run replays, :mod:`~rhcsumo.demand.replayable`,
with its outputs in :mod:`~rhcsumo.demand.learning_report`), the request sources of a run (trace
replay and model draws in :mod:`~rhcsumo.demand.replay`, Poisson in
:mod:`~rhcsumo.demand.synthetic`), background traffic (:mod:`~rhcsumo.demand.background`,
weighted to where the cabs drove by :mod:`~rhcsumo.demand.background_weights`),
trace-cruise's vacant motion (:mod:`~rhcsumo.demand.vacant_motion`) and the forecast the
controller sees (:mod:`~rhcsumo.demand.forecast`)."""
