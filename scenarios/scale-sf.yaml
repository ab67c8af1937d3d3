# City scale on San Francisco's streets: sf-north with 3,000 taxis and ten times the trace
# demand of a Tuesday evening hour (each trace trip becomes ten requests at its time and place;
# the RHC's forecast is multiplied alike). Without the traces the learned model's rates are
# multiplied instead. The RHC uses the scalable method.
#   python -m rhcsumo run scenarios/scale-sf.yaml
name: scale-sf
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
  size: 3000
  placement: uniform        # the traces hold at most 537 cabs
demand:
  kind: trace
  date: 2008-05-20
  fallback: model
  scale: 10
  max_snap_m: 150
  max_wait_s: 900
background:
  scale: 1.0
  vehicles_per_hour: 1500
  routes: traced            # starting and ending where the traced cabs drove
history:
  traces: ../../shared/data/cabspotting
  model: ../models/sf-north-4x4-demand.npz
vehicle_types:             # the drivers, fitted to the traced ride times (docs/calibration.md)
  taxi: {speed_factor: 0.79}
  background: {speed_factor: 0.79}
dispatch:
  period_s: 600
  matching_period_s: 30
dispatchers:
  - kind: nearest
  - kind: mcf
  # a taxi's share of the mismatch is 1/N: with N = 3,000 a move of d km pays when
  # 2 / N > beta d (here up to about 3 km)
  - {kind: rhc, method: scalable, horizon_steps: 4, alpha_m: 3000, beta_per_km: 0.0002}
output:
  folder: ../results
