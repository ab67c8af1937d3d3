"""Bad input, one table: every case is a command line, the files it needs and the outcome.

A tool people run for hours on their own files must answer bad input with one line that says
what is wrong, where, and how to fix it (``error: ...``, exit status 2), or go on with a
documented warning (exit status 0), never with a traceback. Each case runs ``rhcsumo.cli.main``
in this process; ``run`` cases start their worker processes as a real run does, so they are
kept tiny (the committed grid, at most 300 simulated seconds, a few taxis).
"""

from __future__ import annotations

import gzip
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from rhcsumo.cli import main
from rhcsumo.demand.traces import cache_path, find_trace_files
from tests.conftest import GRID_NET, ROOT

SF_NET = ROOT / "networks" / "sf-north" / "sf-north.net.xml.gz"
SF_MODEL = ROOT / "models" / "sf-north-4x4-demand.npz"
MIDNIGHT = 1211266800  # 2008-05-20 00:00 PDT (a Tuesday), in Unix seconds

# A grid scenario: paths are absolute or relative to the scenario file (in tmp_path).
GRID = f"""
name: t
simulation: {{end_s: 300, seed: 3}}
network: {{path: {GRID_NET}}}
regions: {{grid: [2, 2]}}
fleet: {{size: 5}}
demand: {{rate_per_region_per_hour: 60}}
dispatchers: [{{kind: nearest}}]
output: {{folder: out}}
"""

# Five minutes of northern San Francisco with requests from the committed model (no traces).
SF = f"""
name: sf
simulation: {{begin_s: 61200, end_s: 61500, seed: 3}}
network: {{path: {SF_NET}}}
regions: {{grid: [4, 4]}}
fleet: {{size: 10}}
demand: {{kind: model, date: 2008-05-20}}
history: {{model: {SF_MODEL}, cache_dir: cache}}
dispatchers: [{{kind: nearest}}]
output: {{folder: out}}
"""

# A learn-demand scenario on the traces folder the case writes.
HISTORY = """
name: h
history: {traces: traces, bootstrap: 10, cross_validate: false, cache_dir: cache}
output: {folder: out}
"""


def trace_lines(first_hour: int = 0, last_hour: int = 24) -> str:
    """One taxi every 5 minutes in northern San Francisco on 2008-05-20, a trip every 30 min."""
    lines = []
    for k in range(first_hour * 12, last_hour * 12):
        lat, lon = 37.79 + 0.002 * (k * 7 % 10), -122.42 + 0.002 * (k * 3 % 10)
        lines.append(f"{lat:.5f} {lon:.5f} {k // 3 % 2} {MIDNIGHT + 300 * k}\n")
    return "".join(lines)


def corrupt_the_cache(tmp: Path) -> None:
    """Garbage where the trace cache of ``traces/`` will be looked for."""
    folder = tmp / "traces"
    path = cache_path(tmp / "cache", folder, find_trace_files(folder))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"PAR1 this is not a parquet file")


def no_taxi_network(tmp: Path) -> None:
    """The grid with every lane for pedestrians only."""
    text = gzip.decompress(GRID_NET.read_bytes()).decode()
    (tmp / "walk.net.xml").write_text(text.replace("<lane id=", '<lane allow="pedestrian" id='))


@dataclass(frozen=True)
class Case:
    """``argv`` and file contents may use ``@TMP@`` for the case's folder."""

    id: str
    argv: tuple[str, ...]
    expect: str  # "error": exit 2, one line; "warning": exit 0, the text in stderr or a log
    text: tuple[str, ...]  # substrings of the error line, or of the warning
    files: dict[str, str | bytes] = field(default_factory=dict)
    setup: Callable[[Path], None] | None = None  # after the files are written
    log: str | None = None  # a glob under the case's folder where the warning is logged


def validate(*overrides: str, scenario: str = "s.yaml") -> tuple[str, ...]:
    return ("validate", f"@TMP@/{scenario}", *(x for o in overrides for x in ("--set", o)))


def run(*overrides: str) -> tuple[str, ...]:
    return ("run", "@TMP@/s.yaml", "--no-progress", *(x for o in overrides for x in ("--set", o)))


RHC = "dispatchers=[{kind: rhc}]"
SWEEP = "base: s.yaml\naxes:\n"

