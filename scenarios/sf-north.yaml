# Northern San Francisco on real streets: a weekday evening, 2008-05-20 17:00-19:00 (PDT),
# with the cabspotting taxis and their requests replayed from the traces, and background cars.
#   python -m rhcsumo run scenarios/sf-north.yaml          (what `make run` runs)
#   python -m rhcsumo learn-demand scenarios/sf-north.yaml (re-learns the fallback model)
# Without the traces (a machine without ../shared/data), requests are drawn from the committed
# learned model instead, with a uniform fleet of fleet.size taxis.
name: sf-north
simulation:
  begin_s: 61200            # seconds since local midnight of demand.date: 17:00
  end_s: 68400              # 19:00
  step_length_s: 1.0
  seed: 7
network:
  path: ../networks/sf-north/sf-north.net.xml.gz   # (c) OpenStreetMap contributors, ODbL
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
history:
  traces: ../../shared/data/cabspotting
  model: leave-day-out     # learned without demand.date (cached in .cache/models)
  fallback_model: ../models/sf-north-4x4-demand.npz   # without the traces; learned for
                           # 4 x 4 regions and t2 = 600 s on every day (learn-demand)
dispatch:
  period_s: 600             # t2
  matching_period_s: 30
dispatchers:
  - kind: historical        # what the traces show for the same window and fleet (no SUMO)
  - kind: nearest           # central nearest-taxi matching; vacant taxis park
  - kind: cruise            # vacant taxis cruise at random and take hails within 200 m
  - kind: sumo-greedy
    routing_algorithm: CH   # SUMO's greedy dispatch routes every idle taxi to every request
  # the paper's RHC (Algorithm 1) every t2; its knobs: horizon_steps (T, 2), alpha_m (3000),
  # beta_per_km (0.005); see the README
  - kind: rhc
  - kind: rhc-no-realtime
  - kind: rhc-oracle
  - kind: rhc-robust
output:
  folder: ../results
