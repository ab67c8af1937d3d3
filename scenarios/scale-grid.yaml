# City scale on a generated city: 50 x 50 junctions (9,800 edges, 9.8 x 9.8 km), 100 regions,
# 10,000 taxis, about 11,900 requests in one simulated hour, centred on a busy downtown
# (40 to 378 requests per region and hour; row-major from the south-west corner).
# The RHC uses the scalable method (the paper's LP has 4 million variables here).
#   python -m rhcsumo run scenarios/scale-grid.yaml
name: scale-grid
simulation:
  begin_s: 0
  end_s: 3600
  step_length_s: 1.0
  seed: 11
network:
  generator: {kind: grid, junctions_x: 50, junctions_y: 50, block_length_m: 200, lanes: 1}
regions:
  grid: [10, 10]
fleet:
  size: 10000
  placement: uniform
demand:
  kind: poisson
  rate_per_region_per_hour: [
    40, 40, 40, 40, 41, 41, 42, 42, 41, 41, 40, 40, 41, 42, 44, 46, 48, 48, 46, 44,
    40, 41, 42, 46, 53, 62, 68, 68, 62, 53, 40, 42, 46, 57, 76, 99, 115, 115, 99, 76,
    41, 44, 53, 76, 115, 164, 200, 200, 164, 115, 41, 46, 62, 99, 164, 245, 303, 303, 245, 164,
    42, 48, 68, 115, 200, 303, 378, 378, 303, 200, 42, 48, 68, 115, 200, 303, 378, 378, 303, 200,
    41, 46, 62, 99, 164, 245, 303, 303, 245, 164, 41, 44, 53, 76, 115, 164, 200, 200, 164, 115]
  destination: uniform
  min_trip_distance_m: 500
  max_wait_s: 600
dispatch:
  period_s: 300
  matching_period_s: 30
dispatchers:
  - kind: nearest
  - kind: mcf
  # beta per km is small: the mismatch of one taxi is 1/N of the fleet, so with N = 10,000 a move
  # of d km pays when 2 / N > beta d (here up to 4 km)
  - {kind: rhc, method: scalable, horizon_steps: 4, alpha_m: 3000, beta_per_km: 0.00005}
output:
  folder: ../results
