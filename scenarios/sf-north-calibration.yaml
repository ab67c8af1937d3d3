# The base of the plant's calibration (scenarios/calibrate-sf-north.yaml): a weekday evening,
# 17:00-19:00, the traced fleet and requests, background cars, and one dispatcher, nearest:
# every delivered request is held against the traced ride it replays (docs/calibration.md).
# The RHC does not run here, so the committed model serves the plan's r^1 (nothing is learned).
name: sf-north-calibration
simulation:
  begin_s: 61200            # 17:00 (seconds since local midnight of demand.date)
  end_s: 68400              # 19:00
  step_length_s: 1.0
  seed: 7
network:
  path: ../networks/sf-north/sf-north.net.xml.gz   # (c) OpenStreetMap contributors, ODbL
regions:
  grid: [4, 4]
fleet:
  placement: trace
  size: 150
demand:
  kind: trace
  date: 2008-05-19
  fallback: error           # a calibration against the traces needs the traces
  max_snap_m: 150
  max_wait_s: 900
background:
  scale: 1.0
  vehicles_per_hour: 1500
history:
  traces: ../../shared/data/cabspotting
  model: ../models/sf-north-4x4-demand.npz
dispatch:
  period_s: 600
  matching_period_s: 30
dispatchers:
  - kind: nearest
output:
  folder: ../results
