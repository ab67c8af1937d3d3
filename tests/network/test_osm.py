"""Building a taxi network from OpenStreetMap: the strongly connected components on hand-made
graphs, and netconvert on a tiny OSM file written here (one block, two-way, plus a one-way spur
that a taxi can enter but never leave)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rhcsumo.errors import NetworkError
from rhcsumo.network.graph import largest_strongly_connected, strongly_connected_components
from rhcsumo.network.osm import REPORT_FILE, BuildReport, build_network, netconvert_error
from rhcsumo.network.road import load_network
from rhcsumo.sim.sumo_home import ensure_sumo_home
from tests.conftest import run_cli

# ---------------------------------------------------------------- strongly connected components


def _components(successors: list[list[int]]) -> set[tuple[int, ...]]:
    return {tuple(c.tolist()) for c in strongly_connected_components(successors)}


def test_cycle_with_a_dead_end_tail() -> None:
    # 0 -> 1 -> 2 -> 0 is a cycle; 2 -> 3 -> 4 leads out of it and never back
    graph = [[1], [2], [0, 3], [4], []]
    assert _components(graph) == {(0, 1, 2), (3,), (4,)}
    assert largest_strongly_connected(graph).tolist() == [0, 1, 2]


def test_two_cycles_joined_one_way_stay_apart() -> None:
    # 0 <-> 1 and 2 -> 3 -> 4 -> 2, with one arc 1 -> 2 between them
    graph = [[1], [0, 2], [3], [4], [2]]
    assert _components(graph) == {(0, 1), (2, 3, 4)}
    assert largest_strongly_connected(graph).tolist() == [2, 3, 4]
    # an arc back makes them one
    graph[4].append(0)
    assert largest_strongly_connected(graph).tolist() == [0, 1, 2, 3, 4]


def test_single_node_and_empty_graph() -> None:
    assert largest_strongly_connected([[]]).tolist() == [0]
    assert largest_strongly_connected([[0]]).tolist() == [0]  # a self-loop
    assert largest_strongly_connected([]).tolist() == []


def test_ties_go_to_the_component_with_the_smallest_node() -> None:
    # {1, 3} and {0, 2}, each a two-way pair, plus {4, 5} reached from both
    graph = [[2, 4], [3, 5], [0], [1], [5], [4]]
    assert _components(graph) == {(0, 2), (1, 3), (4, 5)}
    assert largest_strongly_connected(graph).tolist() == [0, 2]
    # the same graph with the nodes renumbered 0 <-> 1, 2 <-> 3
    graph = [[2, 5], [3, 4], [0], [1], [5], [4]]
    assert largest_strongly_connected(graph).tolist() == [0, 2]


def test_long_chain_and_long_cycle_need_no_recursion() -> None:
    n = 100_000
    chain = [[i + 1] for i in range(n - 1)] + [[]]
    components = strongly_connected_components(chain)
    assert len(components) == n
    assert largest_strongly_connected(chain).tolist() == [0]
    cycle = [[(i + 1) % n] for i in range(n)]
    assert np.array_equal(largest_strongly_connected(cycle), np.arange(n))


def test_components_agree_with_reachability_on_random_graphs() -> None:
    rng = np.random.default_rng(7)
    for _ in range(30):
        n = int(rng.integers(1, 12))
        arcs = rng.random((n, n)) < 0.2
        graph = [np.flatnonzero(row).tolist() for row in arcs]
        reach = arcs | np.eye(n, dtype=bool)
        for _ in range(n):  # transitive closure by repeated squaring
            reach = reach | ((reach.astype(int) @ reach.astype(int)) > 0)
        expected = {tuple(np.flatnonzero(reach[v] & reach[:, v]).tolist()) for v in range(n)}
        assert _components(graph) == expected
        components = strongly_connected_components(graph)
        assert sorted(v for c in components for v in c.tolist()) == list(range(n))


def test_an_arc_to_a_missing_node_is_rejected() -> None:
    with pytest.raises(ValueError, match="node 0 has an arc to 2"):
        strongly_connected_components([[2], []])


# ---------------------------------------------------------------- netconvert on a tiny extract

# One block of about 176 m x 167 m: corners 1 (SW), 2 (SE), 3 (NE), 4 (NW), a shape node in the
# middle of each side, and way 200, one way from corner 2 east to a dead end (node 20). East and
# West Street have another speed limit, so --geometry.remove keeps the corners as junctions.
BLOCK_OSM = """<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="rhcsumo tests">
  <bounds minlat="37.7895" minlon="-122.4205" maxlat="37.7920" maxlon="-122.4160"/>
  <node id="1" lat="37.7900" lon="-122.4200" version="1"/>
  <node id="2" lat="37.7900" lon="-122.4180" version="1"/>
  <node id="3" lat="37.7915" lon="-122.4180" version="1"/>
  <node id="4" lat="37.7915" lon="-122.4200" version="1"/>
  <node id="11" lat="37.7900" lon="-122.4190" version="1"/>
  <node id="12" lat="37.79075" lon="-122.4180" version="1"/>
  <node id="13" lat="37.7915" lon="-122.4190" version="1"/>
  <node id="14" lat="37.79075" lon="-122.4200" version="1"/>
  <node id="20" lat="37.7900" lon="-122.4165" version="1"/>
  <way id="100" version="1"><nd ref="1"/><nd ref="11"/><nd ref="2"/>
    <tag k="highway" v="residential"/><tag k="name" v="South Street"/></way>
  <way id="101" version="1"><nd ref="2"/><nd ref="12"/><nd ref="3"/>
    <tag k="highway" v="residential"/><tag k="name" v="East Street"/>
    <tag k="maxspeed" v="25 mph"/></way>
  <way id="102" version="1"><nd ref="3"/><nd ref="13"/><nd ref="4"/>
    <tag k="highway" v="residential"/><tag k="name" v="North Street"/></way>
  <way id="103" version="1"><nd ref="4"/><nd ref="14"/><nd ref="1"/>
    <tag k="highway" v="residential"/><tag k="name" v="West Street"/>
    <tag k="maxspeed" v="25 mph"/></way>
  <way id="200" version="1"><nd ref="2"/><nd ref="20"/>
    <tag k="highway" v="residential"/><tag k="oneway" v="yes"/><tag k="name" v="Spur Lane"/></way>
