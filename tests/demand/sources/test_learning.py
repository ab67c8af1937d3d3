"""learn-demand from a demand source: r_hat, pd and C_hat from a zone-hour table's day-level
rows; a source without days gives one day (no spread); days are chosen and refused as with
traces."""

from __future__ import annotations

import numpy as np
import pytest

from rhcsumo.config.loading import load_history_scenario
from rhcsumo.demand.learning import learn_demand
from rhcsumo.errors import ConfigError
from rhcsumo.network.regions import PolygonPartition
from tests.conftest import ROOT, write_scenario

ZONES = ROOT / "examples" / "sf-north-demand" / "zones.geojson"
DAYS = ["2024-01-08", "2024-01-09", "2024-01-10", "2024-01-13"]  # Mon, Tue, Wed, Sat


def _table(tmp_path, rng):
    rows, pickups = [], {}
    for date in DAYS:
        for hour in (8, 17):
            for zone, base in (("marina", 200), ("chinatown", 500), ("nob-hill", 50)):
                count = int(rng.poisson(base))
                pickups[(date, hour, zone)] = count
                drop = {"marina": 3, "chinatown": 0, "nob-hill": 1}[zone] * (hour == 17)
                rows.append(f"{date},{hour},{zone},{count},{drop}")
    path = tmp_path / "zone-hours.csv"
    path.write_text("date,hour,zone,pickups,dropoffs\n" + "\n".join(rows) + "\n")
    return path, pickups


def _scenario(tmp_path, path, extra=""):
    text = f"""
name: learn
regions: {{zones: {ZONES}, zone_id_field: zone_id}}
history:
  source:
    format: zone-hours
    path: {path}
    time_zone: America/Los_Angeles
    zone_file: {ZONES}
    zone_id_field: zone_id
  slot_s: 3600
  mobility_slot_s: 3600
  bootstrap: 2000
  min_day_share: 0.5
{extra}
output: {{folder: {tmp_path}}}
"""
    return load_history_scenario(write_scenario(tmp_path, text, "learn.yaml"))


def test_model_from_a_zone_hour_table(tmp_path):
    path, pickups = _table(tmp_path, np.random.default_rng(3))
    scenario = _scenario(tmp_path, path)
    result = learn_demand(scenario, progress=False)
    model = result.model
    names = list(PolygonPartition.from_file(ZONES, id_field="zone_id").names)
    assert model.days == {"weekday": DAYS[:3], "weekend": DAYS[3:]}
    for zone in ("marina", "chinatown", "nob-hill"):
        j = names.index(zone)
        for hour in (8, 17):
            counts = np.array([pickups[(d, hour, zone)] for d in DAYS[:3]], dtype=float)
            se = counts.std() / np.sqrt(3) / np.sqrt(2000) * 6 + 1e-9
            assert model.r_mean[0, hour, j] == pytest.approx(counts.mean(), abs=se)
            assert model.r_mean[1, hour, j] == pytest.approx(pickups[(DAYS[3], hour, zone)])
            assert model.r_var[1, hour, j] == 0  # one weekend day: no spread
        assert model.r_mean[0, 3, j] == 0
    # pd: the drop-offs' shares at 17:00 (3 : 0 : 1)
    pd17 = model.pd[0, 17]
    assert pd17[names.index("marina")] == pytest.approx(0.75)
    assert pd17[names.index("nob-hill")] == pytest.approx(0.25)
    # C_hat at 17:00: destinations drawn by the slot's drop-offs, so never chinatown
    C = model.C[0, 17]
    assert C[:, names.index("chinatown")][[names.index("marina")]] == pytest.approx(0)
    assert C[names.index("chinatown"), names.index("marina")] == pytest.approx(0.75, abs=0.06)
    # at 08:00 there are no drop-offs: destinations follow the pickups (200 : 500 : 50)
    assert C[names.index("marina")].sum() == pytest.approx(1)
    assert model.C[0, 8, names.index("marina"), names.index("chinatown")] == pytest.approx(
        500 / 750, abs=0.06
    )
    assert result.summary["source"]["rows"] == len(DAYS) * 6
    assert model.learning["has_days"] is True and model.learning["source"]["path"]["sha256"]


def test_days_excluded_held_out_and_refused(tmp_path):
    path, _ = _table(tmp_path, np.random.default_rng(4))
    held = learn_demand(_scenario(tmp_path, path), progress=False, held_out="2024-01-09")
    assert held.model.days["weekday"] == ["2024-01-08", "2024-01-10"]
    scenario = _scenario(tmp_path, path, "  exclude_dates: [2024-02-01]")
    with pytest.raises(ConfigError, match=r"2024-02-01 is not a day of history.source"):
        learn_demand(scenario, progress=False)
    scenario = _scenario(tmp_path, path, "  exclude_dates: [2024-01-13]")
    assert learn_demand(scenario, progress=False).model.days["weekend"] == []


def test_a_source_without_days_is_one_day_without_spread(tmp_path):
    path = tmp_path / "typical.csv"
    path.write_text("hour,zone,pickups\n8,marina,10\n9,marina,4\n8,chinatown,7\n")
    text = _scenario(tmp_path, path).history.source.model_copy(update={"date": "2024-01-09"})
    scenario = _scenario(tmp_path, path)
    scenario = scenario.model_copy(
        update={"history": scenario.history.model_copy(update={"source": text})}
    )
    result = learn_demand(scenario, progress=False)
    assert result.model.days == {"weekday": ["2024-01-09"], "weekend": []}
    assert (np.nan_to_num(result.model.r_var) == 0).all()
    assert np.nansum(result.model.r_mean[0]) == 21
    assert result.summary["has_days"] is False
