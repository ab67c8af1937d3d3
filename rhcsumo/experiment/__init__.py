"""Experiments (stage 7): one run (:mod:`~rhcsumo.experiment.run`, its inputs in
:mod:`~rhcsumo.experiment.inputs`, the traces' own record in
:mod:`~rhcsumo.experiment.historical`), the worker process (:mod:`~rhcsumo.experiment.worker`),
executors (:mod:`~rhcsumo.experiment.executors`), a scenario's batch of dispatchers
(:mod:`~rhcsumo.experiment.batch`), sweeps (:mod:`~rhcsumo.experiment.sweep_spec`,
:mod:`~rhcsumo.experiment.sweep`), what a run takes from the traces
(:mod:`~rhcsumo.experiment.trace_extras`) and the plant's calibration
(:mod:`~rhcsumo.experiment.calibration`)."""