</osm>
"""
LOOP_EDGES = {"100", "101", "102", "103", "-100", "-101", "-102", "-103"}
NODE_LONLAT = {"1": (-122.4200, 37.7900), "12": (-122.4180, 37.79075)}


@pytest.fixture(scope="module")
def block(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, BuildReport]:
    folder = tmp_path_factory.mktemp("block")
    osm = folder / "block.osm"
    osm.write_text(BLOCK_OSM, encoding="utf-8")
    out = folder / "net"
    return osm, out, build_network(osm, out)


def _sumolib_net(path: Path) -> Any:
    ensure_sumo_home()
    import sumolib

    return sumolib.net.readNet(str(path), withInternal=False)


def test_block_keeps_the_loop_and_drops_the_spur(block: tuple[Path, Path, BuildReport]) -> None:
    _, out, report = block
    path = out / "block.net.xml.gz"
    assert report.network_path == str(path)
    assert {p.name for p in out.iterdir()} == {REPORT_FILE, "block.net.xml.gz"}
    network = load_network(path)
    assert set(network.edge_ids) == LOOP_EDGES
    # the loop is one strongly connected component (U-turns at corner 2 join both directions)
    assert report.rounds == 1
    assert (report.imported_edges, report.edges, report.dropped_edges) == (9, 8, 1)
    assert report.taxi_edges == report.taxi_stop_edges == network.n_edges == 8
    assert report.junctions == 4 and report.traffic_lights == 0
    assert report.taxi_road_km == pytest.approx(network.edge_length_m.sum() / 1000, abs=1e-3)
    # pass 2 redraws junction 2 without the spur, so the kept edges change length a little
    assert report.road_km + report.dropped_km == pytest.approx(report.imported_km, rel=0.02)
    assert 0.08 < report.dropped_km < 0.14  # the spur: about 130 m less the junction
    lon0, lat0, lon1, lat1 = report.lonlat_bbox
    assert lon0 == pytest.approx(-122.4200, abs=1e-4) and lon1 == pytest.approx(-122.4180, abs=1e-4)
    assert lat0 == pytest.approx(37.7900, abs=1e-4) and lat1 == pytest.approx(37.7915, abs=1e-4)
    assert report.osm_bounds == (-122.4205, 37.7895, -122.4160, 37.7920)
    assert report.projection.startswith("+proj=utm +zone=10")
    assert report.commands[0].startswith(f"netconvert --osm-files {block[0]} --geometry.remove")
    assert "--keep-edges.input-file" in report.commands[1]


def test_report_file_matches_the_report(block: tuple[Path, Path, BuildReport]) -> None:
    _, out, report = block
    saved = json.loads((out / REPORT_FILE).read_text(encoding="utf-8"))
    assert saved == json.loads(json.dumps(report.to_dict()))
    text = "\n".join(report.lines())
    assert "dropped outside the largest strongly connected component: 1 of 9 edges" in text


def test_lonlat_of_osm_nodes_lands_on_their_roads(block: tuple[Path, Path, BuildReport]) -> None:
    from sumolib.geomhelper import distancePointToPolygon

    net = _sumolib_net(block[1] / "block.net.xml.gz")
    # corner 1 is junction "1"
    x, y = net.convertLonLat2XY(*NODE_LONLAT["1"])
    assert np.hypot(*np.subtract((x, y), net.getNode("1").getCoord()[:2])) < 1.0
    # node 12, halfway along East Street (way 101), is on edge 101 or its reverse -101
    x, y = net.convertLonLat2XY(*NODE_LONLAT["12"])
    distance = {e.getID(): distancePointToPolygon((x, y), e.getShape()) for e in net.getEdges()}
    nearest = min(distance, key=distance.__getitem__)
    assert nearest in {"101", "-101"} and distance[nearest] < 5.0


def test_name_option_and_rebuild_replace_the_output(tmp_path: Path) -> None:
    osm = tmp_path / "block.osm"
    osm.write_text(BLOCK_OSM, encoding="utf-8")
    build_network(osm, tmp_path / "out", name="one-block")
    report = build_network(osm, tmp_path / "out", name="one-block")  # again, over the first
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert names == {REPORT_FILE, "one-block.net.xml.gz"}
    assert report.edges == 8


def test_missing_osm_file_is_named(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.osm"
    with pytest.raises(NetworkError, match=f"^OSM file not found: {missing}$"):
        build_network(missing, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_osm_file_without_roads_is_named(tmp_path: Path) -> None:
    osm = tmp_path / "houses.osm"
    osm.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6">\n'
        '  <node id="1" lat="37.79" lon="-122.42"/><node id="2" lat="37.79" lon="-122.419"/>\n'
        '  <way id="5"><nd ref="1"/><nd ref="2"/><tag k="building" v="yes"/></way>\n</osm>\n',
        encoding="utf-8",
    )
    with pytest.raises(NetworkError) as caught:
        build_network(osm, tmp_path / "out")
    message = str(caught.value)
    assert message.startswith(f"{osm}: no road that a taxi can use in this extract")
    assert "\n" not in message
    assert list((tmp_path / "out").iterdir()) == []  # no half-written output


def test_malformed_osm_gives_netconvert_s_error_on_one_line(tmp_path: Path) -> None:
    osm = tmp_path / "broken.osm"
    osm.write_text('<osm version="0.6"><node id="1" lat=', encoding="utf-8")
    with pytest.raises(NetworkError, match=r"broken\.osm: netconvert failed: .*line/column"):
        build_network(osm, tmp_path / "out")


def test_netconvert_error_picks_the_last_error_with_its_details() -> None:
    stderr = (
        "Warning: something minor.\n"
        "Error: Could not open osm-file 'x.osm'.\n"
        "Error: attribute value expected\n In file 'x.osm'\n At line/column 2/23.\n\n"
        "Quitting (on error).\n"
    )
    assert (
        netconvert_error(stderr)
        == "attribute value expected (In file 'x.osm', At line/column 2/23.)"
    )
    assert netconvert_error("Warning: a\nsegmentation fault\nQuitting (on error).\n") == (
        "segmentation fault"
    )
    assert netconvert_error("") == ""


# ---------------------------------------------------------------- command line


def test_cli_builds_and_prints_the_report(tmp_path: Path) -> None:
    osm = tmp_path / "block.osm"
    osm.write_text(BLOCK_OSM, encoding="utf-8")
    done = run_cli("build-network", str(osm), "--out", str(tmp_path / "out"), timeout=120)
    assert done.returncode == 0, done.stderr
    assert "edges: 8 (" in done.stdout
    assert "1 of 9 edges" in done.stdout
    assert f"network: {tmp_path / 'out' / 'block.net.xml.gz'}" in done.stdout
    assert (tmp_path / "out" / REPORT_FILE).is_file()


def test_cli_missing_file_is_one_line_and_status_2(tmp_path: Path) -> None:
    done = run_cli("build-network", str(tmp_path / "no.osm"), "--out", str(tmp_path), timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"error: OSM file not found: {tmp_path / 'no.osm'}"]
    assert done.stdout == ""


def test_speed_limits_pass_changes_only_the_untagged_streets(tmp_path: Path) -> None:
    osm = tmp_path / "block.osm"
    osm.write_text(BLOCK_OSM, encoding="utf-8")
    plain = _sumolib_net(Path(build_network(osm, tmp_path / "plain").network_path))
    report = build_network(osm, tmp_path / "ca", speed_limits="us-ca")
    limited = _sumolib_net(Path(report.network_path))
    before = {e.getID(): e.getSpeed() for e in plain.getEdges()}
    after = {e.getID(): e.getSpeed() for e in limited.getEdges()}
    assert set(after) == set(before) == LOOP_EDGES  # the same edges
    # South and North Street have no maxspeed: SUMO's 50 km/h becomes California's 25 mph;
    # East and West Street are tagged 25 mph and stay as they are
    for edge in ("100", "-100", "102", "-102"):
        assert before[edge] == pytest.approx(13.89) and after[edge] == pytest.approx(11.18)
    for edge in ("101", "-101", "103", "-103"):
        assert before[edge] == after[edge] == pytest.approx(11.18)
    assert report.speed_limits == "us-ca" and report.speed_limited_edges == 4
    assert "--edge-files" in report.commands[-1]
    assert "speed limits where OSM has none: us-ca (4 edges" in "\n".join(report.lines())
