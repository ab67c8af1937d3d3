"""Speed limits where OSM has none: which edges change, and the build's last pass."""

from __future__ import annotations

import pytest

from rhcsumo.errors import NetworkError
from rhcsumo.network.speeds import MPH, SPEED_LIMITS, speed_patch, type_speeds

DEFAULTS = {"highway.residential": 13.89, "highway.tertiary": 22.22, "highway.motorway": 39.44}


def test_only_edges_at_their_types_default_get_the_legal_limit():
    edges = [
        ("a", "highway.residential", 13.89, 100.0),  # untagged: SUMO's 50 km/h
        ("b", "highway.residential", 11.18, 200.0),  # tagged 25 mph already
        ("c", "highway.tertiary", 22.22, 300.0),  # untagged: SUMO's 80 km/h
        ("d", "highway.tertiary", 13.41, 400.0),  # tagged 30 mph
        ("e", "highway.motorway", 39.44, 1000.0),  # untagged motorway
        ("f", "highway.service", 5.56, 50.0),  # not in the table
        ("g", "highway.living_street", 2.78, 50.0),
    ]
    patch = speed_patch(edges, DEFAULTS, "us-ca")
    assert dict(patch.edges) == {
        "a": pytest.approx(25 * MPH, abs=0.01),
        "c": pytest.approx(25 * MPH, abs=0.01),
        "e": pytest.approx(65 * MPH, abs=0.01),
    }
    assert patch.km_by_type == {
        "highway.motorway": 1.0,
        "highway.residential": 0.1,
        "highway.tertiary": 0.3,
    }
    assert '<edge id="a" speed="11.18"/>' in patch.patch_xml()
    assert speed_patch(edges, DEFAULTS, "none").edges == ()


def test_an_unknown_table_names_the_known_ones():
    with pytest.raises(NetworkError, match="choose one of: none, us-ca"):
        speed_patch([], DEFAULTS, "us-ny")


def test_the_us_ca_table_is_californias_prima_facie_limit():
    table = SPEED_LIMITS["us-ca"]
    assert table["highway.residential"] == table["highway.primary"] == 11.18
    assert "highway.motorway_link" not in table and "highway.service" not in table


def test_sumos_type_map_is_read(tmp_path):
    typemap = tmp_path / "t.typ.xml"
    typemap.write_text(
        '<types><type id="highway.residential" speed="13.89" numLanes="1"/>'
        '<type id="railway.rail" numLanes="1"/></types>'
    )
    assert type_speeds(typemap) == {"highway.residential": 13.89}
    with pytest.raises(NetworkError, match="type map"):
        type_speeds(tmp_path / "missing.typ.xml")


def test_the_scenario_key_offers_exactly_the_speed_tables_there_are():
    # the config cannot import the network package (it is upstream of it): the two lists are
    # kept apart, and this keeps them equal
    import typing

    from rhcsumo.config.sections import NetworkConfig
    from rhcsumo.network.speeds import SPEED_LIMIT_NAMES

    annotation = NetworkConfig.model_fields["speed_limits"].annotation
    choices = {a for arg in typing.get_args(annotation) for a in typing.get_args(arg)}
    assert choices == set(SPEED_LIMIT_NAMES)
