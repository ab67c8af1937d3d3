"""Reports (stage 8): the comparison of a scenario's dispatchers
(:mod:`~rhcsumo.report.comparison`), the run figures (:mod:`~rhcsumo.report.plots`) and the
sweep report (:mod:`~rhcsumo.report.sweep_report`, built from :mod:`~rhcsumo.report.stats`,
:mod:`~rhcsumo.report.figures` and :mod:`~rhcsumo.report.sections`), and the calibration's page
(:mod:`~rhcsumo.report.calibration`)."""
