# The road column of the paper's claims (docs/paper-replay.md): the methods of the paper's
# comparison on sf-north in SUMO, ten weekdays 17:00-18:00, each date's model learned without it.
# About 50 minutes with --jobs 2 on a 2-core machine.
#   python -m rhcsumo sweep scenarios/study-paper-road.yaml
#   python -m rhcsumo report results/paper/<stamp> --road results/study-paper-road
base: sf-north-study.yaml
set:
  dispatchers:
    - {kind: historical}     # the traces' own record for the same window and fleet
    - {kind: nearest}        # no rebalancing
    - {kind: rhc-no-realtime}
    - {kind: rhc}
    - {kind: rhc-oracle}     # the day's true C
axes:
  demand.date: [2008-05-20, 2008-05-21, 2008-05-22, 2008-05-27, 2008-05-28, 2008-05-29,
                2008-06-02, 2008-06-03, 2008-06-04, 2008-06-05]
