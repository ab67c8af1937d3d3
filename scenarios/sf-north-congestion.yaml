# The congestion the fleet causes, on the calibrated plant (docs/calibration.md#congestion):
# nearest against rhc, paired by date, on five weekdays 17:00-18:00 with background cars. The
# comparison's rows "background cars [km/h]", "per background car [s]" and "taxis [km/h]" give
# each method's mean with its 95% interval and rhc's paired difference against nearest.
#   python -m rhcsumo run scenarios/sf-north-congestion.yaml        (today's demand)
#   python -m rhcsumo run scenarios/sf-north-congestion.yaml --set demand.scale=3 \
#       --set fleet.size=660                                         (three times the demand)
# The fleet is uniform, of about the traced cabs in service at 17:00-18:00 (220) times the
# demand scale: the traces hold one fleet, and each traced shift cannot be copied in place.
name: sf-north-congestion
simulation:
  begin_s: 61200            # 17:00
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
  placement: uniform
  size: 220                 # times demand.scale
demand:
  kind: trace
  date: 2008-05-20
  fallback: model
  scale: 1.0
  max_snap_m: 150
  max_wait_s: 900
background:
  scale: 1.0
  vehicles_per_hour: 1500
  routes: traced            # starting and ending where the traced cabs drove
history:
  traces: ../../shared/data/cabspotting
  model: leave-day-out     # learned without demand.date (cached in .cache/models)
  fallback_model: ../models/sf-north-4x4-demand.npz
vehicle_types:             # the drivers, fitted to the traced ride times (docs/calibration.md)
  taxi: {speed_factor: 0.79}
  background: {speed_factor: 0.79}
dispatch:
  period_s: 600             # t2
  matching_period_s: 30
replications:
  dates: [2008-05-20, 2008-05-21, 2008-05-22, 2008-05-27, 2008-05-28]
dispatchers:
  - kind: nearest
  - kind: rhc
output:
  folder: ../results
