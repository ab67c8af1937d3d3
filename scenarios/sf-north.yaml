# Northern San Francisco on real streets: three weekday evenings, 17:00-17:20 (PDT) on
# 2008-05-20, 21 and 22, with the cabspotting taxis and their requests replayed from the traces,
# and background cars; the comparison gives means with 95% intervals over the three days and
# the paired differences against nearest (docs/replications.md). --dates 2008-05-20 (or
# --set replications.dates=null) runs the one evening of demand.date.
#   python -m rhcsumo run scenarios/sf-north.yaml          (what `make run` runs)
#   python -m rhcsumo learn-demand scenarios/sf-north.yaml (re-learns the fallback model)
# Without the traces (a machine without ../shared/data), requests are drawn from the committed
# learned model instead, with a uniform fleet of fleet.size taxis.
name: sf-north
simulation:
  begin_s: 61200            # seconds since local midnight of demand.date: 17:00
  end_s: 62400              # 17:20: two slots t2; three days of it take about 9 min on 2 cores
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
  model: leave-day-out     # learned without demand.date (cached in .cache/models)
  fallback_model: ../models/sf-north-4x4-demand.npz   # without the traces; learned for
                           # 4 x 4 regions and t2 = 600 s on every day (learn-demand)
vehicle_types:             # the drivers, fitted to the traced ride times (docs/calibration.md)
  taxi: {speed_factor: 0.79}
  background: {speed_factor: 0.79}
dispatch:
  period_s: 600             # t2
  matching_period_s: 30
replications:
  dates: [2008-05-20, 2008-05-21, 2008-05-22]   # Tue, Wed, Thu: each a replication
  seeds: 1                  # per date (simulation.seed, seed+1, ...); --replications K
dispatchers:
  - kind: historical        # what the traces show for the same window and fleet (no SUMO)
  - kind: nearest           # central nearest-taxi matching; vacant taxis park
  - kind: cruise            # vacant taxis cruise at random and take hails within 200 m
  # the paper's RHC (Algorithm 1) every t2; its knobs: horizon_steps (T, 2), alpha_m (3000),
  # beta_per_km (0.005); see the README
  - kind: rhc
  - kind: rhc-no-realtime
  - kind: rhc-oracle
  # To keep make run within 10 minutes, two methods are left to other scenarios: rhc-robust
  # (sf-north-event.yaml, study-robust.yaml: on an ordinary evening its orders equal rhc's) and
  # sumo-greedy (SUMO's own dispatch, twice as slow as the others: sf-north-short.yaml runs it)
output:
  folder: ../results
