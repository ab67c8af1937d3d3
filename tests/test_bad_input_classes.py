"""Bad input by class (docs/errors.md, "The classes of bad input"): for each class a space of
inputs, with hypothesis where the class is a space of values, whose only outcomes are a valid
result or the project's own one-line error.

SUMO's refusals, sweeps checked before they start and faults (a run killed or its folder made
unwritable) run SUMO and are in tests/experiment/test_faults.py; the command-line table of
cases is in tests/test_cli.py.
"""

from __future__ import annotations

import copy
import json
import math
import re
import typing
import warnings
from pathlib import Path
from typing import Any

import annotated_types
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from rhcsumo.config import dispatchers, replay, scenario, sections
from rhcsumo.config.limits import MAX_RUNS, road_estimates
from rhcsumo.config.loading import MAX_YAML_VALUES, load_yaml_text, read_yaml, validate_scenario
from rhcsumo.control.rhc.instance import load_instance, make_instance, random_instance
from rhcsumo.demand.forecast import model_forecast
from rhcsumo.demand.model import DemandModel
from rhcsumo.demand.traces import load_traces
from rhcsumo.errors import (
    MAX_QUOTED,
    ConfigError,
    InstanceError,
    ModelError,
    RhcsumoError,
    clip,
)
from rhcsumo.experiment.sweep_spec import axis_values, expand
from rhcsumo.files import output_file, output_folder
from rhcsumo.sim.preflight import NOT_A_RUN, SET_BY_RHCSUMO, check_static
from tests.test_properties import VALID

