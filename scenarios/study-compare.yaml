# The methods compared over replications: every weekday of the cabspotting traces (2008-05-19 to
# 2008-06-06, without Memorial Day 2008-05-26, whose 17:00-18:00 has about two thirds of a
# weekday's pickups), 17:00-18:00, one seed each; each date is a replication, and every method
# runs on the same ones, so the report pairs them by date. The demand model of each date is
# learned without it (history.model: leave-day-out, the base's). 14 dates x 4 SUMO runs.
#   python -m rhcsumo sweep scenarios/study-compare.yaml
#   python -m rhcsumo report results/study-compare   # means with 95% intervals, paired differences
base: sf-north-study.yaml
set:
  dispatchers:
    - {kind: historical}       # what the traces show for the same window and fleet
    - {kind: nearest}          # nearest vacant taxi per request; vacant taxis park (the baseline)
    - {kind: cruise}           # vacant taxis cruise and take street hails
    - {kind: rhc}              # the paper's RHC with real-time positions
    - {kind: rhc-no-realtime}  # positions predicted from the previous plan instead
axes:
  demand.date:
    - 2008-05-19
    - 2008-05-20
    - 2008-05-21
    - 2008-05-22
    - 2008-05-23
    - 2008-05-27
    - 2008-05-28
    - 2008-05-29
    - 2008-05-30
    - 2008-06-02
    - 2008-06-03
    - 2008-06-04
    - 2008-06-05
    - 2008-06-06