CASES = [
    # --- the scenario file itself
    Case(
        "yaml-syntax",
        validate(),
        "error",
        ("s.yaml: invalid YAML at line 3, column 1", "expected ',' or ']'"),
        {"s.yaml": "name: t\nsimulation: [unclosed\n"},
    ),
    Case(
        "yaml-empty", validate(), "error", ("a scenario must be a mapping", "empty"), {"s.yaml": ""}
    ),
    Case(
        "yaml-not-a-mapping",
        validate(),
        "error",
        ("a scenario must be a mapping of sections", "a list"),
        {"s.yaml": "- a\n- b\n"},
    ),
    Case(
        "yaml-control-character",
        validate(),
        "error",
        ("invalid YAML at line 2, column 9", "special characters are not allowed", "#x0001"),
        {"s.yaml": 'name: t\nfleet: "\x01"\n'},
    ),
    Case(
        "yaml-impossible-date",
        validate(),
        "error",
        ("demand.date: must be a date YYYY-MM-DD (got '2008-13-01')",),
        {"s.yaml": SF.replace("date: 2008-05-20", "date: 2008-13-01")},
    ),
    Case(
        "scenario-missing",
        validate(scenario="none.yaml"),
        "error",
        ("none.yaml: scenario file not found",),
    ),
    Case(
        "scenario-not-utf8",
        validate(),
        "error",
        ("s.yaml: not a UTF-8 text file",),
        {"s.yaml": b"name: \xff\xfe\n"},
    ),
    Case(
        "scenario-is-a-folder",
        ("validate", "@TMP@"),
        "error",
        ("cannot read the scenario file (Is a directory)",),
    ),
    Case(
        "sections-missing",
        validate(),
        "error",
        ("simulation: required key is missing", "fleet: required key is missing"),
        {"s.yaml": "name: t\n"},
    ),
    Case(
        "bad-name",
        validate("name=bad name"),
        "error",
        ("name: must be a folder name of letters, digits and _ . -", "'bad name'"),
        {"s.yaml": GRID},
    ),
    # --- keys, types and ranges
    Case(
        "unknown-key-in-a-dispatcher",
        validate("dispatchers=[{kind: rhc, alpha: 1}]"),
        "error",
        ("dispatchers[0].alpha: unknown key", "allowed keys: kind, name, horizon_steps, alpha_m"),
        {"s.yaml": GRID},
    ),
    Case(
        "wrong-type-mapping-for-list",
        validate("dispatchers={kind: nearest}"),
        "error",
        ("dispatchers: Input should be a valid list",),
        {"s.yaml": GRID},
    ),
    Case(
        "dispatcher-kind-renamed",
        validate("dispatchers=[{kind: none}]"),
        "warning",
        ("dispatcher kind 'none' was renamed 'nearest'", "write kind: nearest"),
        {"s.yaml": GRID},
    ),
    Case(
        "infinite-end",
        validate("simulation.end_s=.inf"),
        "error",
        ("simulation.end_s: Input should be a finite number",),
        {"s.yaml": GRID},
    ),
    Case(
        "negative-beta",
        validate("dispatchers=[{kind: rhc, beta_per_km: -0.1}]"),
        "error",
        ("dispatchers[0].beta_per_km: must be >= 0 (got -0.1)",),
        {"s.yaml": GRID},
    ),
    Case(
        "horizon-zero",
        validate("dispatchers=[{kind: rhc-robust, horizon_steps: 0}]"),
        "error",
        ("dispatchers[0].horizon_steps: must be >= 1 (got 0)",),
        {"s.yaml": GRID},
    ),
    Case(
        "t2-not-dividing-an-hour",
        validate(RHC, "dispatch.period_s=690"),
        "error",
        ("dispatch.period_s (690 s, t2) must divide an hour (3600 s", "600 or 720"),
        {"s.yaml": GRID},
    ),
    Case(
        "t2-not-dividing-t1",
        validate(RHC, "dispatch.period_s=1050", "history.slot_s=7200"),
        "error",
        ("dispatch.period_s (1050 s, t2) must divide history.slot_s (7200 s, t1)", "900 or 1200"),
        {"s.yaml": SF},
    ),
    Case(
        "begin-equals-end",
        validate("simulation.begin_s=300"),
        "error",
        ("end_s must be after begin_s (got begin_s=300, end_s=300)",),
        {"s.yaml": GRID},
    ),
    Case(
        "zero-taxis",
        validate("fleet={size: 0, placement: per-region, per_region: [0, 0, 0, 0]}"),
        "error",
        ("fleet.size: must be >= 1 (got 0)",),
        {"s.yaml": GRID},
    ),
    Case(
        "unknown-demand-kind",
        validate("demand.kind=poison"),
        "error",
        ("unknown demand kind 'poison'; choose one of: poisson, trace, model",),
        {"s.yaml": GRID},
    ),
    Case(
        "trace-fleet-with-poisson-demand",
        validate("fleet.placement=trace"),
        "error",
        ("fleet.placement 'trace' needs demand.kind 'trace'",),
        {"s.yaml": GRID},
    ),
    Case(
        "background-profile-length",
        validate("background.profile=[1, 2, 3]"),
        "error",
        ("background.profile: List should have at least 24 items",),
        {"s.yaml": GRID},
    ),
    Case(
        "set-inside-a-value",
        validate("simulation.end_s.x=5"),
        "error",
        ("--set 'simulation.end_s.x=5': cannot set a key inside a value",),
        {"s.yaml": GRID},
    ),
    Case(
        "geojson-missing",
        validate("regions={geojson: none.geojson}"),
        "error",
        ("regions file", "none.geojson does not exist"),
        {"s.yaml": GRID},
    ),
    Case(
        "geojson-not-json",
        validate("regions={geojson: r.geojson}"),
        "error",
        ("r.geojson: cannot be read as a zone file (not valid JSON", "at line 1, column 2"),
        {"s.yaml": GRID, "r.geojson": "{not json"},
    ),
    Case(
        "run-jobs-zero",
        ("run", "@TMP@/s.yaml", "--jobs", "0"),
        "error",
        ("--jobs must be >= 1", "(got 0)"),
        {"s.yaml": GRID},
    ),
    # --- networks and regions (validate prepares the inputs as a run does)
    Case(
        "network-garbage",
        validate("network.path=bad.net.xml.gz"),
        "error",
        ("bad.net.xml.gz: cannot read the SUMO network",),
        {"s.yaml": GRID, "bad.net.xml.gz": gzip.compress(b"garbage")},
    ),
    Case(
        "network-without-taxi-edges",
        validate("network.path=walk.net.xml"),
        "error",
        ("walk.net.xml: no edge usable by taxis", "allows vClass 'taxi'"),
        {"s.yaml": GRID},
        setup=no_taxi_network,
    ),
    Case(
        "kmeans-regions-with-poisson-demand",
        validate("regions={kmeans: 4}"),
        "error",
        ("regions.kmeans needs a geo-referenced network", "regions.grid"),
        {"s.yaml": GRID},
    ),
    Case(
        "run-regions-without-edges",
        run("regions.grid=[20, 20]"),
        "error",
        ("region 0 has no taxi-usable edge but a request rate of 60/h", "set its rate to 0"),
        {"s.yaml": GRID},
    ),
    # --- learned model and traces (sf-north)
    Case(
        "model-missing",
        validate("history.model=none.npz"),
        "error",
        ("none.npz: demand model file not found",),
        {"s.yaml": SF},
    ),
    Case(
        "model-corrupt",
        validate("history.model=m.npz"),
        "error",
        ("m.npz: not a demand model file",),
        {"s.yaml": SF, "m.npz": b"PK\x03\x04 not a zip"},
    ),
    Case(
        "run-model-of-other-regions",
        run("regions.grid=[3, 3]"),
        "error",
        ("the demand model was learned on other regions", "'rows': 3", "learn-demand"),
        {"s.yaml": SF},
    ),
    Case(
        "model-for-another-t2",
        validate(RHC, "dispatch.period_s=300"),
        "error",
        ("dispatcher rhc: the mobility matrices are per 600 s slot but t2 is 300 s",),
        {"s.yaml": SF},
    ),
    Case(
        "alpha-too-small",
        validate("dispatchers=[{kind: rhc, alpha_m: 1}]"),
        "warning",
        ("rhc: alpha_m 1 m is shorter than any move between region stations", "send no taxi"),
        {"s.yaml": GRID},
    ),
    Case(
        "traces-missing",
        validate("demand={kind: trace, date: 2008-05-20, fallback: error}", "history.traces=nt"),
        "error",
        ("trace folder not found", "/nt", "set history.traces"),
        {"s.yaml": SF},
    ),
    Case(
        "traces-missing-fall-back-to-the-model",
        validate("demand={kind: trace, date: 2008-05-20}", "history.traces=nt"),
        "warning",
        ("traces unavailable (trace folder not found", "drawing requests from the learned model"),
        {"s.yaml": SF},
    ),
    Case(
        "date-outside-the-traces",
        validate(
            "demand={kind: trace, date: 2009-05-01, fallback: error}", "history.traces=traces"
        ),
        "error",
        (
            "demand.date 2009-05-01, 17:00-17:05 is outside the traces",
            "from 2008-05-20 00:15 to 2008-05-20 23:15 local time",
            "demand.kind: model",
        ),
        {"s.yaml": SF, "traces/new_a.txt": trace_lines()},
    ),
    Case(
        "horizon-longer-than-the-traces",
        validate(
            "demand={kind: trace, date: 2008-05-20}",
            "history.traces=traces",
            "simulation={begin_s: 82800, end_s: 84600}",
        ),
        "warning",
        ("demand.date 2008-05-20, 23:00-23:30 is only partly inside the traces", "23:15"),
        {"s.yaml": SF, "traces/new_a.txt": trace_lines()},
    ),
    Case(
        "no-trace-taxi-at-the-start",
        validate(
            "demand={kind: trace, date: 2008-05-20, fallback: error}",
            "history.traces=traces",
            "fleet.placement=trace",
        ),
        "error",
        ("no taxi of the traces is in service in the network's area", "2008-05-20 between 17:00"),
        {"s.yaml": SF, "traces/new_a.txt": trace_lines(0, 12) + trace_lines(20, 24)},
    ),
    Case(
        "traces-only-bad-lines",
        ("learn-demand", "@TMP@/h.yaml", "--no-progress"),
        "error",
        (
            "new_a.txt: no valid record (all 3 lines were rejected: blank 1, field_count 1, "
            "not_a_number 1)",
            "fix or remove the file",
        ),
        {"h.yaml": HISTORY, "traces/new_a.txt": "37.7 -122.4 0\nhello world 1 2\n\n"},
    ),
    Case(
        "traces-without-a-complete-day",
        ("learn-demand", "@TMP@/h.yaml", "--no-progress"),
        "error",
        ("no complete day in the traces", "2008-05-20 (partial: records from 10:00 to 11:55)"),
        {"h.yaml": HISTORY, "traces/new_a.txt": trace_lines(10, 12)},
    ),
    Case(
        "trace-cache-corrupt",
        ("learn-demand", "@TMP@/h.yaml", "--no-progress"),
        "warning",
        ("the trace cache", "is unreadable", "rebuilding it"),
        {"h.yaml": HISTORY, "traces/new_a.txt": trace_lines()},
        setup=corrupt_the_cache,
    ),
    # --- a run without any request: it goes on, says so, and draws its plots without warnings
    Case(
        "run-zero-requests",
        run("demand.rate_per_region_per_hour=0"),
        "warning",
        ("no requests in the window 0-300 s (Poisson demand)",),
        {"s.yaml": GRID},
        log="out/t/*/nearest/run.log",
    ),
    # --- the other commands
    Case(
        "osm-missing",
        ("build-network", "@TMP@/none.osm", "--out", "@TMP@/net"),
        "error",
        ("OSM file not found", "none.osm"),
    ),
    Case(
        "osm-not-osm",
        ("build-network", "@TMP@/x.osm", "--out", "@TMP@/net"),
        "error",
        ("x.osm: netconvert failed", "line/column"),
        {"x.osm": "this is not OpenStreetMap\n"},
    ),
    Case(
        "solve-instance-missing",
        ("solve", "@TMP@/none.npz", "--out", "@TMP@/r.npz"),
        "error",
        ("none.npz: no such instance file",),
    ),
    Case(
        "report-folder-missing",
        ("report", "@TMP@/none"),
        "error",
        ("none: no such results folder",),
    ),
    Case(
        "sweep-empty-axis",
        ("sweep", "@TMP@/w.yaml"),
        "error",
        ("an axis needs at least one value",),
        {"s.yaml": GRID, "w.yaml": SWEEP + "  fleet.size: []\n"},
    ),
    Case(
        "sweep-axis-of-an-unknown-key",
        ("sweep", "@TMP@/w.yaml"),
        "error",
        ("fleet.colour: unknown key", "allowed keys: size, placement"),
        {"s.yaml": GRID, "w.yaml": SWEEP + "  fleet.colour: [red, blue]\n"},
    ),
    # --- the classes of issue 18, one case each through the command line
    Case(
        "size-taxi-seconds",
        validate("fleet.size=100000", "simulation.end_s=86400"),
        "error",
        ("fleet.size, simulation.end_s: 100,000 taxis x 86,400 s", "limit of 5e+09"),
        {"s.yaml": GRID},
    ),
    Case(
        "sweep-range-too-many-runs",
        ("sweep", "@TMP@/w.yaml"),
        "error",
        ("axes.simulation.seed: 1e+12 runs, more than the limit of 10,000",),
        {"s.yaml": GRID, "w.yaml": SWEEP + "  simulation.seed: {start: 0, stop: 1e12}\n"},
    ),
    Case(
        "yaml-repeated-key",
        validate(),
        "error",
        ("key 'fleet' is given twice, at line",),
        {"s.yaml": GRID + "fleet: {size: 3}\n"},
    ),
    Case(
        "yaml-exponent-for-an-integer",
        validate("fleet.size=1e3"),
        "error",
        ("fleet.size: Input should be a valid integer (got 1000.0)", "written without a dot"),
        {"s.yaml": GRID},
    ),
    Case(
        "output-folder-is-a-file",
        run("output.folder=@TMP@/f"),
        "error",
        ("output.folder", "/f: is a file; give a folder"),
        {"s.yaml": GRID, "f": "in the way"},
    ),
    Case(
        "sumo-option-unknown",
        run("simulation.sumo_options=['--no-such-option']"),
        "error",
        ("simulation.sumo_options", "SUMO refuses them", "'no-such-option'"),
        {"s.yaml": GRID},
    ),
    Case(
        "sumo-option-set-by-rhcsumo",
        validate("simulation.sumo_options=['--end', '5']"),
        "error",
        ("simulation.sumo_options: --end is set by rhcsumo from simulation.end_s",),
        {"s.yaml": GRID},
    ),
    Case(
        "model-with-nan",
        validate("history.model=m.npz"),
        "error",
        ("m.npz: r_mean[weekday] is not finite at index",),
        {"s.yaml": SF},
        setup=lambda tmp: _corrupt_model(tmp / "m.npz"),
    ),
    Case(
        "trace-times-in-milliseconds",
        ("learn-demand", "@TMP@/h.yaml", "--no-progress"),
        "error",
        ("no valid record", "time_in_milliseconds 2: times in milliseconds"),
        {
            "h.yaml": HISTORY,
            "traces/new_a.txt": "37.78 -122.41 0 1211270400000\n37.78 -122.41 1 1211270460000\n",
        },
    ),
]