FAST = settings(
    max_examples=100,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
PROJECT = Path(__file__).resolve().parents[1]
MODEL = PROJECT / "models" / "sf-north-4x4-demand.npz"


# ----------------------------------------------------------------------------- sizes


def _config_models() -> list[type[BaseModel]]:
    found = set()
    for module in (sections, dispatchers, replay, scenario):
        for value in vars(module).values():
            if (
                isinstance(value, type)
                and issubclass(value, BaseModel)
                and value.__module__ == module.__name__
            ):
                found.add(value)
    return sorted(found, key=lambda cls: cls.__name__)


# Numbers bounded elsewhere than by their field: the box is checked to lie in degrees, and a
# single rate has the same limit as a list of them (a validator of its own).
BOUNDED_ELSEWHERE = {("HistoryConfig", "area"), ("PoissonDemandConfig", "rate_per_region_per_hour")}


def test_every_number_of_the_scenario_model_has_an_upper_bound():
    unbounded = []
    for model in _config_models():
        for name, field in model.model_fields.items():
            kinds = {field.annotation, *typing.get_args(field.annotation)}
            if not kinds & {int, float} or (model.__name__, name) in BOUNDED_ELSEWHERE:
                continue
            if not any(
                isinstance(m, annotated_types.Le | annotated_types.Lt) for m in field.metadata
            ):
                unbounded.append(f"{model.__name__}.{name}")
    assert unbounded == []


def _numbers(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    children = node.items() if isinstance(node, dict) else enumerate(node)
    out = []
    for key, value in children:
        if isinstance(value, bool):
            continue
        if isinstance(value, int | float):
            out.append((*prefix, key))
        elif isinstance(value, dict | list):
            out.extend(_numbers(value, (*prefix, key)))
    return out


NUMBERS = _numbers(VALID)
HUGE = st.sampled_from([1e15, 2.0**62, 10**18, 1e300, -1e300, math.inf, -math.inf, math.nan])


@FAST
@given(path=st.sampled_from(NUMBERS), value=HUGE)
def test_a_huge_or_non_finite_number_anywhere_is_refused_naming_its_key(
    tmp_path: Path, path: tuple[Any, ...], value: float
):
    data = copy.deepcopy(VALID)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as info:
        validate_scenario(data, "s.yaml", tmp_path)
    message = str(info.value)
    assert "\n" not in message and len(message) < 600
    named = str(path[-1]) if isinstance(path[-1], str) else str(path[-2])
    assert named in message, message


@FAST
@given(
    end_s=st.floats(1, 40 * 86_400),
    step=st.floats(0.001, 10),
    fleet=st.integers(1, 100_000),
    rate=st.floats(0, 100_000),
    grid=st.integers(1, 50),
    horizon=st.integers(1, 24),
    background=st.floats(0, 100),
)
def test_a_valid_scenario_never_builds_more_than_the_limits(
    tmp_path: Path, end_s, step, fleet, rate, grid, horizon, background
):
    data = copy.deepcopy(VALID)
    data["simulation"].update(end_s=end_s, step_length_s=step)
    data["dispatch"] = {"period_s": 300, "matching_period_s": 30}
    data["fleet"]["size"] = fleet
    data["regions"]["grid"] = [grid, grid]
    data["demand"]["rate_per_region_per_hour"] = rate
    data["background"]["scale"] = background
    data["dispatchers"][2]["horizon_steps"] = horizon
    try:
        valid = validate_scenario(data, "s.yaml", tmp_path)
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 600
        return
    assert all(not e.exceeded for e in road_estimates(valid))


@FAST
@given(
    start=st.floats(-1e15, 1e15) | st.integers(-(10**15), 10**15),
    stop=st.floats(-1e15, 1e15) | st.integers(-(10**15), 10**15),
    step=st.floats(-1e6, 1e6) | st.integers(-(10**6), 10**6) | st.none(),
    num=st.integers(-5, 10**9) | st.none(),
)
def test_a_sweep_range_is_its_values_or_one_error_never_a_huge_list(start, stop, step, num):
    spec: dict[str, Any] = {"start": start, "stop": stop}
    if num is not None:
        spec["num"] = num
    elif step is not None:
        spec["step"] = step
    try:
        values = axis_values("simulation.seed", spec, "s.yaml")
    except ConfigError as exc:
        assert str(exc).startswith("s.yaml: axes.simulation.seed: ")
        return
    assert 1 <= len(values) <= MAX_RUNS


def test_axes_whose_product_is_too_many_runs_are_refused_before_any_is_made():
    axes = {"simulation.seed": {"start": 0, "stop": 200}, "fleet.size": {"start": 1, "stop": 200}}
    with pytest.raises(ConfigError, match=r"s.yaml: the axes together: 39,800 runs, more than"):
        expand(copy.deepcopy(VALID), axes, "product", "s.yaml")


# ----------------------------------------------------------------------------- YAML


@FAST
@given(value=st.floats(allow_nan=False, allow_infinity=False) | st.integers(-(10**30), 10**30))
def test_a_number_written_as_python_or_c_would_reads_as_that_number(value):
    for text in {repr(value), str(value), f"{value:e}" if isinstance(value, float) else str(value)}:
        got = load_yaml_text(f"a: {text}")["a"]
        assert isinstance(got, int | float) and not isinstance(got, bool), text
        assert got == value or math.isclose(got, value, rel_tol=1e-6), (text, got)


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1e3", 1000.0),
        ("1E3", 1000.0),
        ("-2.5e-3", -0.0025),
        ("010", 10),  # YAML 1.1 reads 8
        ("0x10", 16),
        ("1_000", 1000),
        ("17:00", "17:00"),  # YAML 1.1 reads 1020
        ("no", "no"),  # YAML 1.1 reads false
        ("on", "on"),
        ("true", True),
        ("2008-05-20", __import__("datetime").date(2008, 5, 20)),
        ("2008-13-01", "2008-13-01"),
    ],
)
def test_scalars_mean_what_they_say(text, value):
    assert load_yaml_text(f"a: {text}")["a"] == value


