"""Background trips where the traced cabs drove: the edge weights, from hand-made records."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rhcsumo.demand.background_weights import (
    DEST_SUFFIX,
    SOURCE_SUFFIX,
    edge_weights,
    traced_points,
    write_weight_files,
)

MID = np.array([[10.0, 10.0], [60.0, 20.0], [250.0, 250.0]])  # e0, e1 in cell (0,0); e2 alone
LENGTH = np.array([100.0, 300.0, 400.0])


def test_a_cells_records_are_shared_by_its_edges_by_length():
    points = np.array([[5.0, 5.0], [50.0, 50.0], [99.0, 1.0]])  # all in the first cell
    w = edge_weights(MID, LENGTH, points, cell_m=100, uniform_share=0.1)
    uniform = LENGTH / LENGTH.sum()
    assert w.sum() == pytest.approx(1.0)
    assert w[0] == pytest.approx(0.9 * 0.25 + 0.1 * uniform[0])
    assert w[1] == pytest.approx(0.9 * 0.75 + 0.1 * uniform[1])
    assert w[2] == pytest.approx(0.1 * uniform[2])  # no cab record near it: the uniform share


def test_without_records_near_an_edge_the_weights_are_uniform():
    uniform = LENGTH / LENGTH.sum()
    assert edge_weights(MID, LENGTH, np.zeros((0, 2))) == pytest.approx(uniform)
    far = np.array([[5000.0, 5000.0]])  # a cell with no edge
    assert edge_weights(MID, LENGTH, far, cell_m=100) == pytest.approx(uniform)


def test_the_records_are_the_windows_hours_on_other_weekdays():
    # 2008-05-20 (Tue) 00:00 PDT; the run's date is 05-21; 05-24 is a Saturday
    tue = 1_211_266_800
    day = 86_400
    rows = [
        (tue + 17 * 3600 + 60, 37.79, -122.41),  # Tue 17:01: counted
        (tue + 18 * 3600 + 59 * 60, 37.79, -122.42),  # Tue 18:59: counted (hour 18)
        (tue + 19 * 3600 + 60, 37.79, -122.43),  # Tue 19:01: outside the hours
        (tue + day + 17 * 3600, 37.79, -122.44),  # Wed 17:00: the run's own date
        (tue + 4 * day + 17 * 3600, 37.79, -122.45),  # Sat 17:00: a weekend
        (tue + 17 * 3600, 38.50, -122.41),  # outside the box
    ]
    records = pd.DataFrame(rows, columns=["time", "lat", "lon"])
    box = (-122.5, 37.7, -122.3, 37.9)
    xy = traced_points(records, lambda ll: np.asarray(ll), box, "2008-05-21", 61200, 68400)
    assert xy.tolist() == [[-122.41, 37.79], [-122.42, 37.79]]


def test_the_weight_files_are_randomtrips_edgedata(tmp_path):
    import xml.etree.ElementTree as ET

    write_weight_files(tmp_path / "w", ["a", "b&c", "d"], np.array([0.5, 0.5, 0.0]))
    for suffix in (SOURCE_SUFFIX, DEST_SUFFIX):
        edges = ET.parse(tmp_path / f"w{suffix}").getroot().iter("edge")
        assert {(e.get("id"), e.get("value")) for e in edges} == {("a", "0.5"), ("b&c", "0.5")}
