"""All-way stops at the unsignalled crossings of minor streets: junction delays the OSM extract
does not carry.

San Francisco controls most crossings of two residential streets with a stop sign on every
approach; OpenStreetMap maps few of them (the sf-north extract tags 12 nodes ``stop=all``), so
netconvert makes such a crossing a ``priority`` junction that one street crosses at speed. A
junction is made SUMO's ``allway_stop`` when (pure, over the network's nodes):

- it has no traffic light and is ``priority``, ``priority_stop`` or ``right_before_left``;
- at least :data:`MIN_APPROACHES` normal edges come into it (a crossing or a T, not a bend);
- every one of them is a minor street (:data:`MINOR_TYPES`).

This is an assumption about the city, not a measured fact; the calibration reports what it
changes on its own (docs/calibration.md).
"""

from __future__ import annotations

from typing import Any

MINOR_TYPES = frozenset(
    {"highway.residential", "highway.unclassified", "highway.living_street", "highway.service"}
)
MIN_APPROACHES = 3
CONVERTED_TYPES = frozenset({"priority", "priority_stop", "right_before_left"})


def all_way_stop_nodes(nodes: list[tuple[str, str, list[str]]]) -> list[str]:
    """The ids of the junctions ``(id, type, [incoming edge types])`` to make all-way stops."""
    return [
        node
        for node, kind, incoming in nodes
        if kind in CONVERTED_TYPES
        and len(incoming) >= MIN_APPROACHES
        and all(t in MINOR_TYPES for t in incoming)
    ]


def net_nodes(net: Any) -> list[tuple[str, str, list[str]]]:
    """``(id, type, [types of the normal edges coming in])`` of a sumolib network's nodes."""
    return [
        (
            n.getID(),
            n.getType(),
            [e.getType() for e in n.getIncoming() if e.getFunction() != "internal"],
        )
        for n in net.getNodes()
    ]


def nodes_xml(node_ids: list[str]) -> str:
    from xml.sax.saxutils import quoteattr

    lines = ["<nodes>"]
    lines += [f'    <node id={quoteattr(node)} type="allway_stop"/>' for node in node_ids]
    lines.append("</nodes>")
    return "\n".join(lines) + "\n"