@FAST
@given(
    depth=st.integers(0, 3),
    key=st.sampled_from(["end_s", "fleet", "kind", "a b", "1"]),
    gap=st.integers(0, 3),
)
def test_a_key_given_twice_at_any_depth_names_both_lines(tmp_path: Path, depth, key, gap):
    indent = "  " * depth
    lines = [f"{'  ' * d}level{d}:" for d in range(depth)]
    first = len(lines) + 1
    lines.append(f"{indent}{key}: 1")
    lines += [f"{indent}other{i}: {i}" for i in range(gap)]
    lines.append(f"{indent}{key}: 2")
    second = len(lines)
    path = tmp_path / "dup.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError) as info:
        read_yaml(path)
    message = str(info.value)
    assert f"is given twice, at line {first} and at line {second}" in message, message


def test_a_merge_key_may_be_overridden_without_being_a_repeat():
    data = load_yaml_text("x: &a {p: 1, q: 2}\ny:\n  <<: *a\n  p: 3\n")
    assert data["y"] == {"p": 3, "q": 2}


@pytest.mark.parametrize("levels", [4, 6, 9])
def test_aliases_that_expand_to_a_huge_value_are_refused_with_a_short_message(
    tmp_path: Path, levels: int
):
    lines = ['a0: &a0 ["' + "x" * 200 + '"]']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    lines.append("name: x")
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n")
    expanded = 10 ** (levels - 1)
    if expanded <= MAX_YAML_VALUES // 10:
        read_yaml(path)  # small enough to be a file of aliases
        return
    with pytest.raises(ConfigError) as info:
        read_yaml(path)
    assert "holds more than 100,000 values" in str(info.value) and len(str(info.value)) < 300


def test_a_validation_error_quotes_at_most_about_a_hundred_characters(tmp_path: Path):
    data = copy.deepcopy(VALID)
    data["name"] = "x" * 100_000
    with pytest.raises(ConfigError) as info:
        validate_scenario(data, "s.yaml", tmp_path)
    assert len(str(info.value)) < 400 and "100,002 characters" in str(info.value)
    assert len(clip("y" * 5000)) <= MAX_QUOTED + 30


# ----------------------------------------------------------------------------- model files


def _as(array: np.ndarray, dtype: str | None) -> np.ndarray:
    """The array in another dtype, as a careless writer would cast it (NaN to int and all)."""
    if dtype is None:
        return array
    with np.errstate(invalid="ignore", over="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return array.astype(dtype)


_MODEL = dict(np.load(MODEL))
_ARRAY_NAMES = ["r_mean", "r_var", "r_lo", "r_hi", "dp_mean", "dp_var", "pd", "C", "C_no_trips"]
BAD_VALUES = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, -1e-3, 0.0, 0.5, 1.0, 2.0, 1e9])


@FAST
@given(
    name=st.sampled_from(_ARRAY_NAMES),
    where=st.floats(0, 1, exclude_max=True),
    value=BAD_VALUES,
    dtype=st.sampled_from([None, "complex128", "float32", "int64", "<U8", "bool"]),
)
def test_a_model_that_loads_never_fails_where_a_run_uses_it(
    tmp_path: Path, name: str, where: float, value: float, dtype: str | None
):
    arrays = {k: v.copy() for k, v in _MODEL.items()}
    target = arrays[name].astype(float)
    flat = target.reshape(-1)
    flat[int(where * flat.size)] = value
    arrays[name] = _as(target, dtype)
    path = tmp_path / "m.npz"
    np.savez(path, **arrays)
    try:
        model = DemandModel.load(path)
    except ModelError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
        return
    # what a run reads: the forecast of each day type, and the LP instance built from it
    for date in ("2008-05-20", "2008-05-24"):
        f = model_forecast(model, date)
        for array in (f.r_hat, f.r_lo, f.r_hi, f.pd, f.C):
            assert np.isfinite(array).all()
        assert (f.r_lo <= f.r_hi + 1e-9).all()
        n = f.r_hat.shape[1]
        rng = np.random.default_rng(0)
        r = f.r_hat[:2] + 1e-3  # the planner adds no demand; a positive total for the check
        make_instance(
            rng.uniform(0, 1, (3, 2)),
            rng.uniform(0, 1, (3, n, 2)),
            r,
            f.C[:1],
            np.full(2, 1.0),
            np.full(2, 0.1),
        )


