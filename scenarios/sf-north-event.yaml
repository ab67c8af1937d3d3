# The paper's disruptive event: Saturday 2008-05-31, a Giants home game at AT&T Park (about 1 pm);
# the crowd leaves in the afternoon (trace pickups near the park peak 15:00-18:00). Robust RHC
# (demand as the bootstrap interval) against nominal RHC and no dispatch, 16:00-18:00.
# AT&T Park lies about 400 m east of the network's area: pickups at the park itself are outside
# the network and are not requests here; only the spill-over into the network's south-east region
# (region 3) and the trips that end inside are.
#   python -m rhcsumo run scenarios/sf-north-event.yaml
name: sf-north-event
simulation:
  begin_s: 57600            # seconds since local midnight of demand.date: 16:00
  end_s: 64800              # 18:00
  step_length_s: 1.0
  seed: 7
network:
  path: ../networks/sf-north/sf-north.net.xml.gz   # (c) OpenStreetMap contributors, ODbL
  speed_limits: us-ca       # the calibrated plant: 25 mph where OSM has no limit (CVC 22352)
  all_way_stops: minor      # and all-way stops at the crossings of minor streets
regions:
  grid: [4, 4]              # the paper's 16 equal-area regions over the network's area
fleet:
  placement: trace          # the taxis in the area at the start, where and as the traces say
  size: 150                 # fleet size if the traces are missing
demand:
  kind: trace
  date: 2008-05-31          # a Saturday: Giants home game at AT&T Park (the paper's disruptive event)
  fallback: model
  max_snap_m: 150           # a pickup farther than this from any road is outside the network
  max_wait_s: 900
background:
  scale: 1.0
  vehicles_per_hour: 1500   # ordinary cars at the profile's peak hour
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
  - kind: historical
  - kind: nearest
  - kind: rhc
  - kind: rhc-robust
output:
  folder: ../results
