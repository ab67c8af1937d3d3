# A custom dispatcher run in the harness without editing rhcsumo: idle taxis go to the region
# with the most open requests (examples/busiest_region.py), against the `nearest` baseline,
# on the generated grid with Poisson demand (30 simulated minutes, a few seconds).
#   python -m rhcsumo run examples/busiest-region.yaml
name: busiest-region
simulation: {begin_s: 0, end_s: 1800, step_length_s: 1.0, seed: 7}
network:
  path: ../networks/grid/grid.net.xml.gz
regions:
  grid: [2, 2]
fleet:
  size: 30
demand:
  kind: poisson
  rate_per_region_per_hour: [240, 160, 120, 80]
  max_wait_s: 600
dispatch:
  period_s: 300             # t2: the custom dispatcher's plan is called every 5 minutes
  matching_period_s: 30
dispatchers:
  - kind: nearest
  - kind: custom
    name: busiest
    class: busiest_region.py:BusiestRegionDispatcher   # relative to this file
    options:
      max_taxis: 4
output:
  folder: ../results
