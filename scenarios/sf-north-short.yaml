# The CI variant of sf-north.yaml: the same evening, 15 simulated minutes (17:00-17:15 PDT),
# with the cabspotting taxis and their requests replayed from the traces, and background cars.
#   python -m rhcsumo run scenarios/sf-north-short.yaml    (make test runs it)
#   the fallback model is the one of sf-north.yaml
# Without the traces (a machine without ../shared/data), requests are drawn from the committed
# learned model instead, with a uniform fleet of fleet.size taxis.
name: sf-north-short
simulation:
  begin_s: 61200            # seconds since local midnight of demand.date: 17:00
  end_s: 62100              # 17:15
  step_length_s: 1.0
  seed: 7
network:
  path: ../networks/sf-north/sf-north.net.xml.gz   # (c) OpenStreetMap contributors, ODbL
  speed_limits: us-ca       # the calibrated plant: 25 mph where OSM has no limit (CVC 22352)
  all_way_stops: minor      # and all-way stops at the crossings of minor streets
regions:
  grid: [4, 4]              # the paper's 16 equal-area regions over the network's area
fleet:
  placement: trace          # the taxis in the area at 17:00, where and as the traces say
  size: 150                 # fleet size if the traces are missing
demand:
  kind: trace
  date: 2008-05-20          # a Tuesday
  fallback: model
  max_snap_m: 150           # a pickup farther than this from any road is outside the network
  max_wait_s: 900
background:
  scale: 1.0
  vehicles_per_hour: 1500   # ordinary cars at the profile's peak hour
  routes: traced            # starting and ending where the traced cabs drove
history:
  traces: ../../shared/data/cabspotting
  model: ../models/sf-north-4x4-demand.npz
vehicle_types:             # the drivers, fitted to the traced ride times (docs/calibration.md)
  taxi: {speed_factor: 0.79}
  background: {speed_factor: 0.79}
dispatch:
  period_s: 600             # t2
  matching_period_s: 30
dispatchers:
  - kind: historical        # what the traces show for the same window and fleet (no SUMO)
  - kind: nearest
  - kind: sumo-greedy
    routing_algorithm: CH   # SUMO's greedy dispatch routes every idle taxi to every request
  - kind: rhc
output:
  folder: ../results
