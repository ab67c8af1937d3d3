"""Property-based tests of the two readers of user files: the scenario loader and the trace parser.

Whatever the input, the only outcomes are a valid result or the project's own error
(:class:`~rhcsumo.errors.RhcsumoError`): never a traceback of another kind. A valid trace load
also satisfies the documented invariants, and its rejected lines add up with its records to the
lines of the file.
"""

from __future__ import annotations

import copy
import gzip
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from rhcsumo.config.loading import load_scenario, validate_scenario
from rhcsumo.config.scenario import Scenario
from rhcsumo.demand.traces import BAD_KINDS, BAY_AREA, SAMPLES_PER_KIND, Traces, load_traces
from rhcsumo.errors import RhcsumoError, TraceError
from tests.conftest import GRID_NET

# Deterministic (the same examples every run, no flaky reruns) and no example database in the
# repository. To explore further, raise max_examples and drop derandomize for a run.
FAST = settings(
    max_examples=150,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

# A valid scenario with every section, to mutate.
VALID: dict[str, Any] = {
    "name": "t",
    "simulation": {"begin_s": 0, "end_s": 600, "step_length_s": 1.0, "seed": 3},
    "network": {"path": str(GRID_NET)},
    "regions": {"grid": [2, 2]},
    "fleet": {"size": 10, "placement": "uniform", "person_capacity": 4},
    "demand": {"kind": "poisson", "rate_per_region_per_hour": [60, 30, 0, 10], "max_wait_s": 600},
    "background": {"scale": 0, "vehicles_per_hour": 2000},
    "dispatch": {"period_s": 300, "matching_period_s": 30},
    "dispatchers": [
        {"kind": "nearest"},
        {"kind": "sumo-greedy", "routing_algorithm": "CH"},
        {"kind": "rhc", "name": "r", "horizon_steps": 2, "alpha_m": 3000, "beta_per_km": 0.005},
    ],
    "history": {"slot_s": 3600, "gap_s": 600, "cache_dir": None},
    "output": {"folder": "out"},
}

KEYS = st.sampled_from(
    [
        "name",
        "kind",
        "path",
        "size",
        "end_s",
        "begin_s",
        "grid",
        "period_s",
        "alpha_m",
        "date",
        "dispatchers",
        "demand",
        "simulation",
        "fleet",
        "geojson",
        "kmeans",
        "profile",
        "traces",
        "model",
    ]
) | st.text(max_size=8)
SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.sampled_from(["rhc", "none", "trace", "model", "poisson", "grid", "2008-05-20", "auto"])
    | st.dates().map(str)
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(KEYS, inner, max_size=5),
    max_leaves=20,
)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("properties")


def _scenario_or_own_error(path: Path) -> Scenario | None:
    try:
        scenario = load_scenario(path)
    except RhcsumoError as exc:
        assert "\n" not in str(exc), str(exc)
        event(type(exc).__name__)
        return None
    event("valid")
    return scenario


def test_the_valid_scenario_is_valid(folder: Path) -> None:
    assert isinstance(validate_scenario(copy.deepcopy(VALID), "valid", folder), Scenario)


@FAST
@given(text=st.text(max_size=300))
def test_any_text_is_a_scenario_or_a_config_error(folder: Path, text: str) -> None:
    path = folder / "text.yaml"
    path.write_text(text, encoding="utf-8")
    _scenario_or_own_error(path)


VALID_TEXT = yaml.safe_dump(VALID, sort_keys=False)


@FAST
@given(
    edits=st.lists(
        st.tuples(st.integers(0, len(VALID_TEXT)), st.integers(0, 5), st.text(max_size=6)),
        min_size=1,
        max_size=4,
    )
)
def test_edited_scenario_text_is_a_scenario_or_a_config_error(
    folder: Path, edits: list[tuple[int, int, str]]
) -> None:
    text = VALID_TEXT
    for at, cut, insert in edits:  # replace text[at:at + cut] with insert
        text = text[:at] + insert + text[at + cut :]
    path = folder / "edited.yaml"
    path.write_text(text, encoding="utf-8")
    _scenario_or_own_error(path)


