"""The replay scenario's checks, the sweep files, and paper.md from a results table."""

from pathlib import Path

import pandas as pd
import pytest

from rhcsumo.cli import main
from rhcsumo.config.loading import load_scenario
from rhcsumo.errors import ConfigError, RhcsumoError
from rhcsumo.replay.batch import load_replay
from rhcsumo.replay.paper import chosen, readings, road_table, write_paper
from rhcsumo.replay.report import comparison_markdown, paired_change

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _write(tmp_path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    return path


BASE = """
name: t
regions: {grid: [4, 4], bbox: [-122.52, 37.70, -122.35, 37.82]}
history: {traces: traces}
replay: {dates: [2008-05-20]}
dispatchers:
"""


@pytest.mark.parametrize(
    ("dispatchers", "message"),
    [
        ("  - {kind: cruise}", "the trace replay has no 'cruise'"),
        ("  - {kind: rhc, alpha_m: 3000}", "give alpha_deg and beta_per_deg instead of alpha_m"),
        ("  - {kind: rhc}\n  - {kind: rhc}", "dispatcher names must be unique"),
    ],
)
def test_bad_replay_scenarios_are_one_line_errors(tmp_path, dispatchers, message):
    with pytest.raises(ConfigError, match=message):
        load_replay(_write(tmp_path, BASE + dispatchers))


@pytest.mark.parametrize(
    ("replay", "dispatcher", "message"),
    [
        ("{step_s: 70}", "rhc", r"whole number of replay\.step_s"),
        ("{begin_s: 3600, end_s: 60}", "rhc", r"must be after replay\.begin_s"),
        ("{step_s: 600}", "nearest", r"shorter than history\.gap_s"),
        ("{begin_s: 30}", "nearest", r"whole number of replay\.step_s \(60 s\), so that"),
    ],
)
def test_the_replay_clock_meets_the_ticks_and_the_shifts(tmp_path, replay, dispatcher, message):
    text = BASE.replace("{dates: [2008-05-20]}", replay) + f"  - {{kind: {dispatcher}}}"
    with pytest.raises(ConfigError, match=message):
        load_replay(_write(tmp_path, text))


def test_a_road_scenario_refuses_degrees():
    with pytest.raises(ConfigError, match="alpha_deg are the trace replay's"):
        load_scenario(
            SCENARIOS / "grid-smoke.yaml",
            ["dispatchers.nearest.kind=rhc", "dispatchers.rhc.alpha_deg=0.05"],
        )


def test_the_paper_scenarios_and_sweeps_validate():
    counts = {p.name: len(load_replay(p)) for p in sorted(SCENARIOS.glob("paper*.yaml"))}
    assert counts["paper.yaml"] == 1 and counts["paper-regions.yaml"] == 5
    assert counts["paper-period.yaml"] == 4
    [(_, beta)] = load_replay(SCENARIOS / "paper-beta.yaml")
    assert [beta.rhc_units(d)[1] for d in beta.dispatchers[1:]] == [0, 2, 10]


def test_the_cli_reports_a_bad_replay_file_in_one_line(tmp_path, capsys):
    assert main(["replay", str(_write(tmp_path, BASE + "  - {kind: sumo-greedy}"))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sumo-greedy" in err[0]


def _results() -> pd.DataFrame:
    rows = []
    for date, (h_idle, r_idle, h_sd, r_sd) in {
        "2008-05-20": (6.0, 3.0, 0.5, 0.25),
        "2008-05-21": (4.0, 3.0, 0.4, 0.3),
    }.items():
        for label, idle, sd in (("historical", h_idle, h_sd), ("rhc", r_idle, r_sd)):
            rows.append(
                {
                    "variant": "base",
                    "date": date,
                    "dispatcher": label,
                    "idle_deg": idle * 144,
                    "idle_deg_per_slot": idle,
                    "idle_deg_per_hour": idle * 6,
                    "idle_km": idle * 99,
                    "mismatch_plan_mean": sd,
                    "mismatch_realised_mean": sd,
                    "taxis": 400,
                }
            )
    return pd.DataFrame(rows)


def test_paired_changes_and_the_readings():
    results = _results()
    mean, _, n = paired_change(results, "rhc", "idle_deg")
    assert n == 2 and mean == pytest.approx(100 * ((3 / 6 - 1) + (3 / 4 - 1)) / 2)
    frame = readings(results)
    per_step = frame[frame["reading"] == "per t2 step"]["traces"].iloc[0]
    assert per_step == pytest.approx(0.45)
    # 6 x 0.45 = 2.7 is nearest 2.664; 5 degrees per slot nearest 4.519
    assert chosen(frame, "s/d")["reading"].startswith("sum over an hour")
    assert chosen(frame, "idle")["reading"] == "city-wide per t2 slot [deg]"


def test_paper_md_holds_the_claims(tmp_path):
    results = _results()
    text = write_paper(tmp_path, results, {"base (16 regions)": "50.0%"}).read_text()
    assert "| idle distance, rhc against no dispatch | -52% | -37.5% ± " in text
    assert "34.8%" in text and "Chosen: s/d sum over an hour" in text
    assert "| s/d error of the plan (per step) | 0.450 ± " in comparison_markdown(results)


def test_the_road_column_reads_a_date_sweep(tmp_path):
    road = pd.DataFrame(
        {
            "demand.date": ["2008-05-20"] * 2 + ["2008-05-21"] * 2,
            "dispatcher": ["historical", "rhc"] * 2,
            "idle_km": [100.0, 50.0, 100.0, 70.0],
            "mismatch_plan_predicted": [0.4, 0.2, 0.5, 0.25],
        }
    )
    road.to_parquet(tmp_path / "results.parquet")
    text = write_paper(tmp_path, _results(), None, road_table(tmp_path)).read_text()
    # idle -50 % and -30 %: -40 % on average; mismatch -50 % both days
    assert "| -52% | -37.5% ± " in text and "| -40.0% ± " in text
    assert "| s/d error of the plan, rhc against no dispatch | -45% |" in text
    assert "| -50.0% ± 0.0 (n=2) |" in text
    (tmp_path / "empty").mkdir()
    with pytest.raises(RhcsumoError, match=r"has no replications\.parquet or results\.parquet"):
        road_table(tmp_path / "empty")


def test_the_claims_come_from_the_run_over_the_most_days(tmp_path):
    results = _results()
    sweep = results[results["date"] == "2008-05-20"].assign(variant="v00", source="a-sweep")
    sweep = sweep.assign(idle_deg=sweep["idle_deg"] * 0)  # would give -100 %
    both = pd.concat([results.assign(source="paper"), sweep], ignore_index=True)
    text = write_paper(tmp_path, both).read_text()
    assert "| idle distance, rhc against no dispatch | -52% | -37.5% ± " in text
