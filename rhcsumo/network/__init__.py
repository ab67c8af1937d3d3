"""The road network and its geography (stage 2): SUMO networks read or generated
(:mod:`~rhcsumo.network.road`), built from OpenStreetMap (:mod:`~rhcsumo.network.osm`,
:mod:`~rhcsumo.network.graph`), lon/lat geography (:mod:`~rhcsumo.network.geo`), the
regions of the dispatch (:mod:`~rhcsumo.network.regions`), and the plant's corrections of a
network (speed limits :mod:`~rhcsumo.network.speeds`, all-way stops
:mod:`~rhcsumo.network.junctions`, applied by :mod:`~rhcsumo.network.patched`)."""
