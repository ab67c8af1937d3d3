# The base scenario of the example studies (study-*.yaml, the paper's Section V-D on sf-north):
# one weekday hour, 17:00-18:00, with the cabspotting taxis and requests replayed from the
# traces and background cars; the studies change the window, the dates and the dispatchers.
#   python -m rhcsumo sweep scenarios/study-beta.yaml && python -m rhcsumo report results/study-beta
name: sf-north-study
simulation:
  begin_s: 61200            # 17:00 (seconds since local midnight of demand.date)
  end_s: 64800              # 18:00
  step_length_s: 1.0
  seed: 7
network:
  path: ../networks/sf-north/sf-north.net.xml.gz   # (c) OpenStreetMap contributors, ODbL
  speed_limits: us-ca       # the calibrated plant: 25 mph where OSM has no limit (CVC 22352)
  all_way_stops: minor      # and all-way stops at the crossings of minor streets
regions:
  grid: [4, 4]
fleet:
  placement: trace
  size: 150                 # fleet size if the traces are missing
demand:
  kind: trace
  date: 2008-05-20          # a Tuesday
  fallback: model
  max_snap_m: 150
  max_wait_s: 900
background:
  scale: 1.0
  vehicles_per_hour: 1500
  routes: traced            # starting and ending where the traced cabs drove
history:
  traces: ../../shared/data/cabspotting
  model: leave-day-out     # learned without demand.date (cached in .cache/models)
  fallback_model: ../models/sf-north-4x4-demand.npz   # without the traces; learned for
                           # 4 x 4 regions and t2 = 600 s on every day (learn-demand)
vehicle_types:             # the drivers, fitted to the traced ride times (docs/calibration.md)
  taxi: {speed_factor: 0.79}
  background: {speed_factor: 0.79}
dispatch:
  period_s: 600             # t2
  matching_period_s: 30
dispatchers:
  - kind: nearest
  - kind: rhc
output:
  folder: ../results
