"""Background traffic from randomTrips: the hourly pieces (pure) and generated route files on the
5x5 test grid, including one short SUMO run (a subprocess, never libsumo in this process)."""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from rhcsumo.demand.background import (
    BACKGROUND_TYPE,
    ROUTE_FILE,
    WEEKDAY_PROFILE,
    BackgroundRoutes,
    background_command,
    departures_per_hour,
    write_background_routes,
)
from rhcsumo.errors import ConfigError, NetworkError, SimulationError
from rhcsumo.sim.sumo_home import sumo_binary
from tests.conftest import GRID_NET

H = 3600.0
# A window that starts and ends inside an hour: 07:30 to 09:15.
BEGIN_S, END_S = 7.5 * H, 9.25 * H
PEAK_VEH_PER_H = 600.0
SEED = 3


def _vehicles(path: Path) -> list[ET.Element]:
    return list(ET.parse(path).getroot().iter("vehicle"))


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> BackgroundRoutes:
    out = tmp_path_factory.mktemp("bg")
    result = write_background_routes(
        GRID_NET, out, BEGIN_S, END_S, PEAK_VEH_PER_H, WEEKDAY_PROFILE, 1.0, SEED
    )
    assert result is not None
    return result


# ---------------------------------------------------------------------- the profile and pieces


def test_weekday_profile_is_a_weekday_shape() -> None:
    p = WEEKDAY_PROFILE
    assert len(p) == 24
    assert max(p) == 1.0
    assert min(p) > 0
    assert max(p[0:6]) < 0.3  # night
    assert p[8] == 1.0 and p[17] == 1.0  # AM and PM peaks
    assert p[12] < p[8] and p[12] < p[17]


def test_pieces_of_a_window_crossing_hours() -> None:
    profile = [float(h) for h in range(24)]  # weight = hour index, to see which hour is used
    pieces = departures_per_hour(17.5 * H, 19.25 * H, 100.0, profile, 0.5)
    assert pieces == [
        (63000.0, 64800.0, 100.0 * 17 * 0.5),  # 17:30-18:00
        (64800.0, 68400.0, 100.0 * 18 * 0.5),  # 18:00-19:00
        (68400.0, 69300.0, 100.0 * 19 * 0.5),  # 19:00-19:15
    ]


def test_pieces_wrap_midnight() -> None:
    profile = [float(h) for h in range(24)]
    pieces = departures_per_hour(23.5 * H, 25.25 * H, 10.0, profile, 1.0)
    assert pieces == [
        (84600.0, 86400.0, 230.0),  # 23:30-24:00: hour 23
        (86400.0, 90000.0, 0.0),  # 00:00-01:00 of the next day: hour 0 (weight 0)
        (90000.0, 90900.0, 10.0),  # 01:00-01:15: hour 1
    ]


def test_pieces_on_whole_hours_and_empty_window() -> None:
    assert departures_per_hour(8 * H, 10 * H, 100.0, WEEKDAY_PROFILE, 1.0) == [
        (8 * H, 9 * H, 100.0 * WEEKDAY_PROFILE[8]),
        (9 * H, 10 * H, 100.0 * WEEKDAY_PROFILE[9]),
    ]
    assert departures_per_hour(5 * H, 5 * H, 100.0, WEEKDAY_PROFILE, 1.0) == []


