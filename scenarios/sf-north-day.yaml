# A whole weekday on sf-north, 00:00-24:00 of 2008-05-20, trace-driven, with background cars:
# the memory check of issue 8 (resources.parquet in each run folder records memory every
# simulated minute; the summary has peak_rss_mb). About 15 minutes per dispatcher here.
#   python -m rhcsumo run scenarios/sf-north-day.yaml
name: sf-north-day
simulation:
  begin_s: 0                # 00:00 local time of demand.date
  end_s: 86400              # 24:00: the whole day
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
  model: ../models/sf-north-4x4-demand.npz   # learned for 4 x 4 regions and t2 = 600 s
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