def _corrupt_model(path: Path) -> None:
    import numpy as np

    arrays = dict(np.load(SF_MODEL))
    arrays["r_mean"] = arrays["r_mean"].copy()
    arrays["r_mean"][0, 17, 3] = np.nan
    np.savez(path, **arrays)


def _write(folder: Path, case: Case) -> None:
    for name, content in case.files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content.replace("@TMP@", str(folder)), encoding="utf-8")
    if case.setup is not None:
        case.setup(folder)


def test_the_table_has_thirty_distinct_cases() -> None:
    ids = [case.id for case in CASES]
    assert len(ids) >= 30 and len(set(ids)) == len(ids)


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_bad_input(case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path, case)
    status = main([arg.replace("@TMP@", str(tmp_path)) for arg in case.argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    if case.expect == "error":
        lines = err.splitlines()
        assert status == 2, (status, out, err)
        assert len(lines) == 1 and lines[0].startswith("error: "), err
        for part in case.text:
            assert part in lines[0], lines[0]
        return
    assert status == 0, (status, out, err)
    assert not any(line.startswith("error") for line in err.splitlines()), err
    assert "No artists" not in err and "Warning" not in err, err
    if case.log is None:
        where = err
    else:
        logs = sorted(tmp_path.glob(case.log))
        assert len(logs) == 1, logs
        where = logs[0].read_text(encoding="utf-8")
        assert "WARNING" in where
    for part in case.text:
        assert part in where, where