def test_a_model_meta_that_contradicts_its_arrays_is_refused(tmp_path: Path):
    meta = json.loads(str(_MODEL["meta"]))
    for key, value, message in [
        ("slot_s", 7, "does not divide a day"),
        ("slot_s", 7200, "has shape"),
        ("days", {"weekday": []}, "must list weekday and weekend"),
        ("days", {"weekday": ["2008-13-01"], "weekend": []}, "not a date"),
        ("partition", {"kind": "grid"}, "its regions cannot be read"),
    ]:
        arrays = dict(_MODEL) | {"meta": np.array(json.dumps(meta | {key: value}))}
        np.savez(tmp_path / "m.npz", **arrays)
        with pytest.raises(ModelError, match=message):
            DemandModel.load(tmp_path / "m.npz")


# ----------------------------------------------------------------------------- solve instances

_INSTANCE_ARRAYS = ["P0", "W", "r", "C", "alpha", "beta", "R1", "R2", "Rtilde"]


@FAST
@given(
    name=st.sampled_from(_INSTANCE_ARRAYS),
    where=st.floats(0, 1, exclude_max=True),
    value=BAD_VALUES | st.just(1e13),
    dtype=st.sampled_from([None, "complex128", "<U8", "int8"]),
    T=st.integers(1, 3),
)
def test_an_instance_that_loads_is_one_the_lp_accepts(
    tmp_path: Path, name: str, where: float, value: float, dtype: str | None, T: int
):
    base = random_instance(np.random.default_rng(1), 4, 3, T, robust=True)
    arrays = {k: np.asarray(getattr(base, k), dtype=float).copy() for k in _INSTANCE_ARRAYS}
    target = arrays[name]
    if target.size:
        target.reshape(-1)[int(where * target.size)] = value
    arrays[name] = _as(target, dtype)
    path = tmp_path / "i.npz"
    np.savez(path, **arrays)
    try:
        instance = load_instance(path)
    except InstanceError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
        return
    lo, hi = instance.targets()
    assert np.isfinite(lo).all() and np.isfinite(hi).all() and (instance.alpha >= 0).all()
    assert np.allclose(instance.C.sum(axis=2), 1) and (instance.C >= 0).all()


def test_one_step_without_c_loads_as_the_docs_say(tmp_path: Path):
    path = tmp_path / "t1.npz"
    np.savez(path, P0=np.zeros((2, 2)), W=np.ones((2, 2, 2)), r=[[1, 1]], alpha=[2], beta=[0.1])
    assert load_instance(path).C.shape == (0, 2, 2)


# ----------------------------------------------------------------------------- traces

DAY = 1211266800  # 2008-05-20 00:00 PDT
MISTAKES = {
    "time_in_milliseconds": lambda lat, lon, occ, t: f"{lat} {lon} {occ} {t * 1000}",
    "time_out_of_range": lambda lat, lon, occ, t: f"{lat} {lon} {occ} {t + 3_000_000_000}",
    "swapped_lat_lon": lambda lat, lon, occ, t: f"{lon} {lat} {occ} {t}",
    "header": lambda lat, lon, occ, t: "lat lon occupancy time",
    "blank": lambda lat, lon, occ, t: "   ",
    "occupancy": lambda lat, lon, occ, t: f"{lat} {lon} 7 {t}",
    "comma_separated": lambda lat, lon, occ, t: f"{lat},{lon},{occ},{t}",
    "time_not_integer": lambda lat, lon, occ, t: f"{lat} {lon} {occ} {t}.0",
    "not_a_number": lambda lat, lon, occ, t: f"{lat} {lon} {occ} 0x{t:x}",
}


