"""Inputs checked before any run starts, as far as that is possible without simulating.

``validate`` checks one scenario; ``run`` checks SUMO's options; ``sweep`` checks every run of
the sweep the way ``validate`` checks one, each distinct set of inputs once (runs that differ
only in ``simulation.seed`` or in a dispatcher's weights share their inputs), so that a region
grid that leaves regions without edges, a model that does not fit the regions or an option
SUMO refuses stops the sweep with the run it belongs to before the first run starts.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from rhcsumo.config.dispatchers import dispatcher_label
from rhcsumo.config.scenario import Scenario
from rhcsumo.control.registry import make_dispatcher
from rhcsumo.errors import ConfigError, RhcsumoError
from rhcsumo.experiment.batch import network_file_for
from rhcsumo.experiment.inputs import RunInputs, prepare_inputs
from rhcsumo.experiment.trace_extras import runnable_dispatchers
from rhcsumo.sim.preflight import check_sumo_options


def check_sumo(scenario: Scenario, network_file: Path) -> None:
    """SUMO's own refusals of ``simulation.sumo_options`` and ``gui`` (a ConfigError)."""
    sim = scenario.simulation
    check_sumo_options(sim.sumo_options, sim.gui, network_file, sim.begin_s, sim.step_length_s)


def check_scenario(scenario: Scenario, network_file: Path) -> RunInputs:
    """What ``validate`` checks of a scenario whose runnable dispatchers are given: SUMO's
    options, the inputs as a run prepares them, and each dispatcher's setup."""
    check_sumo(scenario, network_file)
    inputs = prepare_inputs(scenario, network_file)
    for cfg in scenario.dispatchers:
        if cfg.kind != "historical":  # no simulation, nothing to set up
            make_dispatcher(cfg, scenario, inputs)
    return inputs


def _digest(data: Any) -> str:
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def inputs_key(scenario: Scenario) -> str:
    """What a run's inputs depend on: the resolved scenario without its output folder, seed,
    replications and the dispatchers' parameters (only their kinds)."""
    resolved = scenario.resolved()
    for key in ("output", "replications"):
        resolved.pop(key, None)
    resolved["simulation"].pop("seed", None)
    resolved["dispatchers"] = sorted({d.kind for d in scenario.dispatchers})
    return _digest(resolved)


def check_runs(runs: Iterable[tuple[str, Scenario]], show_progress: bool = True) -> int:
    """Check every (label, scenario) run like ``validate``, each distinct inputs once and each
    distinct dispatcher once per inputs; a ConfigError that starts with the run's label on the
    first problem. Returns how many distinct inputs were prepared."""
    runs = list(runs)
    seen_inputs: dict[str, RunInputs] = {}
    seen_dispatchers: set[str] = set()
    with tempfile.TemporaryDirectory(prefix="rhcsumo-preflight-") as tmp:
        networks: dict[str, Path] = {}
        bar = tqdm(runs, desc="checking inputs", unit="run", disable=not show_progress)
        for label, scenario in bar:
            scenario, _ = runnable_dispatchers(scenario)
            if not scenario.dispatchers:
                continue  # each needs the traces, which are missing: the runs are skipped
            key = inputs_key(scenario)
            pending = [
                cfg
                for cfg in scenario.dispatchers
                if cfg.kind != "historical"
                and _digest([key, cfg.model_dump(mode="json")]) not in seen_dispatchers
            ]
            if key in seen_inputs and not pending:
                continue
            if key in seen_inputs:
                inputs = seen_inputs[key]
            else:
                inputs = _prepare(label, scenario, networks, Path(tmp))
            seen_inputs[key] = inputs
            for cfg in pending:
                try:
                    make_dispatcher(cfg, scenario, inputs)
                except RhcsumoError as exc:
                    raise ConfigError(
                        f"{label}, dispatcher {dispatcher_label(cfg)}: {exc}"
                    ) from None
                seen_dispatchers.add(_digest([key, cfg.model_dump(mode="json")]))
        bar.close()
    return len(seen_inputs)


def _prepare(label: str, scenario: Scenario, networks: dict[str, Path], tmp: Path) -> RunInputs:
    """A run's network (generated once per spec), SUMO's check and its inputs."""
    try:
        net_key = _digest(scenario.resolved()["network"])
        if net_key not in networks:
            folder = tmp / str(len(networks))
            folder.mkdir()
            networks[net_key] = network_file_for(scenario, folder)
        network_file = networks[net_key]
        check_sumo(scenario, network_file)
        return prepare_inputs(scenario, network_file)
    except RhcsumoError as exc:
        raise ConfigError(f"{label}: {exc}") from None
