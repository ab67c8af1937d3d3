# The plant of sf-north held against the traces and fitted to them (docs/calibration.md):
#   python -m rhcsumo calibrate scenarios/calibrate-sf-north.yaml      (about an hour on 2 cores)
# Each step runs nearest on the fitted weekdays, 17:00-19:00, and pools SUMO's ride time over
# the traced ride time of every delivered request. The levers are applied in this order, each on
# top of the ones before; then each alone; then the plant before and the calibrated plant on
# the ten judged weekdays of study-compare.yaml, and the calibrated plant in the other windows
# of the shipped scenarios. The result (calibrated.yaml) is the default of the sf-north
# scenarios.
name: calibrate-sf-north
base: sf-north-calibration.yaml
start:                      # the plant before: SUMO's defaults, uniform random background cars
  network.speed_limits: none
  network.all_way_stops: none
  background.routes: uniform
fit_dates: [2008-05-19, 2008-05-23, 2008-05-30, 2008-06-06, 2008-06-09]   # Mon, Fri, Fri, Fri, Mon
judge_dates: [2008-05-20, 2008-05-21, 2008-05-22, 2008-05-27, 2008-05-28, 2008-05-29,
              2008-06-02, 2008-06-03, 2008-06-04, 2008-06-05]
target: [0.9, 1.1]
levers:
  - name: speed limits
    about: "California's 25 mph where OSM has no maxspeed (CVC 22352), not SUMO's 50-100 km/h"
    set: {network.speed_limits: us-ca}
  - name: traffic where the cabs drive
    about: background trips start and end where the traced cabs were (randomTrips weights)
    set: {background.routes: traced}
  - name: all-way stops
    about: unsignalled crossings of minor streets stop on every approach
    set: {network.all_way_stops: minor}
  - name: drivers' speed factor
    about: the residual, fitted - taxis' and cars' speedFactor on the limits
    search:
      keys: [vehicle_types.taxi.speed_factor, vehicle_types.background.speed_factor]
      low: 0.5
      high: 1.0
      before: 1.0
      first: 0.85
extra_windows:
  - name: the event day (Sat 2008-05-31, 16:00-18:00)
    set: {simulation.begin_s: 57600, simulation.end_s: 64800}
    dates: [2008-05-31]
  - name: a whole weekday (2008-06-03)
    set: {simulation.begin_s: 0, simulation.end_s: 86400}
    dates: [2008-06-03]
