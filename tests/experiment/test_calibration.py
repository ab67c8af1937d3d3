"""The calibration: its file, the secant search, the pooled figures and the page (no SUMO)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rhcsumo.config.calibration import SearchConfig, load_calibration
from rhcsumo.errors import ConfigError
from rhcsumo.experiment.calibration import secant_search
from rhcsumo.report.calibration import calibration_page, pool_rides
from tests.conftest import ROOT, run_cli

GOOD = """
base: {base}
fit_dates: [2008-05-19]
judge_dates: [2008-05-20]
levers:
  - name: limits
    set: {{network.speed_limits: us-ca}}
  - name: drivers
    search: {{keys: [vehicle_types.taxi.speed_factor], low: 0.5, high: 1.0, before: 1.0,
              first: 0.85}}
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cal.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_shipped_calibration_file_loads():
    spec, base, base_dir = load_calibration(ROOT / "scenarios" / "calibrate-sf-north.yaml")
    assert spec.levers[0].name == "speed limits"
    assert len(spec.judge_dates) == 10 and not set(spec.fit_dates) & set(spec.judge_dates)
    assert base["dispatchers"] == [{"kind": "nearest"}]
    assert base_dir == ROOT / "scenarios"


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            (
                "    set: {network.speed_limits: us-ca}",
                "    set: {a: 1}\n    search: {keys: [a], low: 0, high: 1, before: 1, first: 0.5}",
            ),
            "exactly one of set or search",
        ),
        (("judge_dates: [2008-05-20]", "judge_dates: [2008-05-19]"), "both fitted and judged"),
        (("first: 0.85", "first: 1.5"), "first must be within"),
        (("first: 0.85", "first: 1.0"), "first must differ"),
        (("fit_dates: [2008-05-19]", "fit_dates: [20080519]"), "fit_dates"),
        (("name: drivers", "name: limits"), "unique"),
    ],
)
def test_bad_calibration_files_are_one_line_errors(tmp_path, change, expected):
    base = ROOT / "scenarios" / "sf-north-calibration.yaml"
    text = GOOD.format(base=base).replace(*change)
    with pytest.raises(ConfigError, match=expected) as info:
        load_calibration(_write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_a_missing_base_is_named(tmp_path):
    with pytest.raises(ConfigError, match="base scenario not found"):
        load_calibration(_write(tmp_path, GOOD.format(base="nowhere.yaml")))


def _search(**kw) -> SearchConfig:
    return SearchConfig(
        **{"keys": ["k"], "low": 0.5, "high": 1.0, "before": 1.0, "first": 0.85, **kw}
    )


def test_the_secant_finds_the_value_of_ratio_one():
    # a plant whose ride time goes as 1 / speed factor: ratio(x) = 0.88 / x, so x = 0.88
    seen = []

    def ratio_at(x: float) -> float:
        seen.append(x)
        return 0.88 / x

    value, tried = secant_search(ratio_at, _search(), 0.88)
    assert value == pytest.approx(0.88, abs=0.011)
    assert len(tried) <= 3 and seen[0] == 0.85
    assert [x for x, _ in tried] == seen


def test_the_secant_stays_in_bounds_and_stops_on_a_repeat():
    value, tried = secant_search(lambda x: 0.3, _search(max_evaluations=5), 0.3)
    assert value == 0.85 and [x for x, _ in tried] == [0.85]  # flat: no slope, stop
    value, tried = secant_search(lambda x: 0.2 / x, _search(max_evaluations=5), 0.2)
    assert all(0.5 <= x <= 1.0 for x, _ in tried) and value == 0.5  # clipped at low


def _rides(ratios_by_day: dict[str, list[float]], hour: int = 17) -> pd.DataFrame:
    rows = []
    for day, ratios in ratios_by_day.items():
        for r in ratios:
            rows.append(
                {
                    "date": day,
                    "hour": hour,
                    "time_ratio": r,
                    "distance_ratio": 1.0,
                    "sumo_speed_kmh": 16.0 / r,
                    "trace_speed_kmh": 16.0,
                    "sumo_ride_s": 600 * r,
                    "trace_ride_s": 600.0,
                }
            )
    return pd.DataFrame(rows)


def test_rides_pool_over_days_with_the_spread_from_day_to_day():
    rides = pd.concat(
        [_rides({"d1": [0.8, 0.9, 1.0], "d2": [1.1, 1.2, 1.3]}), _rides({"d1": [0.5]}, hour=18)],
        ignore_index=True,
    )
    pooled = pool_rides(rides)
    assert pooled["rides"] == 7
    assert pooled["by_hour"]["17"]["time_ratio"]["p50"] == pytest.approx(1.05)
    assert pooled["by_hour"]["17"]["day_medians"] == {"d1": 0.9, "d2": pytest.approx(1.2)}
    assert (pooled["by_hour"]["17"]["day_min"], pooled["by_hour"]["17"]["day_max"]) == (
        0.9,
        pytest.approx(1.2),
    )
    assert pooled["by_hour"]["18"]["rides"] == 1
    assert pool_rides(rides.iloc[:0]) == {"rides": 0, "by_hour": {}}


def _evaluation(label: str, ratio: float) -> dict:
    pooled = pool_rides(_rides({"d1": [ratio] * 3}))
    speeds = dict.fromkeys(
        [
            "sumo_occupied_moving_kmh",
            "trace_occupied_moving_kmh",
            "background_kmh",
            "served",
            "requests",
            "wait_mean_s",
        ],
        1.0,
    )
    return {
        "label": label,
        "pooled": pooled,
        "teleports": 0,
        "teleports_jam": 0,
        "teleports_per_1000": 0.0,
        "speeds": speeds,
        "about": "",
    }


def test_the_page_gives_each_levers_share_of_the_gap():
    steps = [_evaluation("before", 0.75), _evaluation("limits", 0.875), _evaluation("drivers", 1.0)]
    result = {
        "name": "t",
        "fit_dates": ["d1"],
        "judge_dates": [],
        "target": [0.9, 1.1],
        "steps": steps,
        "alone": [steps[1], _evaluation("drivers alone", 0.9)],
        "judged": [],
        "extra": [],
        "calibrated": {"network.speed_limits": "us-ca"},
    }
    page = calibration_page(result)
    assert "| limits |  | 0.875 (0.88-0.88) | 0.875 | +50% |" in page
    assert "| drivers |  | 1.000 (1.00-1.00) | 1.000 | +50% |" in page
    assert "| drivers alone | 0.900 (0.90-0.90) | +0.150 |" in page
    assert "network.speed_limits: us-ca" in page


def test_validate_checks_every_planned_run_and_commands_name_the_file_kind():
    calibration = str(ROOT / "scenarios" / "calibrate-sf-north.yaml")
    done = run_cli("validate", calibration)
    assert done.returncode == 0, done.stderr
    # 5 fitted days x (before, 3 levers, 3 search values) + 10 judged + 2 other windows
    assert "valid calibration: 47 runs known before it starts" in done.stdout
    wrong = run_cli("run", calibration)
    assert wrong.returncode == 2 and "this is a calibration file" in wrong.stderr
    wrong = run_cli("calibrate", str(ROOT / "scenarios" / "sf-north.yaml"))
    assert wrong.returncode == 2 and "not a calibration file" in wrong.stderr


def test_a_bad_lever_value_fails_validate_with_the_step(tmp_path):
    base = ROOT / "scenarios" / "sf-north-calibration.yaml"
    text = GOOD.format(base=base).replace("network.speed_limits: us-ca", "network.speed_limits: xx")
    done = run_cli("validate", str(_write(tmp_path, text)))
    assert done.returncode == 2
    assert "(limits" in done.stderr and "network.speed_limits" in done.stderr
