"""The shipped examples run from their scenarios."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml

from tests.conftest import ROOT, run_cli

pytestmark = pytest.mark.slow  # every test here runs SUMO or a whole scenario


def test_the_custom_dispatcher_example_runs_from_its_scenario(tmp_path):
    scenario = ROOT / "examples" / "busiest-region.yaml"
    result = run_cli(
        "run",
        str(scenario),
        "--set",
        f"output.folder={tmp_path}",
        "--no-progress",
        "--set",
        "simulation.end_s=900",
    )
    assert result.returncode == 0, result.stderr
    run = next((tmp_path / "busiest-region").iterdir()) / "busiest"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["kind"] == "custom"
    steps = pd.read_parquet(run / "busiest_steps.parquet")  # the dispatcher's own table
    assert steps["time_s"].tolist() == [30.0, 300.0, 600.0]  # its plan on every t2 tick
    assert summary["busiest_sent_total"] == int(steps["sent"].sum()) > 0
    assert summary["vacant_km"] > 0  # the taxis it sent drove there empty


BAD_VARIANT = '''
import importlib.util
import math

spec = importlib.util.spec_from_file_location("busiest_region", EXAMPLE)
example = importlib.util.module_from_spec(spec)
spec.loader.exec_module(example)


class BadBusiest(example.BusiestRegionDispatcher):
    """The example, with every kind of bad order added to what it sends."""

    def plan(self, now_s, fleet, open_requests):
        orders = list(super().plan(now_s, fleet, open_requests))
        busy = [t for t, s in zip(fleet.ids, fleet.state) if s != 0]
        bad = [("ghost", self.context.edge_ids[0], 1.0)]
        if orders:
            taxi, edge, pos = orders[0]
            bad += [
                (taxi, edge, math.nan),
                (taxi, "no-such-edge", pos),
                (taxi, edge, 1e9),
                (taxi, edge),
            ]
            orders = [orders[0], orders[0], *orders[1:]]  # a second order for the same taxi
        bad += [(t, self.context.edge_ids[0], 1.0) for t in busy[:2]]
        return bad + orders

    def match(self, now_s, fleet, open_requests, repositioned):
        orders = list(super().match(now_s, fleet, open_requests, repositioned))
        taken = {taxi for taxi, _ in orders} | set(repositioned)
        free = [t for t, s in zip(fleet.ids, fleet.state) if s == 0 and t not in taken]
        return orders + [(t, "no-such-reservation") for t in free[:1]]
'''


def test_a_bad_variant_of_the_example_has_its_orders_refused_by_reason(tmp_path):
    (tmp_path / "bad.py").write_text(
        BAD_VARIANT.replace("EXAMPLE", repr(str(ROOT / "examples" / "busiest_region.py"))),
        encoding="utf-8",
    )
    scenario = yaml.safe_load((ROOT / "examples" / "busiest-region.yaml").read_text())
    scenario["name"] = "bad"
    scenario["network"]["path"] = str(ROOT / "networks" / "grid" / "grid.net.xml.gz")
    scenario["output"]["folder"] = str(tmp_path / "results")
    scenario["simulation"]["end_s"] = 900
    scenario["dispatchers"] = [
        {"kind": "custom", "name": "bad", "class": "bad.py:BadBusiest", "options": {"max_taxis": 4}}
    ]
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(scenario), encoding="utf-8")
    result = run_cli("run", str(tmp_path / "bad.yaml"), "--no-progress")
    assert result.returncode == 0, result.stderr
    run = next((tmp_path / "results" / "bad").iterdir()) / "bad"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "completed"
    by_reason = summary["orders_refused_by_reason"]
    assert sum(by_reason.values()) == summary["orders_refused"]
    for reason in (
        "unknown_taxi",
        "position_not_finite",
        "unknown_edge",
        "position_outside_edge",
        "malformed",
        "second_order",
        "reservation_not_open",
    ):
        assert by_reason[reason] > 0, reason
    log = (run / "run.log").read_text()
    assert "dispatcher bad: order ('ghost'" in log
    # the good orders among them went through: the taxis it sent drove there empty
    assert summary["busiest_sent_total"] > 0 and summary["vacant_km"] > 0
