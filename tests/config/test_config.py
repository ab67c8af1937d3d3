from __future__ import annotations

from pathlib import Path

import pytest

from rhcsumo.config.loading import apply_override, load_scenario
from rhcsumo.errors import ConfigError
from tests.conftest import GRID_NET, MINIMAL, SMOKE, write_scenario


def test_smoke_scenario_loads_with_paths_relative_to_the_file() -> None:
    scenario = load_scenario(SMOKE)
    assert scenario.network.path == GRID_NET
    assert scenario.output.folder == (SMOKE.parent / "../results").resolve()
    assert scenario.regions.n == 4
    assert [d.kind for d in scenario.dispatchers] == ["nearest", "sumo-greedy"]


def test_minimal_scenario_gets_defaults(tmp_path: Path) -> None:
    scenario = load_scenario(write_scenario(tmp_path, MINIMAL))
    assert scenario.simulation.step_length_s == 1.0
    assert scenario.dispatch.period_s == 600
    assert scenario.demand.rates(4) == [60.0] * 4
    assert scenario.fleet.placement == "uniform"


def test_relative_network_path_resolves_against_the_scenario_folder(tmp_path: Path) -> None:
    (tmp_path / "nets").mkdir()
    target = tmp_path / "nets" / "g.net.xml.gz"
    target.write_bytes(GRID_NET.read_bytes())
    text = MINIMAL.replace(str(GRID_NET), "nets/g.net.xml.gz")
    assert load_scenario(write_scenario(tmp_path, text)).network.path == target


def test_generator_spec_is_accepted(tmp_path: Path) -> None:
    text = MINIMAL.replace(f"{{path: {GRID_NET}}}", "{generator: {junctions_x: 3, junctions_y: 4}}")
    scenario = load_scenario(write_scenario(tmp_path, text))
    assert scenario.network.generator is not None
    assert scenario.network.generator.junctions_y == 4


# (override or replacement, substrings the one-line error must contain)
BAD_OVERRIDES = [
    (["simulation.end_s=-5"], ["simulation.end_s", "greater than 0", "-5"]),
    (["simulation.begin_s=900"], ["simulation", "end_s must be after begin_s"]),
    (["simulation.step_length_s=0"], ["simulation.step_length_s", "greater than 0"]),
    (["simulation.seed=1.5"], ["simulation.seed", "valid integer"]),
    (["simulation.gui=maybe"], ["simulation.gui", "valid boolean"]),
    (["dispatch.beta=2"], ["dispatch.beta", "unknown key", "allowed keys: period_s"]),
    (["fleet.size=0"], ["fleet.size", ">= 1"]),
    (["fleet.size=abc"], ["fleet.size", "valid integer", "'abc'"]),
    (["fleet.placement=random"], ["fleet.placement", "'uniform'"]),
    (["fleet.placement=per-region"], ["per_region"]),
    (["demand.rate_per_region_per_hour=-1"], ["rate_per_region_per_hour", ">= 0"]),
    (["demand.rate_per_region_per_hour=[1,2,3]"], ["has 3 values", "4 regions"]),
    (["demand.destination=nowhere"], ["demand.destination", "'uniform'"]),
    (["regions.grid=[2]"], ["regions.grid", "at least 2"]),
    (["regions.grid=[0,2]"], ["regions.grid[0]", ">= 1"]),
    (["dispatchers.0.kind=rhcc"], ["unknown dispatcher kind 'rhcc'", "nearest, cruise, sumo"]),
    (["dispatchers=[]"], ["dispatchers", "at least 1"]),
    (["dispatchers=[{kind: nearest}, {kind: nearest}]"], ["names must be unique", "nearest"]),
    (["dispatchers=[{kind: none}, {kind: nearest}]"], ["names must be unique", "nearest"]),
    (["dispatchers=[{kind: cruise, hail_radius_m: 0}]"], ["hail_radius_m", "greater than 0"]),
    (["dispatchers.0.colour=red"], ["dispatchers[0].colour", "unknown key", "kind, name"]),
    (["network.path=missing.net.xml"], ["network file not found", "missing.net.xml"]),
    (["network.path=foo.txt"], [".net.xml or .net.xml.gz"]),
    (["dispatch.matching_period_s=0.5"], ["matching_period_s", "whole number of"]),
    (["dispatch.matching_period_s=45"], ["dispatch.period_s (600 s, t2)", "585 or 630"]),
    (["bogus=1"], ["bogus: unknown key", "allowed keys: name, regions, dispatch, history"]),
]


