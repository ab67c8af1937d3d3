"""The scenario: one typed, validated, frozen model loaded from YAML (stage 1 of the data flow).

- :mod:`~rhcsumo.config.base`: strict models, paths, dates and boxes;
- :mod:`~rhcsumo.config.sections`: the sections of a scenario file;
- :mod:`~rhcsumo.config.dispatchers`: the dispatcher sections, one model per kind;
- :mod:`~rhcsumo.config.scenario`: the whole scenario and its cross-section checks (the clocks);
- :mod:`~rhcsumo.config.loading`: YAML, ``--set`` overrides and one-line errors;
- :mod:`~rhcsumo.config.calibration`: a calibration file (``calibrate``).
"""

from rhcsumo.config.loading import load_history_scenario, load_scenario
from rhcsumo.config.scenario import HistoryScenario, Scenario

__all__ = ["HistoryScenario", "Scenario", "load_history_scenario", "load_scenario"]
