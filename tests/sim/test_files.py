"""SUMO's files: the command line and the fleet's route file."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from rhcsumo.sim.files import write_fleet_routes


def test_gui_switch_starts_sumo_gui(tmp_path) -> None:
    from rhcsumo.sim.files import sumo_command

    plain = sumo_command(tmp_path / "n.net.xml", [], 1, 0, 10, 1, tmp_path, [])
    gui = sumo_command(tmp_path / "n.net.xml", [], 1, 0, 10, 1, tmp_path, [], gui=True)
    assert Path(plain[0]).name == "sumo" and Path(gui[0]).name == "sumo-gui"
    assert plain[plain.index("--seed") + 1] == "1"
    assert plain[plain.index("--device.taxi.dispatch-algorithm") + 1] == "traci"
    greedy = sumo_command(
        tmp_path / "n.net.xml",
        [],
        1,
        0,
        10,
        1,
        tmp_path,
        ["--device.taxi.dispatch-algorithm", "greedy"],
    )
    assert greedy.count("--device.taxi.dispatch-algorithm") == 1


def test_the_fleet_file_names_the_idle_algorithm(tmp_path) -> None:
    def idle_param(path: Path) -> str:
        params = {p.get("key"): p.get("value") for p in ET.parse(path).getroot().iter("param")}
        return params["device.taxi.idle-algorithm"]

    path = tmp_path / "fleet.rou.xml"
    write_fleet_routes(path, ["t0", "t1"], ["a", "b"], [5.0, 0.0], 4, 10, 30)
    assert idle_param(path) == "stop"
    vehicles = [(v.get("id"), v.get("depart")) for v in ET.parse(path).getroot().iter("vehicle")]
    assert vehicles == [("t1", "0.00"), ("t0", "5.00")]  # in order of departure
    write_fleet_routes(path, ["t0"], ["a"], 0.0, 4, 10, 30, idle_algorithm="randomCircling")
    assert idle_param(path) == "randomCircling"
    with pytest.raises(ValueError, match=r"one of stop, randomCircling \(got 'taxistand'\)"):
        write_fleet_routes(path, ["t0"], ["a"], 0.0, 4, 10, 30, idle_algorithm="taxistand")


def test_vehicle_types_of_a_scenario_reach_the_taxis_vtype(tmp_path) -> None:
    from rhcsumo.config.sections import VehicleTypeConfig

    cfg = VehicleTypeConfig(speed_factor=0.8, sigma=0.7)
    assert cfg.sumo_attributes() == {"speedFactor": "0.8", "sigma": "0.7"}
    assert VehicleTypeConfig().sumo_attributes() == {}  # SUMO's own defaults
    path = tmp_path / "fleet.rou.xml"
    write_fleet_routes(path, ["t0"], ["a"], 0.0, 4, 10, 30, vtype_attributes=cfg.sumo_attributes())
    vtype = ET.parse(path).getroot().find("vType")
    assert vtype.get("speedFactor") == "0.8" and vtype.get("sigma") == "0.7"
    assert vtype.get("vClass") == "taxi"
