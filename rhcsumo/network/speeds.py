"""Speed limits where OpenStreetMap has none: the last pass of a network build.

netconvert gives an OSM way without a ``maxspeed`` tag the speed of its type in SUMO's
``osmNetconvert.typ.xml``: 50 km/h for a residential street, 80 km/h for a tertiary road and
100 km/h for a secondary or primary road. Those are rural European values; in a US city they
make the plant a third faster than the streets (docs/calibration.md). SUMO's own answer for
German cities is a second type file, ``osmNetconvertUrbanDe.typ.xml``; this module does the same
for a jurisdiction's legal default, on the built network, so that the edges, junctions and
traffic lights stay exactly those of the OSM build.

An edge counts as untagged when its speed equals its type's default in SUMO's type map (within
:data:`SAME_SPEED_MPS`): a tagged limit in mph never does (25 mph is 11.18 m/s, 30 mph 13.41). In
a country that posts km/h, a tagged 50 km/h on a residential street cannot be told from the
default, and gets the table's value too.

The tables (``SPEED_LIMITS``), in m/s by OSM highway type:

- ``us-ca``: California Vehicle Code section 22352(a)(2): 25 mph (11.18 m/s) is the prima facie
  limit on any highway other than a state highway in a business or residence district, which is
  what an untagged San Francisco street is (the state highways through the city, US 101 and CA 1,
  carry their posted limits in OSM). Motorways without a tag get 65 mph (29.06 m/s), the
  maximum of section 22349(a). Links, service roads and living streets keep SUMO's values.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from rhcsumo.errors import NetworkError

MPH = 0.44704  # metres per second

SPEED_LIMITS: dict[str, dict[str, float]] = {
    "us-ca": {
        **{
            f"highway.{kind}": round(25 * MPH, 2)
            for kind in (
                "trunk",
                "trunk_link",
                "primary",
                "primary_link",
                "secondary",
                "secondary_link",
                "tertiary",
                "tertiary_link",
                "unclassified",
                "residential",
            )
        },
        "highway.motorway": round(65 * MPH, 2),
    },
}
SPEED_LIMIT_NAMES = ("none", *SPEED_LIMITS)
SPEED_HELP = (
    "legal default speeds of roads that OSM gives no maxspeed (us-ca: California's 25 mph; "
    "default none: SUMO's type map)"
)

# Speeds in a network file are written to two decimals; a type's default is matched within this.
SAME_SPEED_MPS = 0.006


@dataclass(frozen=True)
class SpeedPatch:
    """What the pass changes: (edge id, new speed in m/s) per edge, in the network's order."""

    table: str
    edges: tuple[tuple[str, float], ...]
    km_by_type: dict[str, float]  # km of the edges changed, per type

    def patch_xml(self) -> str:
        lines = ["<edges>"]
        lines += [
            f'    <edge id={quoteattr(edge)} speed="{speed:.2f}"/>' for edge, speed in self.edges
        ]
        lines.append("</edges>")
        return "\n".join(lines) + "\n"


def sumo_typemap() -> Path:
    """SUMO's OSM type map, which netconvert reads by default (the wheel's copy)."""
    from rhcsumo.sim.sumo_home import ensure_sumo_home

    return ensure_sumo_home() / "data" / "typemap" / "osmNetconvert.typ.xml"


def type_speeds(typemap: Path) -> dict[str, float]:
    """The default speed (m/s) of each type in a netconvert type file."""
    try:
        root = ET.parse(typemap).getroot()
    except (ET.ParseError, OSError) as exc:
        raise NetworkError(f"cannot read netconvert's type map {typemap} ({exc})") from None
    return {
        t.attrib["id"]: float(t.attrib["speed"])
        for t in root.iter("type")
        if "id" in t.attrib and "speed" in t.attrib
    }


def speed_patch(
    edges: list[tuple[str, str, float, float]], defaults: dict[str, float], table: str
) -> SpeedPatch:
    """The edges of ``(id, type, speed m/s, length m)`` whose speed is still their type's
    default, with the table's speed for their type (pure). ``table`` is a name of
    :data:`SPEED_LIMITS`; ``none`` changes nothing."""
    if table not in SPEED_LIMIT_NAMES:
        raise NetworkError(
            f"unknown speed limits {table!r}; choose one of: {', '.join(SPEED_LIMIT_NAMES)}"
        )
    limits = SPEED_LIMITS.get(table, {})
    changed: list[tuple[str, float]] = []
    km: dict[str, float] = {}
    for edge, kind, speed, length in edges:
        default = defaults.get(kind)
        if kind not in limits or default is None or abs(speed - default) > SAME_SPEED_MPS:
            continue
        if abs(limits[kind] - speed) <= SAME_SPEED_MPS:
            continue
        changed.append((edge, limits[kind]))
        km[kind] = km.get(kind, 0.0) + length / 1000
    return SpeedPatch(table, tuple(changed), {k: round(v, 3) for k, v in sorted(km.items())})


def net_edges(net: Any) -> list[tuple[str, str, float, float]]:
    """``(id, type, speed, length)`` of a sumolib network's normal edges."""
    return [
        (e.getID(), e.getType(), e.getSpeed(), e.getLength())
        for e in net.getEdges(withInternal=False)
    ]
