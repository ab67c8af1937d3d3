# Northern San Francisco with demand from a zone-hour table: pickups and drop-offs per zone and
# local hour (examples/sf-north-demand/, an aggregate of the cabspotting traces made by its
# make_sample.py), the way city open-data portals publish ride-hailing demand. Each counted
# pickup becomes a request at a uniform time in its hour, at a point drawn on its zone's
# taxi-usable edges (by length, seeded), to a zone drawn by the hour's drop-offs
# (docs/demand-sources.md). Needs no traces: the RHC's model is learned from the same table.
#   python -m rhcsumo run scenarios/sf-north-zones.yaml
#   python -m rhcsumo learn-demand scenarios/sf-north-zones.yaml   (the model, into results/)
name: sf-north-zones
simulation:
  begin_s: 61200            # 17:00 local time (America/Los_Angeles) on demand.date
  end_s: 64800              # 18:00
  seed: 7
network:
  path: ../networks/sf-north/sf-north.net.xml.gz   # (c) OpenStreetMap contributors, ODbL
  speed_limits: us-ca       # the calibrated plant: 25 mph where OSM has no limit (CVC 22352)
  all_way_stops: minor      # and all-way stops at the crossings of minor streets
regions:                    # the table's own twelve zones are the RHC's regions
  zones: ../examples/sf-north-demand/zones.geojson
  zone_id_field: zone_id
fleet:
  size: 150
demand:
  kind: records
  date: 2008-05-20          # a Tuesday
  source: &table
    format: zone-hours
    path: ../examples/sf-north-demand/zone-hours.csv   # columns date, hour, zone, pickups, dropoffs
    time_zone: America/Los_Angeles
    zone_file: ../examples/sf-north-demand/zones.geojson
    zone_id_field: zone_id
  max_wait_s: 900
history:
  source: *table            # the model is learned from the same table (its 24 days)
  model: leave-day-out      # without demand.date (cached in .cache/models)
vehicle_types:             # the drivers, fitted to the traced ride times (docs/calibration.md)
  taxi: {speed_factor: 0.79}
  background: {speed_factor: 0.79}
dispatch:
  period_s: 600             # t2
  matching_period_s: 30
replications:
  dates: [2008-05-20, 2008-05-21, 2008-05-22]   # Tue, Wed, Thu
  seeds: 2
dispatchers:
  - kind: nearest
  - kind: rhc
output:
  folder: ../results
