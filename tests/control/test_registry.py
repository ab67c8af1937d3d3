"""Dispatchers by kind: the registry covers every kind the scenario accepts, and a custom
dispatcher is found, built with its options, or refused with one line."""

from __future__ import annotations

import typing
from pathlib import Path

import pytest

from rhcsumo.config.dispatchers import RENAMED_KINDS, AnyDispatcherConfig
from rhcsumo.control.registry import BUILTIN, WITHOUT_SIMULATION, _builtin
from rhcsumo.errors import ConfigError
from rhcsumo.experiment.inputs import prepare_inputs
from tests.conftest import GRID_NET, MINIMAL, run_cli, write_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_every_kind_of_the_scenario_has_a_dispatcher_class():
    kinds = set()
    for cls in typing.get_args(AnyDispatcherConfig):
        kinds |= set(typing.get_args(cls.model_fields["kind"].annotation))
    assert kinds == {*BUILTIN, *WITHOUT_SIMULATION, "custom", *RENAMED_KINDS}
    assert set(RENAMED_KINDS.values()) <= set(BUILTIN) and not set(RENAMED_KINDS) & set(BUILTIN)
    for kind in BUILTIN:
        cls = _builtin(kind)
        assert callable(cls.from_config) and callable(cls.plan) and callable(cls.match)


CUSTOM = """
from rhcsumo.control.dispatcher import BaseDispatcher

class Quiet(BaseDispatcher):
    def __init__(self, context, speed=1):
        super().__init__(context)
        self.speed = speed

class NotOne:
    pass

class Parked(BaseDispatcher):
    idle_algorithm = "taxistand"
"""


def _custom(tmp_path: Path, spec: str, options: str = "{}") -> Path:
    (tmp_path / "mine.py").write_text(CUSTOM, encoding="utf-8")
    text = MINIMAL.replace(
        "dispatchers: [{kind: nearest}]",
        f"dispatchers: [{{kind: custom, name: q, class: '{spec}', options: {options}}}]",
    )
    return write_scenario(tmp_path, text)


def test_a_custom_dispatcher_is_built_with_its_options(tmp_path: Path):
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.control.registry import make_dispatcher

    scenario = load_scenario(_custom(tmp_path, "mine.py:Quiet", "{speed: 3}"))
    cfg = scenario.dispatchers[0]
    assert cfg.class_path == f"{tmp_path / 'mine.py'}:Quiet"  # resolved beside the scenario
    assert scenario.resolved()["dispatchers"][0]["class"] == cfg.class_path
    dispatcher = make_dispatcher(cfg, scenario, prepare_inputs(scenario, GRID_NET))
    assert type(dispatcher).__name__ == "Quiet" and dispatcher.speed == 3
    assert dispatcher.context.n_regions == 4 and dispatcher.label == "q"
    with pytest.raises(ConfigError, match=r"dispatcher q: .*could not be built with options"):
        bad = load_scenario(_custom(tmp_path, "mine.py:Quiet", "{colour: red}"))
        make_dispatcher(bad.dispatchers[0], bad, prepare_inputs(bad, GRID_NET))


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("mine.py:Nope", "has no class 'Nope'"),
        ("mine.py:NotOne", "is not a dispatcher: it has no plan or match method"),
        ("missing.py:Quiet", "no file"),
        ("no_such_package.mod:Quiet", "cannot import module 'no_such_package.mod'"),
        ("justaname", "must be 'package.module:ClassName'"),
    ],
)
def test_a_bad_custom_class_is_one_line_naming_it(tmp_path: Path, spec: str, expected: str):
    result = run_cli("validate", str(_custom(tmp_path, spec)))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "dispatchers[0].class" in lines[0] and expected in lines[0]


def test_cruise_is_built_from_its_config_and_its_taxis_circle(tmp_path: Path):
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.control.baselines import CruiseDispatcher
    from rhcsumo.control.registry import make_dispatcher

    text = MINIMAL.replace(
        "dispatchers: [{kind: nearest}]",
        "dispatchers: [{kind: nearest}, {kind: cruise, hail_radius_m: 150}]",
    )
    path = write_scenario(tmp_path, text)
    scenario = load_scenario(path)
    inputs = prepare_inputs(scenario, GRID_NET)
    nearest, cruise = (make_dispatcher(cfg, scenario, inputs) for cfg in scenario.dispatchers)
    assert isinstance(cruise, CruiseDispatcher) and cruise.label == "cruise"
    assert cruise.hail_radius_m == 150.0 and cruise.idle_algorithm == "randomCircling"
    assert nearest.idle_algorithm == "stop"
    changed = load_scenario(path, ["dispatchers.cruise.hail_radius_m=90"])
    assert changed.dispatchers[1].hail_radius_m == 90.0


def test_a_dispatcher_with_an_idle_algorithm_sumo_cannot_run_here_is_refused(tmp_path: Path):
    from rhcsumo.config.loading import load_scenario
    from rhcsumo.control.registry import make_dispatcher

    scenario = load_scenario(_custom(tmp_path, "mine.py:Parked"))
    expected = r"dispatcher q: idle_algorithm must be one of stop, randomCircling \(got 'taxistand'"
    with pytest.raises(ConfigError, match=expected):
        make_dispatcher(scenario.dispatchers[0], scenario, prepare_inputs(scenario, GRID_NET))