@pytest.mark.parametrize(("overrides", "expected"), BAD_OVERRIDES)
def test_bad_values_give_one_line_errors(
    tmp_path: Path, overrides: list[str], expected: list[str]
) -> None:
    path = write_scenario(tmp_path, MINIMAL)
    with pytest.raises(ConfigError) as info:
        load_scenario(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    for part in expected:
        assert part in message, message


# Bad scenario files (YAML syntax, not a mapping, missing sections, a missing file) are cases of
# the table in test_bad_input.py, through the command line.


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("dispatch.period_s", "expected KEY.PATH=VALUE"),
        ("dispatch..x=1", "empty key"),
        ("dispatchers.5.name=x", "not an index of a list of 1"),
        ("fleet.size=[1", "not valid YAML"),
    ],
)
def test_malformed_overrides(override: str, expected: str) -> None:
    with pytest.raises(ConfigError, match=expected.replace("[", r"\[")):
        apply_override({"dispatchers": [{"kind": "nearest"}]}, override)


def test_overrides_are_applied_and_validated(tmp_path: Path) -> None:
    path = write_scenario(tmp_path, MINIMAL)
    scenario = load_scenario(
        path, ["dispatch.period_s=300", "dispatchers.0.name=base", "regions.grid=[1, 3]"]
    )
    assert scenario.dispatch.period_s == 300
    assert scenario.dispatchers[0].name == "base"
    assert scenario.regions.n == 3


def test_scenario_is_frozen(tmp_path: Path) -> None:
    scenario = load_scenario(write_scenario(tmp_path, MINIMAL))
    with pytest.raises(Exception, match="frozen"):
        scenario.fleet.size = 3  # type: ignore[misc]


def test_project_defaults_point_beside_the_project() -> None:
    from rhcsumo.config.base import PROJECT_ROOT
    from rhcsumo.config.sections import DEFAULT_TRACES, HistoryConfig

    assert (PROJECT_ROOT / "pyproject.toml").is_file() and (PROJECT_ROOT / "rhcsumo").is_dir()
    assert DEFAULT_TRACES == PROJECT_ROOT.parent / "shared" / "data" / "cabspotting"
    assert HistoryConfig().cache_dir == PROJECT_ROOT / ".cache"


def test_overrides_name_dispatchers_and_refuse_ambiguous_positions(tmp_path: Path) -> None:
    text = MINIMAL.replace(
        "dispatchers: [{kind: nearest}]",
        "dispatchers: [{kind: nearest}, {kind: rhc, name: fast}, {kind: rhc}]",
    )
    path = write_scenario(tmp_path, text)
    scenario = load_scenario(path, ["dispatchers.fast.beta_per_km=2", "dispatchers.rhc.alpha_m=9"])
    assert [getattr(d, "beta_per_km", None) for d in scenario.dispatchers] == [None, 2.0, 0.005]
    assert [getattr(d, "alpha_m", None) for d in scenario.dispatchers] == [None, 3000.0, 9.0]
    with pytest.raises(ConfigError, match=r"dispatchers\.1 names a dispatcher by its position"):
        load_scenario(path, ["dispatchers.1.beta_per_km=2"])
    with pytest.raises(
        ConfigError, match=r"no dispatcher named 'slow' \(have: nearest, fast, rhc\)"
    ):
        load_scenario(path, ["dispatchers.slow.beta_per_km=2"])
    single = write_scenario(tmp_path, MINIMAL, "one.yaml")
    assert load_scenario(single, ["dispatchers.0.name=base"]).dispatchers[0].name == "base"


def test_kind_none_is_the_old_name_of_nearest_and_warns(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    text = MINIMAL.replace("[{kind: nearest}]", "[{kind: none}, {kind: none, name: mine}]")
    path = write_scenario(tmp_path, text)
    with caplog.at_level("WARNING", logger="rhcsumo.config.dispatchers"):
        scenario = load_scenario(path, ["dispatchers.nearest.name=renamed"])
    assert [(d.kind, d.name) for d in scenario.dispatchers] == [
        ("nearest", "renamed"),
        ("nearest", "mine"),
    ]
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 2 and len(set(warnings)) == 1  # one line per entry, the same line
    assert "dispatcher kind 'none' was renamed 'nearest'" in warnings[0]
    new = write_scenario(tmp_path, MINIMAL, "new.yaml")
    assert load_scenario(new).dispatchers[0].kind == "nearest"
    # the label of an old entry is its new kind: an override names it so, and the old name says
    with pytest.raises(ConfigError, match=r"kind none was renamed nearest, name it "):
        load_scenario(path, ["dispatchers.none.name=x"])
