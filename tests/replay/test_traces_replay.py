"""The paper's replay on the real traces: one weekday hour of scenarios/paper.yaml through the
command line (skipped without the traces)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from rhcsumo.config.sections import DEFAULT_TRACES
from tests.conftest import ROOT, run_cli

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not DEFAULT_TRACES.is_dir(), reason="no cabspotting traces"),
]


def test_an_hour_of_the_papers_replay(tmp_path):
    done = run_cli(
        "replay", str(ROOT / "scenarios" / "paper.yaml"), "--no-progress", "-j", "1",
        "--set", "replay.dates=[2008-05-20]", "--set", "replay.begin_s=61200",
        "--set", "replay.end_s=64800", "--set", f"output.folder={tmp_path}",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    [root] = list((tmp_path / "paper").iterdir())
    results = pd.read_parquet(root / "results.parquet").set_index("dispatcher")
    assert set(results.index) == {"historical", "nearest", "rhc-no-realtime", "rhc", "rhc-oracle"}
    assert (results["ticks"] == 6).all()  # six t2 ticks in the hour
    assert results.loc["historical", "idle_deg"] > 0
    for label in ("nearest", "rhc", "rhc-oracle"):
        folder = root / "base" / "2008-05-20" / label
        legs = pd.read_parquet(folder / "legs.parquet")
        summary = json.loads((folder / "summary.json").read_text())
        # the idle distance is the legs' distance, spread over the hours
        assert summary["idle_deg"] == pytest.approx(legs["deg"].sum(), rel=1e-9)
        assert summary["service_rate"] > 0.8 and summary["requests"] > 500
    assert results.loc["nearest", "dispatch_deg"] == 0
    assert results.loc["rhc", "rhc_solved"] == 6 and results.loc["rhc", "dispatch_deg"] > 0
    text = (root / "paper.md").read_text()
    assert "| idle distance, rhc against no dispatch | -52% |" in text
    assert "Cross-validation error of C" in text
