# The paper's beta table (Table "table_beta"): the weight of idle distance against the
# supply-demand mismatch. The paper measures distance in GPS degrees (about 100 km each at SF:
# 110.99 km north-south, 88.10 km east-west), so its beta = 0, 2, 10 per degree are about
# beta_per_km = 0, 0.02, 0.1 here. Three weekdays, 17:00-18:00.
#   python -m rhcsumo sweep scenarios/study-beta.yaml && python -m rhcsumo report results/study-beta
base: sf-north-study.yaml
set:
  dispatchers:
    - {kind: historical}     # what the traces show: the paper's "without dispatch"
    - {kind: nearest}        # no rebalancing in SUMO (taxis wait where they dropped off)
    - {kind: rhc, name: rhc-beta-0, beta_per_km: 0.0}
    - {kind: rhc, name: rhc-beta-2, beta_per_km: 0.02}
    - {kind: rhc, name: rhc-beta-10, beta_per_km: 0.1}
axes:
  demand.date: [2008-05-20, 2008-05-21, 2008-05-22]
