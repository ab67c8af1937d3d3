"""All-way stops at minor crossings, and the network with the plant's corrections applied."""

from __future__ import annotations

from pathlib import Path

import pytest

from rhcsumo.network.junctions import all_way_stop_nodes
from rhcsumo.network.osm import build_network
from rhcsumo.network.patched import patched_network
from rhcsumo.sim.sumo_home import ensure_sumo_home
from tests.network.test_osm import BLOCK_OSM

RES, PRIMARY = "highway.residential", "highway.primary"


def test_only_unsignalled_crossings_of_minor_streets_become_all_way_stops():
    nodes = [
        ("a", "priority", [RES, RES, RES, RES]),  # a crossing of residential streets
        ("b", "right_before_left", [RES, RES, "highway.unclassified"]),  # a T
        ("c", "priority", [RES, RES]),  # a bend: two approaches
        ("d", "priority", [RES, RES, PRIMARY]),  # a primary road has the right of way
        ("e", "traffic_light", [RES, RES, RES]),  # signalled
        ("f", "dead_end", [RES, RES, RES]),
    ]
    assert all_way_stop_nodes(nodes) == ["a", "b"]


def _net(path: Path):
    ensure_sumo_home()
    import sumolib

    return sumolib.net.readNet(str(path), withInternal=False)


def test_the_patched_network_keeps_its_edges_and_is_cached(tmp_path: Path):
    osm = tmp_path / "block.osm"
    osm.write_text(BLOCK_OSM, encoding="utf-8")
    source = Path(build_network(osm, tmp_path / "net").network_path)
    assert patched_network(source, "none", "none", tmp_path / "cache") == source
    patched = patched_network(source, "us-ca", "none", tmp_path / "cache")
    assert patched.parent == tmp_path / "cache" / "networks" and patched != source
    before, after = _net(source), _net(patched)
    assert {e.getID() for e in before.getEdges()} == {e.getID() for e in after.getEdges()}
    speeds = {e.getID(): e.getSpeed() for e in after.getEdges()}
    assert speeds["100"] == pytest.approx(11.18)  # untagged South Street: 25 mph
    stamp = patched.stat().st_mtime_ns
    assert patched_network(source, "us-ca", "none", tmp_path / "cache") == patched
    assert patched.stat().st_mtime_ns == stamp  # read from the cache, not made again
    # the block's corners have two approaches each (a bend), so no all-way stop: same speeds
    both = patched_network(source, "us-ca", "minor", tmp_path / "cache")
    assert both != patched
    assert {n.getType() for n in _net(both).getNodes()} == {n.getType() for n in after.getNodes()}


CROSSING_NODES = """<nodes>
  <node id="c" x="0" y="0" type="priority"/>
  <node id="n" x="0" y="100"/><node id="s" x="0" y="-100"/>
  <node id="e" x="100" y="0"/><node id="w" x="-100" y="0"/>
</nodes>"""
TYPES = '<types><type id="highway.residential" priority="3" numLanes="1" speed="13.89"/></types>'


def test_a_crossing_of_residential_streets_becomes_an_all_way_stop(tmp_path: Path):
    import subprocess

    from rhcsumo.sim.sumo_home import sumo_binary

    arms = [("n", "c"), ("c", "n"), ("s", "c"), ("c", "s"), ("e", "c"), ("c", "e")]
    arms += [("w", "c"), ("c", "w")]
    edges = "".join(
        f'<edge id="{a}{b}" from="{a}" to="{b}" type="highway.residential"/>' for a, b in arms
    )
    (tmp_path / "x.nod.xml").write_text(CROSSING_NODES, encoding="utf-8")
    (tmp_path / "x.edg.xml").write_text(f"<edges>{edges}</edges>", encoding="utf-8")
    (tmp_path / "x.typ.xml").write_text(TYPES, encoding="utf-8")
    source = tmp_path / "x.net.xml.gz"
    subprocess.run(
        [
            *(sumo_binary("netconvert"), "-n", "x.nod.xml", "-e", "x.edg.xml"),
            *("-t", "x.typ.xml", "-o", str(source)),
        ],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    types = {n.getID(): n.getType() for n in _net(source).getNodes()}
    assert types["c"] == "priority"
    patched = patched_network(source, "none", "minor", tmp_path / "cache")
    after = {n.getID(): n.getType() for n in _net(patched).getNodes()}
    assert after["c"] == "allway_stop"
    assert {k: v for k, v in after.items() if k != "c"} == {
        k: v for k, v in types.items() if k != "c"
    }


def test_light_cycles_are_rebuilt_with_the_cycle_asked(tmp_path: Path):
    import subprocess

    from rhcsumo.sim.sumo_home import sumo_binary

    grid = tmp_path / "lights.net.xml.gz"
    subprocess.run(
        [
            sumo_binary("netgenerate"),
            "--grid",
            "--grid.number",
            "3",
            "--grid.length",
            "150",
            "--default-junction-type",
            "traffic_light",
            "--output-file",
            str(grid),
        ],
        check=True,
        capture_output=True,
    )

    def cycles(path: Path) -> set[float]:
        return {
            sum(p.duration for p in prog.getPhases())
            for t in _net_programs(path).getTrafficLights()
            for prog in t.getPrograms().values()
        }

    assert cycles(grid) == {90}  # netconvert's and netgenerate's default
    patched = patched_network(grid, "none", "none", tmp_path, tls_cycle_s=60)
    assert cycles(patched) == {60}
    assert {e.getID() for e in _net(patched).getEdges()} == {
        e.getID() for e in _net(grid).getEdges()
    }


def _net_programs(path: Path):
    ensure_sumo_home()
    import sumolib

    return sumolib.net.readNet(str(path), withInternal=False, withPrograms=True)
