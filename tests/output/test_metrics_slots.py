"""Each slot of rhcsumo.output.metrics.slot_table recomputed from its own rows: requests counted
in [start_s, start_s + period_s) by hand, and the mismatch from that slot's vacant and request
columns, NaN where the slot has no vacant taxi or no request (as supply_demand_mismatch says)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from rhcsumo.output.metrics import slot_table, supply_demand_mismatch

PERIOD_S = 600.0
STARTS = np.array([1000.0, 1600.0, 2200.0, 2800.0])
VACANT = np.array(
    [
        [2, 1, 1],  # slot 0
        [0, 0, 0],  # slot 1: no vacant taxi
        [1, 0, 3],  # slot 2: no request
        [0, 2, 0],  # slot 3
    ]
)
# (time, region), in no particular order
REQUESTS = [
    (1300.0, 2),
    (1000.0, 0),  # at slot 0's start: in slot 0
    (999.999, 1),  # before the first slot: counted nowhere
    (1599.999, 2),  # 1 ms before slot 1: still slot 0
    (1600.0, 1),  # at slot 1's start: slot 1
    (2000.0, 1),
    (2800.0, 1),
    (3000.0, 1),
    (3400.0, 0),  # at the end of the last slot: counted nowhere
]


FORMS = [
    f"mismatch_{s}_{d}"
    for s in ("plan", "after", "mean", "start")
    for d in ("predicted", "realised")
]
SLOT_COLUMNS = [
    "slot",
    "start_s",
    "region",
    "vacant",
    "requests",
    "plan_supply",
    "after_supply",
    "mean_supply",
    "predicted",
    "weight",
    *FORMS,
    "mismatch",
]


def table() -> pd.DataFrame:
    times = np.array([t for t, _ in REQUESTS])
    regions = np.array([j for _, j in REQUESTS])
    return slot_table(STARTS, VACANT, times, regions, PERIOD_S)


def test_layout_one_row_per_slot_and_region():
    t = table()
    assert list(t.columns) == SLOT_COLUMNS
    assert t["slot"].tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    assert t["region"].tolist() == [0, 1, 2] * 4
    assert t["start_s"].tolist() == np.repeat(STARTS, 3).tolist()
    assert t["vacant"].tolist() == VACANT.reshape(-1).tolist()
    assert t["vacant"].dtype == np.int64 and t["requests"].dtype == np.int64


def test_requests_by_hand():
    requests = table().pivot(index="slot", columns="region", values="requests").to_numpy()
    np.testing.assert_array_equal(requests, [[1, 0, 2], [0, 2, 0], [0, 0, 0], [0, 2, 0]])


def test_each_slots_requests_are_the_requests_in_its_own_interval():
    t = table()
    for row in t.itertuples():
        mine = [
            j
            for time, j in REQUESTS
            if row.start_s <= time < row.start_s + PERIOD_S and j == row.region
        ]
        assert row.requests == len(mine), row


def test_each_slots_mismatch_is_recomputed_from_its_own_rows():
    t = table()
    for slot, rows in t.groupby("slot"):
        expected = supply_demand_mismatch(rows["vacant"].to_numpy(), rows["requests"].to_numpy())
        values = rows["mismatch"].to_numpy()
        if math.isnan(expected):
            assert np.isnan(values).all(), slot
        else:
            assert values == pytest.approx([expected] * len(rows)), slot


def test_mismatch_by_hand_and_nan_without_supply_or_demand():
    per_slot = table().drop_duplicates("slot")["mismatch"].to_numpy()
    # slot 0: v/N = (2, 1, 1)/4, r/R = (1, 0, 2)/3: 1/6 + 1/4 + 5/12 = 5/6
    assert per_slot[0] == pytest.approx(5 / 6)
    assert math.isnan(per_slot[1])  # N = 0
    assert math.isnan(per_slot[2])  # R = 0
    assert per_slot[3] == pytest.approx(0.0)  # both all in region 1


def test_the_order_of_the_requests_does_not_matter():
    times = np.array([t for t, _ in REQUESTS])
    regions = np.array([j for _, j in REQUESTS])
    order = np.argsort(-times)
    again = slot_table(STARTS, VACANT, times[order], regions[order], PERIOD_S)
    pd.testing.assert_frame_equal(again, table())


def test_no_request_at_all_gives_nan_everywhere_and_zero_counts():
    t = slot_table(STARTS, VACANT, np.zeros(0), np.zeros(0, dtype=np.int64), PERIOD_S)
    assert t["requests"].tolist() == [0] * 12
    assert t["mismatch"].isna().all()


def test_supply_demand_mismatch_bounds_and_shape_check():
    assert supply_demand_mismatch(np.array([3, 0]), np.array([0, 5])) == pytest.approx(2.0)
    assert supply_demand_mismatch(np.array([1, 1]), np.array([4, 4])) == pytest.approx(0.0)
    assert math.isnan(supply_demand_mismatch(np.array([0, 0]), np.array([0, 0])))
    with pytest.raises(ValueError, match="shapes differ"):
        supply_demand_mismatch(np.array([1, 1]), np.array([1, 1, 1]))


def test_no_slot_is_an_empty_table_and_requests_in_no_region_are_not_counted():
    from rhcsumo.output.metrics import slot_table

    empty = slot_table(np.zeros(0), np.zeros((0, 3)), np.array([5.0]), np.array([1]), 600.0)
    assert empty.empty and list(empty.columns) == SLOT_COLUMNS
    one = slot_table(
        np.array([0.0]), np.array([[1, 1, 0]]), np.array([5.0, 6.0]), np.array([-1, 2]), 600.0
    )
    assert one["requests"].tolist() == [0, 0, 1]  # the -1 is not the last region's


def test_each_mismatch_form_pairs_its_supply_with_its_demand():
    starts = np.array([0.0, 600.0])
    vacant = np.array([[4, 0], [2, 2]])
    plan = np.array([[2.0, 2.0], [1.0, 3.0]])
    after = np.array([[3.0, 1.0], [np.nan, np.nan]])  # no plan tick in slot 1: undefined
    predicted = np.array([[1.0, 1.0], [0.0, 4.0]])
    # realised: slot 0 one request in each region, slot 1 two in region 0
    t = slot_table(
        starts,
        vacant,
        np.array([10.0, 20.0, 700.0, 800.0]),
        np.array([0, 1, 0, 0]),
        600.0,
        supply={"plan": plan, "after": after},
        predicted=predicted,
        weight=np.array([4.0, 4.0]),
    )
    per_slot = t.drop_duplicates("slot").set_index("slot")
    assert per_slot.loc[0, "mismatch_plan_predicted"] == pytest.approx(0.0)
    assert per_slot.loc[1, "mismatch_plan_predicted"] == pytest.approx(0.5)  # |1/4-0|+|3/4-1|
    assert per_slot.loc[0, "mismatch_start_realised"] == pytest.approx(1.0)  # |1-1/2|+|0-1/2|
    assert per_slot.loc[1, "mismatch_start_realised"] == pytest.approx(1.0)  # |1/2-1|+|1/2-0|
    assert per_slot.loc[0, "mismatch_after_realised"] == pytest.approx(0.5)
    assert np.isnan(per_slot.loc[1, "mismatch_after_realised"])
    assert np.isnan(per_slot.loc[0, "mismatch_mean_realised"])  # not given at all
    assert (t["mismatch"] == t["mismatch_start_realised"]).all()


def test_the_summary_weights_slots_by_their_vacant_taxis_and_names_the_plain_mean():
    from rhcsumo.output.metrics import mismatch_summary

    starts = np.array([0.0, 600.0])
    t = slot_table(
        starts,
        np.array([[3, 0], [1, 0]]),  # slot 0: 3 vacant in region 0; slot 1: 1
        np.array([10.0, 700.0]),
        np.array([0, 1]),  # slot 0 demand in region 0 (mismatch 0), slot 1 in 1 (mismatch 2)
        600.0,
        weight=np.array([3.0, 1.0]),
    )
    out = mismatch_summary(t)
    assert out["mismatch_start_realised_unweighted"] == pytest.approx(1.0)
    assert out["mismatch_start_realised"] == pytest.approx((3 * 0 + 1 * 2) / 4)
    assert out["mismatch_mean"] == pytest.approx(1.0)  # the legacy key: unweighted
    assert np.isnan(out["mismatch_plan_predicted"])  # no plan given
    assert out["mismatch_slots"] == 2