@FAST
@given(data=VALUES)
def test_any_yaml_structure_is_a_scenario_or_a_config_error(folder: Path, data: Any) -> None:
    path = folder / "structure.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
    _scenario_or_own_error(path)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path into a nested structure of dicts and lists."""
    children = node.items() if isinstance(node, dict) else enumerate(node)
    out = []
    for key, value in children:
        out.append((*prefix, key))
        if isinstance(value, (dict, list)) and value:
            out.extend(_paths(value, (*prefix, key)))
    return out


PATHS = _paths(VALID)


def _mutate(data: dict[str, Any], path: tuple[Any, ...], value: Any, delete: bool) -> None:
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


@FAST
@given(
    changes=st.lists(
        st.tuples(st.sampled_from(PATHS), VALUES, st.booleans()), min_size=1, max_size=4
    )
)
def test_mutations_of_a_valid_scenario_are_valid_or_a_config_error(
    folder: Path, changes: list[tuple[tuple[Any, ...], Any, bool]]
) -> None:
    data = copy.deepcopy(VALID)
    for path, value, delete in changes:
        try:
            _mutate(data, path, value, delete)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier change removed or replaced this path
    try:
        result = validate_scenario(data, "mutant", folder)
    except RhcsumoError as exc:
        assert "\n" not in str(exc), str(exc)
        event(type(exc).__name__)
        return
    event("valid")
    assert isinstance(result, Scenario)
    # a valid mutant round-trips: what a run folder records loads again as the same scenario
    assert validate_scenario(result.resolved(), "resolved", folder) == result


# ----------------------------------------------------------------------------- traces

TIME0 = 1211266800  # 2008-05-20 00:00 PDT
NUMBER_NOISE = st.sampled_from(
    ["", "nan", "inf", "-inf", "1e400", "x", "1,5", "0x10", "--1", '"1"', "1_0", "\u0661"]
)


def _mostly(good: st.SearchStrategy[Any], bad: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """``good`` nine times in ten, else ``bad`` (so that most plausible lines are records)."""
    return st.tuples(good, bad, st.integers(0, 9)).map(lambda t: t[1] if t[2] == 0 else t[0])


def _no_newline(max_size: int) -> st.SearchStrategy[str]:
    return st.text(max_size=max_size).map(lambda s: s.replace("\n", ""))


def _field(number: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return _mostly(number, NUMBER_NOISE | _no_newline(5))


LAT = st.floats(36.0, 39.5, allow_nan=False).map(lambda v: f"{v:.5f}")
LON = st.floats(-124.0, -120.5, allow_nan=False).map(lambda v: f"{v:.5f}")
OCCUPANCY = st.sampled_from(["0", "1", "1.0", "-0", "2", "0.5", "-1"])
TIME = st.integers(TIME0, TIME0 + 30).map(str) | st.sampled_from(["9" * 25, "-5", "1.5", "1e9"])
PLAUSIBLE = st.builds(
    lambda fields, separator, extra: separator.join(fields + extra),
    st.tuples(_field(LAT), _field(LON), _field(OCCUPANCY), _field(TIME)).map(list),
    _mostly(st.just(" "), st.sampled_from(["  ", "\t", " \r", "\x0c", "\u2028"])),
    _mostly(st.just([]), st.lists(st.sampled_from(["", "0", "junk"]), min_size=1, max_size=1)),
)
LINES = st.lists(_mostly(PLAUSIBLE, _no_newline(40)), min_size=1, max_size=40)


def _check_traces(traces: Traces, n_lines: int) -> None:
    rec, report = traces.records, traces.report
    assert report.lines == n_lines
    assert report.records == len(rec) > 0
    assert report.records + report.rejected == n_lines
    assert set(report.bad) == set(BAD_KINDS) and min(report.bad.values()) >= 0
    for kind, samples in report.samples.items():
        assert len(samples) == min(report.bad[kind], SAMPLES_PER_KIND)
        for sample in samples:
            assert 1 <= int(sample.rsplit(":", 1)[1]) <= n_lines
    assert set(np.unique(rec["occupied"])) <= {0, 1}
    lon_min, lat_min, lon_max, lat_max = BAY_AREA
    assert rec["lat"].between(lat_min, lat_max).all() and rec["lon"].between(lon_min, lon_max).all()
    assert np.isfinite(rec[["lat", "lon"]].to_numpy()).all()
    for _, times in rec.groupby("taxi", observed=True)["time"]:
        assert (np.diff(times.to_numpy()) > 0).all()  # sorted, no two records at one time


def _load_or_own_error(folder: Path, name: str, data: bytes, n_lines: int) -> None:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir()
    (folder / name).write_bytes(gzip.compress(data) if name.endswith(".gz") else data)
    try:
        traces = load_traces(folder, cache_dir=None)
    except TraceError as exc:
        assert "\n" not in str(exc), str(exc)
        event("TraceError")
        return
    event("valid, some lines rejected" if traces.report.rejected else "valid, every line kept")
    _check_traces(traces, n_lines)


@FAST
@given(lines=LINES, gz=st.booleans(), crlf=st.booleans())
def test_any_lines_are_valid_records_or_a_trace_error(
    folder: Path, lines: list[str], gz: bool, crlf: bool
) -> None:
    text = "".join(line + ("\r\n" if crlf else "\n") for line in lines)
    name = "new_cab.txt.gz" if gz else "new_cab.txt"
    _load_or_own_error(folder / "traces", name, text.encode("utf-8"), len(lines))


@FAST
@given(lines=st.lists(st.binary(max_size=40).map(lambda b: b.replace(b"\n", b"")), min_size=1))
def test_any_bytes_are_valid_records_or_a_trace_error(folder: Path, lines: list[bytes]) -> None:
    data = b"".join(line + b"\n" for line in lines)
    _load_or_own_error(folder / "traces", "new_cab.txt", data, len(lines))


@FAST
@given(lines=st.lists(PLAUSIBLE, min_size=1, max_size=40))
def test_the_last_line_needs_no_newline(folder: Path, lines: list[str]) -> None:
    _load_or_own_error(folder / "traces", "new_cab.txt", "\n".join(lines).encode(), len(lines))
