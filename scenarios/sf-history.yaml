# Learn the paper's demand and mobility model from the cabspotting traces:
#   python -m rhcsumo learn-demand scenarios/sf-history.yaml
# The traces are not part of the project: point history.traces at your own copy (from CRAWDAD,
# epfl/mobility). The model file it writes holds only aggregated estimates.
name: sf-history
regions:
  grid: [4, 4]                            # the paper's 16 equal-area regions
  bbox: [-122.52, 37.70, -122.35, 37.82]  # lon_min, lat_min, lon_max, lat_max: San Francisco
dispatch:
  period_s: 600                           # t2; the mobility matrix is learned per t2 slot
history:
  traces: ../../shared/data/cabspotting   # relative to this file
  slot_s: 3600                            # t1
  bootstrap: 1000
  seed: 0
  model: ../models/sf-4x4-demand.npz
output:
  folder: ../results
