# Smoke scenario: one simulated hour on the 5x5 generated grid, 30 taxis, ~600 requests.
# Run it with:  python -m rhcsumo run scenarios/grid-smoke.yaml
name: grid-smoke
simulation:
  begin_s: 0
  end_s: 3600
  step_length_s: 1.0
  seed: 7
network:
  path: ../networks/grid/grid.net.xml.gz
regions:
  grid: [2, 2]              # rows x cols over the network's bounding box
fleet:
  size: 30
  placement: uniform        # a random drivable edge per taxi, from the seed
demand:
  kind: poisson
  # requests per hour in each region (row-major from the south-west corner); 600 in all
  rate_per_region_per_hour: [240, 160, 120, 80]
  destination: uniform      # destination region uniform, then a random edge in it
  min_trip_distance_m: 300
  max_wait_s: 600           # a passenger still unassigned after this gives up (unserved)
dispatch:
  period_s: 300             # t2: the slot over which supply-demand mismatch is measured
  matching_period_s: 30
dispatchers:
  - kind: nearest
  - kind: sumo-greedy
output:
  folder: ../results