@pytest.mark.parametrize(
    ("begin_s", "end_s", "rate", "profile", "scale", "match"),
    [
        (0.0, 60.0, 1.0, [1.0] * 23, 1.0, "24 hourly weights"),
        (0.0, 60.0, 1.0, [1.0] * 23 + [-1.0], 1.0, ">= 0"),
        (60.0, 0.0, 1.0, [1.0] * 24, 1.0, "begin <= end"),
        (0.0, 60.0, -5.0, [1.0] * 24, 1.0, ">= 0"),
        (0.0, 60.0, 5.0, [1.0] * 24, float("nan"), ">= 0"),
    ],
)
def test_pieces_reject_bad_inputs(
    begin_s: float, end_s: float, rate: float, profile: list[float], scale: float, match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        departures_per_hour(begin_s, end_s, rate, profile, scale)


def test_command_is_one_randomtrips_call() -> None:
    command = background_command(
        Path("n.net.xml"),
        Path("r.rou.xml"),
        3600.0,
        10800.0,
        [1800.0, 450.5],
        7,
        trips_file=Path("t.xml"),
        random_trips=Path("/sumo/tools/randomTrips.py"),
        python="py",
    )
    assert command[:2] == ["py", "/sumo/tools/randomTrips.py"]
    text = " ".join(command)
    for option in (
        "--net-file n.net.xml",
        "--output-trip-file t.xml",
        "--route-file r.rou.xml",
        "--no-validate",
        "--vehicle-class passenger",
        "--fringe-factor 5",
        "--min-distance 300",
        "--seed 7",
        "--begin 3600 --end 10800",
        "--insertion-rate 1800 450.5",
    ):
        assert option in text
    assert "--threads" not in command
    one_rate = background_command(
        Path("n"), Path("r"), 0, 60, 120.0, 1, trips_file=Path("t"), random_trips=Path("rt")
    )
    assert one_rate[one_rate.index("--insertion-rate") + 1 :] == ["120"]


# ---------------------------------------------------------------------- disabled and errors


def test_scale_zero_or_no_traffic_writes_nothing(tmp_path: Path) -> None:
    missing = tmp_path / "not-needed.net.xml"  # disabled background never reads the network
    assert write_background_routes(missing, tmp_path, 0, H, 2000, WEEKDAY_PROFILE, 0.0, 1) is None
    assert write_background_routes(missing, tmp_path, 0, H, 0.0, WEEKDAY_PROFILE, 1.0, 1) is None
    night_off = [0.0] * 6 + [1.0] * 18
    assert write_background_routes(missing, tmp_path, 0, 6 * H, 2000, night_off, 1.0, 1) is None
    assert list(tmp_path.iterdir()) == []


def test_missing_network_names_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.net.xml.gz"
    with pytest.raises(NetworkError, match=re.escape(str(missing))):
        write_background_routes(missing, tmp_path / "out", 0, H, 100, WEEKDAY_PROFILE, 1.0, 1)


def test_randomtrips_failure_is_one_line_and_leaves_no_file(tmp_path: Path) -> None:
    broken = tmp_path / "broken.net.xml"
    broken.write_text("<net></net>\n", encoding="utf-8")
    out = tmp_path / "out"
    with pytest.raises(SimulationError, match=r"randomTrips failed on .*broken\.net\.xml") as info:
        write_background_routes(broken, out, 0, H, 100, WEEKDAY_PROFILE, 1.0, 1)
    assert "\n" not in str(info.value)
    assert list(out.iterdir()) == []  # no route file, no temporary folder


# ---------------------------------------------------------------------- generated routes


def test_counts_per_hour_follow_the_rates(generated: BackgroundRoutes) -> None:
    """Departures are equidistant within each hour (period 3600 / rate, from the full hour), so
    an interval of length L holds floor or ceil of L / period of them; randomTrips writes times
    with two decimals, which can move one departure at an hour boundary across it. Hence at most
    2 off per piece, and no Poisson noise to allow for. The grid is strongly connected, so
    duarouter drops nothing."""
    assert [(start, stop) for start, stop, _ in generated.pieces] == [
        (27000.0, 28800.0),
        (28800.0, 32400.0),
        (32400.0, 33300.0),
    ]
    assert generated.dropped == 0
    for (start, stop, rate), count in zip(generated.pieces, generated.per_hour, strict=True):
        assert abs(count - rate * (stop - start) / H) <= 2
    assert sum(generated.per_hour) == generated.vehicles
    assert abs(generated.vehicles - generated.expected_vehicles) <= 2 * len(generated.pieces)
    assert generated.expected_vehicles == pytest.approx(
        PEAK_VEH_PER_H * (0.5 * WEEKDAY_PROFILE[7] + WEEKDAY_PROFILE[8] + 0.25 * WEEKDAY_PROFILE[9])
    )
    assert len(generated.commands) == 1 and generated.elapsed_s > 0


def test_route_file_is_sorted_in_window_with_unique_bg_ids(generated: BackgroundRoutes) -> None:
    assert generated.path.name == ROUTE_FILE
    assert sorted(p.name for p in generated.path.parent.iterdir()) == [ROUTE_FILE]
    root = ET.parse(generated.path).getroot()
    types = root.findall("vType")
    assert [(t.get("id"), t.get("vClass")) for t in types] == [(BACKGROUND_TYPE, "passenger")]
    vehicles = _vehicles(generated.path)
    assert len(vehicles) == generated.vehicles
    departs = [float(v.attrib["depart"]) for v in vehicles]
    assert departs == sorted(departs)
    assert BEGIN_S <= departs[0] and departs[-1] < END_S
    ids = [v.attrib["id"] for v in vehicles]
    assert len(set(ids)) == len(ids)
    assert all(i.startswith("bg") for i in ids)
    assert {v.attrib["type"] for v in vehicles} == {BACKGROUND_TYPE}
    assert all(v.find("route").get("edges") for v in vehicles)  # type: ignore[union-attr]


def test_same_seed_same_bytes_other_seed_other_traffic(
    generated: BackgroundRoutes, tmp_path: Path
) -> None:
    args = (BEGIN_S, END_S, PEAK_VEH_PER_H, WEEKDAY_PROFILE, 1.0)
    again = write_background_routes(GRID_NET, tmp_path / "again", *args, SEED)
    other = write_background_routes(GRID_NET, tmp_path / "other", *args, SEED + 1)
    assert again is not None and other is not None
    assert again.path.read_bytes() == generated.path.read_bytes()
    assert other.path.read_bytes() != generated.path.read_bytes()
    routes = [v.find("route").get("edges") for v in _vehicles(generated.path)]  # type: ignore[union-attr]
    other_routes = [v.find("route").get("edges") for v in _vehicles(other.path)]  # type: ignore[union-attr]
    assert routes != other_routes


@pytest.mark.slow
def test_sumo_runs_the_routes(tmp_path: Path) -> None:
    """Ten minutes of departures at 08:00, simulated until all have arrived (grid trips take a
    few minutes): every vehicle is inserted and has a tripinfo."""
    begin_s, end_s = 8 * H, 8 * H + 600
    routes = write_background_routes(
        GRID_NET, tmp_path, begin_s, end_s, PEAK_VEH_PER_H, WEEKDAY_PROFILE, 1.0, SEED
    )
    assert routes is not None and routes.vehicles > 50
    tripinfo, stats = tmp_path / "tripinfo.xml", tmp_path / "stats.xml"
    options = {
        "--net-file": GRID_NET,
        "--route-files": routes.path,
        "--begin": f"{begin_s:g}",
        "--end": f"{end_s + 1800:g}",
        "--tripinfo-output": tripinfo,
        "--statistic-output": stats,
    }
    run = subprocess.run(
        [sumo_binary("sumo"), *(str(x) for pair in options.items() for x in pair), "--no-step-log"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert "Error" not in run.stderr
    counts = ET.parse(stats).getroot().find("vehicles")
    assert counts is not None
    assert int(counts.attrib["loaded"]) == routes.vehicles
    assert int(counts.attrib["inserted"]) == routes.vehicles
    arrived = ET.parse(tripinfo).getroot().findall("tripinfo")
    assert len(arrived) == int(counts.attrib["inserted"])
    assert {t.get("vType") for t in arrived} == {BACKGROUND_TYPE}


def test_the_background_vtype_takes_the_scenarios_attributes() -> None:
    from rhcsumo.demand.background import _routes_xml

    root = ET.fromstring(_routes_xml([(0.0, "a b")], {"speedFactor": "0.9", "tau": "1.5"}))
    vtype = root.find("vType")
    assert vtype.get("speedFactor") == "0.9" and vtype.get("tau") == "1.5"
    assert ET.fromstring(_routes_xml([(0.0, "a b")])).find("vType").get("speedFactor") is None
