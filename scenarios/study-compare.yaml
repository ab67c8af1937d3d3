# The headline comparison over ten weekdays (the paper's Section V-C on sf-north): every method
# on the same fleet and requests, 17:00-18:00, each date's demand model learned without that
# date (history.model: leave-day-out). Replications are the unit: the report gives each metric's
# mean with a 95% confidence interval over the dates, and each method's paired difference
# against nearest (paired by date). About 40 minutes with --jobs 2 on a 2-core machine.
#   python -m rhcsumo sweep scenarios/study-compare.yaml && python -m rhcsumo report results/study-compare
base: sf-north-study.yaml
set:
  dispatchers:
    - {kind: historical}     # what the traces show: the cabs cruising for street hails
    - {kind: nearest}        # central nearest-taxi matching, vacant taxis parked
    - {kind: cruise}         # vacant taxis circle at random and take hails within 200 m
    - {kind: rhc}            # the paper's Algorithm 1 (T = 2, alpha 3 km, beta 0.005 per km)
    - {kind: rhc-no-realtime}
    - {kind: trace-cruise}   # vacant taxis move as the traced cabs did, and take hails
axes:
  demand.date: [2008-05-20, 2008-05-21, 2008-05-22, 2008-05-27, 2008-05-28, 2008-05-29,
                2008-06-02, 2008-06-03, 2008-06-04, 2008-06-05]
