"""``demand.scale``: trace requests copied, model and Poisson rates and the forecast multiplied."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rhcsumo.config.sections import PoissonDemandConfig
from rhcsumo.demand.forecast import model_forecast
from rhcsumo.demand.replay import scale_requests


def _requests(n: int = 400) -> pd.DataFrame:
    return pd.DataFrame({"time_s": np.arange(n, dtype=float), "origin_region": np.arange(n) % 4})


@pytest.mark.parametrize("scale", [0.25, 1.0, 2.0, 2.5, 7.0])
def test_trace_requests_are_copied_scale_times(scale):
    requests = _requests()
    out = scale_requests(requests, scale, np.random.default_rng(1))
    assert out["time_s"].is_monotonic_increasing
    copies = out.groupby("time_s").size().reindex(requests["time_s"], fill_value=0)
    assert copies.min() >= int(scale) and copies.max() <= int(np.ceil(scale))
    assert len(out) == pytest.approx(scale * len(requests), rel=0.15)
    if scale == int(scale):
        assert len(out) == scale * len(requests)
    again = scale_requests(requests, scale, np.random.default_rng(1))
    assert out.equals(again)  # seeded


def test_poisson_rates_are_multiplied():
    demand = PoissonDemandConfig(rate_per_region_per_hour=[10, 20], scale=1.5)
    assert demand.rates(2) == [15.0, 30.0]


def test_the_forecast_is_multiplied_like_the_demand():
    from rhcsumo.demand.model import DemandModel

    model = DemandModel.load("models/sf-north-4x4-demand.npz")
    base, scaled = model_forecast(model, "2008-05-20"), model_forecast(model, "2008-05-20", 3.0)
    assert np.allclose(scaled.r_hat, 3 * base.r_hat) and np.allclose(scaled.r_hi, 3 * base.r_hi)
    assert np.array_equal(scaled.C, base.C) and np.array_equal(scaled.pd, base.pd)


def test_historical_refuses_a_scaled_demand(tmp_path):
    from tests.conftest import ROOT, run_cli, write_scenario

    network = ROOT / "networks/sf-north/sf-north.net.xml.gz"
    text = f"""
name: t
simulation: {{begin_s: 61200, end_s: 62100}}
network: {{path: {network}}}
regions: {{grid: [4, 4]}}
fleet: {{size: 10}}
demand: {{kind: trace, date: 2008-05-20, scale: 2}}
dispatchers: [{{kind: historical}}]
"""
    done = run_cli("validate", str(write_scenario(tmp_path, text)))
    assert done.returncode == 2
    assert "demand.scale must be 1" in done.stderr


@pytest.mark.slow
def test_model_demand_of_a_run_is_multiplied(tmp_path):
    import re

    from tests.conftest import ROOT, run_cli, write_scenario

    counts = {}
    for scale in (1, 3):
        text = f"""
name: t{scale}
simulation: {{begin_s: 61200, end_s: 64800, seed: 5}}
network: {{path: {ROOT / "networks/sf-north/sf-north.net.xml.gz"}}}
regions: {{grid: [4, 4]}}
fleet: {{size: 10}}
demand: {{kind: model, date: 2008-05-20, scale: {scale}}}
history: {{model: {ROOT / "models/sf-north-4x4-demand.npz"}}}
dispatchers: [{{kind: nearest}}]
"""
        done = run_cli("validate", str(write_scenario(tmp_path, text, f"s{scale}.yaml")))
        assert done.returncode == 0, done.stderr
        counts[scale] = int(re.search(r"inputs: (\d+) requests", done.stdout).group(1))
    assert counts[1] > 100
    assert counts[3] == pytest.approx(3 * counts[1], rel=0.15)
