# The paper's own evaluation (Section V), reproduced like for like without SUMO: a trace-driven
# replay of the whole city on the paper's 4 x 4 equal-area grid with all the data set's taxis,
# on every complete weekday of the traces, the whole day; t1 = 1 h, t2 = 10 min, T = 2; alpha
# and beta in degrees of longitude and latitude as the paper's. The model is learned on all
# days, as the paper's was (history.model: leave-day-out learns each day's without it).
#   python -m rhcsumo replay scenarios/paper.yaml        (docs/paper-replay.md)
#   python -m rhcsumo replay scenarios/paper.yaml --set replay.dates=[2008-05-20]
name: paper
regions:
  grid: [4, 4]
  bbox: [-122.52, 37.70, -122.35, 37.82]   # the city box (lon_min, lat_min, lon_max, lat_max)
dispatch:
  period_s: 600             # t2
history:
  traces: ../../shared/data/cabspotting
  slot_s: 3600              # t1
  model: auto               # learned on every day, cached in .cache/models
replay:
  dates: weekdays           # every complete weekday of the traces
  begin_s: 0
  end_s: 86400
  step_s: 60                # the traces' own granularity: taxis move and are matched each minute
  speed_kmh: 20             # the median speed of the traces' vacant taxis while moving
  max_wait_s: 900
dispatchers:
  - kind: historical        # the traces' own record: the paper's "no dispatch"
  - kind: nearest           # no rebalancing in the replay: taxis wait where they drop off
  - kind: rhc-no-realtime   # positions predicted by C, never read after the start
  - kind: rhc               # real-time GPS positions
  - kind: rhc-oracle        # the day's true C
output:
  folder: ../results