@FAST
@given(
    kinds=st.lists(st.sampled_from(sorted(MISTAKES)), min_size=1, max_size=12),
    good=st.integers(1, 8),
)
def test_each_unit_or_order_mistake_is_counted_as_its_kind(tmp_path: Path, kinds, good: int):
    folder = tmp_path / "t"
    folder.mkdir(exist_ok=True)
    lines = [f"37.78 -122.41 0 {DAY + 60 * i}" for i in range(good)]
    for j, kind in enumerate(kinds):
        lines.append(MISTAKES[kind](37.7, -122.4, 1, DAY + 60 * (good + j)))
    (folder / "new_x.txt").write_text("\n".join(lines) + "\n")
    report = load_traces(folder).report
    expected = {kind: kinds.count(kind) for kind in MISTAKES}
    assert {kind: report.bad[kind] for kind in MISTAKES} == expected
    assert report.records == good and report.records + report.rejected == len(lines)
    line = report.unused_line()
    assert line is not None and all(f"{k} {v:,}" in line for k, v in expected.items() if v)


# ----------------------------------------------------------------------------- paths


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda t: (t / "f").write_text("x") and t / "f", "is a file; give a folder"),
        (lambda t: (t / "f").write_text("x") and t / "f" / "sub" / "x", "which is a file"),
        (lambda t: t / ("n" * 300), "longer than the file system allows"),
        (lambda t: Path(str(t) + "/a\0b"), "NUL character"),
    ],
)
def test_an_output_folder_that_cannot_be_one_is_one_line_naming_the_key(tmp_path, make, message):
    path = make(tmp_path)
    for create in (False, True):
        with pytest.raises(ConfigError, match=message) as info:
            output_folder(path, "output.folder", create=create)
        assert str(info.value).startswith("output.folder ") and "\n" not in str(info.value)


def test_an_unwritable_output_folder_is_refused(tmp_path: Path, monkeypatch):
    def refuse(self, data):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "write_bytes", refuse)  # root ignores chmod; CI runs as root
    with pytest.raises(ConfigError, match=r"cannot create or write the folder \(Permission"):
        output_folder(tmp_path / "out", "output.folder")


def test_an_output_file_that_is_a_folder_is_refused(tmp_path: Path):
    with pytest.raises(ConfigError, match=r"--out .*: is a folder; give a file name"):
        output_file(tmp_path, "--out")
    with pytest.raises(ConfigError, match="does not exist"):
        output_file(tmp_path / "no" / "x.npz", "--out")
    assert output_file(tmp_path / "x.npz", "--out") == tmp_path / "x.npz"


# ----------------------------------------------------------------------------- SUMO's refusals


@pytest.mark.parametrize("option", sorted({*SET_BY_RHCSUMO, *NOT_A_RUN}))
def test_options_rhcsumo_sets_or_that_stop_sumo_are_refused_by_name(option: str):
    for items in ([option, "1"], [f"{option}=1"]):
        with pytest.raises(ConfigError, match=re.escape(f"simulation.sumo_options: {option} ")):
            check_static(items, gui=False)


def test_gui_without_a_display_is_refused(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ConfigError, match=r"simulation\.gui: true needs a display"):
        check_static([], gui=True)
    monkeypatch.setenv("DISPLAY", ":0")
    check_static([], gui=True)


def test_every_error_class_is_one_line_in_the_cli(tmp_path: Path):
    # the root of the family, raised with a long multi-line text, prints as one line
    from rhcsumo.cli import _one_line

    assert "\n" not in _one_line(RhcsumoError("a\nb\n  c"))


def test_two_overrides_of_one_key_are_refused(tmp_path: Path):
    from rhcsumo.config.loading import load_scenario

    scenario = PROJECT / "scenarios" / "grid-smoke.yaml"
    with pytest.raises(ConfigError, match="set the same key"):
        load_scenario(scenario, ["fleet.size=10", "fleet.size=20"])
    assert load_scenario(scenario, ["fleet.size=10", "fleet.placement=uniform"]).fleet.size == 10
