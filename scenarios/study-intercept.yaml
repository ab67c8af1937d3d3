# The RHC of study-compare.yaml with repositioned taxis that may be intercepted by the matching
# on their way (dispatch.intercept_repositioning: true), as earlier versions did: how many
# orders never arrive, and what following the orders is worth. Pair it with study-compare's rhc
# by date.
#   python -m rhcsumo sweep scenarios/study-intercept.yaml && python -m rhcsumo report results/study-intercept
base: sf-north-study.yaml
set:
  dispatch.intercept_repositioning: true
  dispatchers:
    - {kind: rhc, name: rhc-intercept}
axes:
  demand.date: [2008-05-20, 2008-05-21, 2008-05-22, 2008-05-27, 2008-05-28, 2008-05-29,
                2008-06-02, 2008-06-03, 2008-06-04, 2008-06-05]
